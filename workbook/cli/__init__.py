"""The command line, `python -m workbook COMMAND`: its arguments, its dispatch and one module per command, named for it.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_args': ['ARG_RANGES', 'CLUTTER_FAMILIES', 'DESCRIPTION', 'MAX_WORKERS', 'OUTPUTS', 'build_parser', 'check_args', 'cluster_options'],
    '_common': ['backend', 'flush_c_stdio', 'jsonable', 'quiet_stdout', 'table'],
    '_dispatch': ['COMMANDS', 'execute'],
    '_main': ['main'],
    '_capture': ['cmd_capture'],
    '_catalogue': ['cmd_catalogue'],
    '_clutter': ['cmd_clutter'],
    '_grade': ['cmd_grade'],
    '_grade_notebooks': ['cmd_grade_notebooks'],
    '_import': ['cmd_import_models', 'cmd_import_world', 'print_object'],
    '_perceive': ['cmd_perceive'],
    '_recognize': ['cmd_recognize'],
    '_run': ['cmd_run'],
    '_train': ['cmd_train'],
})
