"""`python -m workbook COMMAND`: the workbook's command line.

Every command takes `--json` (machine-readable output on stdout) and
`--catalogue FILE` (your own objects instead of the built-in catalogue).
Bad input prints one line naming the file (line and field) or value and
exits with status 2; anything else that goes wrong is a bug, said in one
line with exit status 1 (`--debug` adds the traceback). Each of the
workbook's own warnings is one line `warning: ...` on stderr and, with
`--json`, an entry of the output's "warnings" list (present when there is
one); the libraries' warnings are shown only with `--debug`. Every command
checks its arguments and its output paths before it writes anything.

Arguments are parsed and checked (`cli_args`) before the commands' modules
are imported (`cli_commands`, which loads Open3D, scikit-learn and
Matplotlib): `--help` and a usage error answer at once.
"""
from __future__ import annotations

import contextlib
import sys
import traceback
import warnings

from ._args import build_parser, check_args
from ..base import WorkbookError, WorkbookWarning, excerpt, one_line


@contextlib.contextmanager
def user_warnings(debug: bool = False):
    """Collect the warnings raised inside. Yields a list that holds, as they
    come, the text of each of the workbook's own warnings (WorkbookWarning,
    whatever filters are in force outside), once each, and prints each as
    one line `warning: ...` on stderr when it first comes. The libraries'
    warnings are dropped, unless `debug`, when they are printed as Python
    formats them."""
    lines = []

    def show(message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, WorkbookWarning):
            sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))
            return
        text = one_line(str(message))
        if text not in lines:
            lines.append(text)
            print(f"warning: {text}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        warnings.simplefilter("default" if debug else "ignore")
        warnings.filterwarnings("always", category=WorkbookWarning)   # each reaches `show`, which says it once
        warnings.showwarning = show
        yield lines


def main(argv=None) -> int:
    """Run one command. The one place where errors become exit statuses:
    bad input (WorkbookError) is one line and 2, Ctrl-C one line and 130,
    anything else one line saying it is a bug and 1 (with --debug, the
    traceback too). The workbook's warnings are lines on stderr (and in the
    JSON); the libraries' are hidden unless --debug."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug, as_json = getattr(args, "debug", False), getattr(args, "json", False)
    try:
        with user_warnings(debug) as warned:
            check_args(args)
            from . import _dispatch as cli_commands  # late on purpose: it loads Open3D, scikit-learn, Matplotlib (seconds)
            text = cli_commands.execute(args, as_json, warned)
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
