"""The command line, `python -m workbook COMMAND`: its arguments, its dispatch and one module per group of commands.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_args': ['ARG_RANGES', 'CLUTTER_FAMILIES', 'DESCRIPTION', 'MAX_WORKERS', 'OUTPUTS', 'build_parser', 'check_args', 'cluster_options'],
    '_common': ['backend', 'flush_c_stdio', 'jsonable', 'quiet_stdout', 'table'],
    '_dispatch': ['COMMANDS', 'execute'],
    '_main': ['main'],
    '_perception': ['cmd_capture', 'cmd_catalogue', 'cmd_perceive', 'cmd_train'],
    '_recognition': ['cmd_clutter', 'cmd_grade', 'cmd_recognize'],
    '_run': ['cmd_grade_notebooks', 'cmd_run'],
})
