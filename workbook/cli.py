"""`python -m workbook COMMAND`: the workbook's command line.

Every command takes `--json` (machine-readable output on stdout) and
`--catalogue FILE` (your own objects instead of the built-in catalogue).
Bad input prints one line naming the file (line and field) or value and
exits with status 2; anything else that goes wrong is a bug, said in one
line with exit status 1 (`--debug` adds the traceback). Every command
checks its arguments and its output paths before it writes anything.
"""
from __future__ import annotations

import argparse
import json
import sys
import traceback
import warnings

from . import cli_perception, cli_recognition, cli_run
from .catalogue import load_catalogue
from .cli_common import jsonable, quiet_stdout
from .errors import WorkbookError, excerpt, one_line
from .stability import check_stands
from .yamlio import check_out_dir, check_out_file


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print machine-readable JSON")
    common.add_argument("--catalogue", metavar="FILE", default=None,
                        help="object catalogue YAML (default: the built-in data/catalogue.yaml)")
    common.add_argument("--debug", action="store_true", help="on an unexpected error, print the traceback")
    return common


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error on one line (exit status 2)."""

    def error(self, message):
        self.exit(2, f"error: {one_line(message)} (see {self.prog} --help)\n")


# Every numeric option's range: (low, high), checked before a command runs.
ARG_RANGES = {
    "seed": (0, 2 ** 32 - 1),
    "samples_per_object": (1, 100_000),
    "scenes": (1, 10_000),
    "attempts": (1, 100),
    "clutter": (0, 10_000),
}
MAX_WORKERS = 256

# Each command's output paths: (option, "folder" or the file endings it may have).
OUTPUTS = {
    "perceive": (("out", "folder"), ("cloud", (".pcd", ".ply"))),
    "capture": (("out", "folder"),),
    "train": (("out", (".skops",)), ("report", "folder")),
    "recognize": (("out", "folder"),),
    "clutter": (("png", (".png",)),),
    "run": (("out", "folder"),),
}


def check_args(args) -> None:
    """Refuse (WorkbookError naming the option) a numeric option out of range
    or an output path that cannot be written, before anything runs."""
    for name, (low, high) in ARG_RANGES.items():
        value = getattr(args, name, None)
        if value is not None and not low <= value <= high:
            raise WorkbookError(f"expected a whole number in [{low}, {high}], got {excerpt(value)}",
                                field="--" + name.replace("_", "-"))
    workers = getattr(args, "workers", None)
    if workers is not None and not (workers == -1 or 1 <= workers <= MAX_WORKERS):
        raise WorkbookError(f"expected a number of processes in [1, {MAX_WORKERS}], or -1 for one per core, "
                            f"got {excerpt(workers)}", field="--workers")
    for option, kind in OUTPUTS.get(args.command, ()):
        value = getattr(args, option, None)
        if value is None:
            continue
        if kind == "folder":
            check_out_dir(value, "--" + option)
        else:
            check_out_file(value, "--" + option, kind)


def build_parser() -> argparse.ArgumentParser:
    """Every command's parser, in the order --help lists them; each command module adds its own."""
    common = _common()
    parser = _Parser(prog="python -m workbook", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for commands in (cli_perception, cli_recognition, cli_run):
        commands.add_parsers(sub, common)
    return parser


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
            if getattr(args, "catalogue", None):   # a user's objects must stand (cached by the catalogue's hash)
                check_stands(load_catalogue(args.catalogue))
            with quiet_stdout(as_json):
                result = args.func(args)
            text = json.dumps(result, indent=2, default=jsonable, allow_nan=False) if as_json else None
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
