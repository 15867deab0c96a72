"""What runs each command of the command line, once `cli_args` has parsed
and checked its arguments: the command's function, a user's catalogue
checked to stand, stdout kept for the JSON alone.

Importing this module loads the whole workbook (Open3D, scikit-learn,
Matplotlib, PyBullet); `cli` imports it only when a command is to run.
"""
from __future__ import annotations

import json

from ..sim import check_stands
from ..world import load_catalogue
from ._capture import cmd_capture
from ._catalogue import cmd_catalogue
from ._clutter import cmd_clutter
from ._common import jsonable, quiet_stdout
from ._grade import cmd_grade
from ._grade_notebooks import cmd_grade_notebooks
from ._import import cmd_import_models, cmd_import_world
from ._perceive import cmd_perceive
from ._recognize import cmd_recognize
from ._run import cmd_run
from ._train import cmd_train

# Each command's name (as cli_args declares it) and the function that runs it:
# args (argparse.Namespace) -> a JSON-able dict.
COMMANDS = {
    "catalogue": cmd_catalogue,
    "perceive": cmd_perceive,
    "capture": cmd_capture,
    "train": cmd_train,
    "recognize": cmd_recognize,
    "grade": cmd_grade,
    "clutter": cmd_clutter,
    "run": cmd_run,
    "import-models": cmd_import_models,
    "import-world": cmd_import_world,
    "grade-notebooks": cmd_grade_notebooks,
}


def execute(args, as_json: bool, warned=()):
    """Run the command `args.command` with its parsed arguments; return the
    JSON text of its result when `as_json`, else None, with the list
    `warned` (the warnings said so far, see cli_common.user_warnings) as
    its "warnings" when there are any. A `--catalogue FILE` is first checked
    to stand (cached by the catalogue's hash). Raises WorkbookError on bad input."""
    if getattr(args, "catalogue", None):
        check_stands(load_catalogue(args.catalogue))
    with quiet_stdout(as_json):
        result = COMMANDS[args.command](args)
    if warned and isinstance(result, dict):
        result = {**result, "warnings": list(warned)}
    return json.dumps(result, indent=2, default=jsonable, allow_nan=False) if as_json else None
