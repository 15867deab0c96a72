"""`python -m workbook COMMAND`: the workbook's command line.

Every command takes `--json` (machine-readable output on stdout) and
`--catalogue FILE` (your own objects instead of the built-in catalogue).
Bad input prints one line naming the file (line and field) or value and
exits with status 2; anything else that goes wrong is a bug, said in one
line with exit status 1 (`--debug` adds the traceback). Every command
checks its arguments and its output paths before it writes anything.

Arguments are parsed and checked (`cli_args`) before the commands' modules
are imported (`cli_commands`, which loads Open3D, scikit-learn and
Matplotlib): `--help` and a usage error answer at once.
"""
from __future__ import annotations

import sys
import traceback
import warnings

from ._args import build_parser, check_args
from ..base import WorkbookError, excerpt


def main(argv=None) -> int:
    """Run one command. The one place where errors become exit statuses:
    bad input (WorkbookError) is one line and 2, Ctrl-C one line and 130,
    anything else one line saying it is a bug and 1 (with --debug, the
    traceback too). Python warnings are hidden unless --debug."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug, as_json = getattr(args, "debug", False), getattr(args, "json", False)
    try:
        with warnings.catch_warnings():
            if not debug:
                warnings.simplefilter("ignore")
            check_args(args)
            from . import _dispatch as cli_commands  # late on purpose: it loads Open3D, scikit-learn, Matplotlib (seconds)
            text = cli_commands.execute(args, as_json)
    except WorkbookError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; run the same command to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns any other error into one line
        if debug:
            traceback.print_exc()
        print(f"error: a bug in the workbook, not in your input ({type(exc).__name__}: {excerpt(str(exc), 120)}); "
              "please report it" + ("" if debug else ", with the traceback that --debug prints"), file=sys.stderr)
        return 1
    if as_json:
        print(text)
    return 0
