"""`python -m workbook.grading`: solved copies of the notebooks, the learners' copy, and the child process that grades one."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..base import WorkbookError
from ._child import run_child
from ._grade import solve_folder
from ._release import release
from ._sandbox import Limits, apply_limits



def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m workbook.grading")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("child", help="(internal) execute and grade one notebook in the current folder")
    p.add_argument("notebook")
    p.add_argument("--cell-timeout", type=float, default=60.0)
    p.add_argument("--cells", choices=("exercises", "all"), default="exercises")
    for name in ("--memory-limit", "--cpu-limit", "--max-processes", "--max-file-size"):
        p.add_argument(name, type=int, required=True)
    p.add_argument("--uid", type=int, default=None)
    p = sub.add_parser("solve", help="write solved copies of the notebooks (reference solutions in the stubs)")
    p.add_argument("out", help="folder for the solved copies")
    p.add_argument("notebooks", nargs="*", help="notebooks to solve (default: the committed ones)")
    p = sub.add_parser("release", help="write the learners' copy: no reference solutions, and a note of what is left out")
    p.add_argument("out", help="folder to create for the hand-out copy")
    args = parser.parse_args(argv)
    if args.command == "release":
        try:
            note = release(args.out)
        except WorkbookError as exc:
            print(f"python -m workbook.grading release: {exc}", file=sys.stderr)
            return 2
        print("\n".join(note) + f"\nwrote {args.out}")
        return 0
    if args.command == "child":
        apply_limits(Limits(args.memory_limit, args.cpu_limit, args.max_processes, args.max_file_size), args.uid)
        report = run_child(Path(args.notebook), args.cell_timeout, args.cells)
        sys.stdout.write("\n" + json.dumps(report) + "\n")
        return 0
    for path in solve_folder(args.out, [Path(n) for n in args.notebooks] or None):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
