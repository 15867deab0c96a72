"""Grading a class: every exercise of every submitted notebook, each in its own sandbox, kernel and scratch folder, judged outside it.

The public names are imported from the private module below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_release': ['release', 'stub_source', 'strip_solutions'],
    '_sandbox': ['INSTALL', 'Limits', 'sandbox_command', 'uid_block'],
    '_exchange': ['ExchangeError'],
    '_judge': ['Verdict', 'calls_for', 'judge'],
    '_gradescope': ['gradescope_results', 'write_gradescope'],
    '_child': ['TIMEOUT_NAME', 'exercises_of'],
    '_grade': ['COLUMNS', 'grade_notebooks', 'grade_one', 'rows_to_csv', 'solve_folder', 'solve_notebook'],
})
