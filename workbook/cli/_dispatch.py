"""What runs each command of the command line, once `cli_args` has parsed
and checked its arguments: the command's function, a user's catalogue
checked to stand, stdout kept for the JSON alone.

Each command's module is imported when that command runs, and only it:
`catalogue` and the import commands do not load scikit-learn and skops,
which the learning commands need (about 2 s of a run's start). `cli`
imports this module only when a command is to run.
"""
from __future__ import annotations

import importlib
import json

from ..sim import check_stands
from ..world import load_catalogue
from ._common import jsonable, quiet_stdout

# Each command's name (as cli_args declares it) and the module and function that run it:
# args (argparse.Namespace) -> a JSON-able dict.
COMMANDS = {
    "catalogue": ("_catalogue", "cmd_catalogue"),
    "perceive": ("_perceive", "cmd_perceive"),
    "capture": ("_capture", "cmd_capture"),
    "train": ("_train", "cmd_train"),
    "recognize": ("_recognize", "cmd_recognize"),
    "grade": ("_grade", "cmd_grade"),
    "clutter": ("_clutter", "cmd_clutter"),
    "run": ("_run", "cmd_run"),
    "import-models": ("_import", "cmd_import_models"),
    "import-world": ("_import", "cmd_import_world"),
    "grade-notebooks": ("_grade_notebooks", "cmd_grade_notebooks"),
}


def command(name: str):
    """The function that runs command `name`, its module imported now."""
    module, function = COMMANDS[name]
    return getattr(importlib.import_module(f"{__package__}.{module}"), function)


def execute(args, as_json: bool, warned=()):
    """Run the command `args.command` with its parsed arguments; return the
    JSON text of its result when `as_json`, else None, with the list
    `warned` (the warnings said so far, see cli_common.user_warnings) as
    its "warnings" when there are any. A `--catalogue FILE` is first checked
    to stand (cached by the catalogue's hash). Raises WorkbookError on bad input."""
    if getattr(args, "catalogue", None):
        check_stands(load_catalogue(args.catalogue))
    with quiet_stdout(as_json):
        result = command(args.command)(args)
    if warned and isinstance(result, dict):
        result = {**result, "warnings": list(warned)}
    return json.dumps(result, indent=2, default=jsonable, allow_nan=False) if as_json else None
