"""Benchmark: grading a class in the bubblewrap sandbox against grading it without one.

A folder of `--copies` solved copies of every notebook (3 copies: 30
notebooks) is graded by `grade_notebooks`, alternately

* ours: each notebook in its bubblewrap sandbox with its resource limits
  and its own user (the default of `grade-notebooks`);
* baseline: the same, with `sandbox=False` (the instructor's rights, as
  before the sandbox),

`--repeats` times each, in this one process, with the same secret seed.
Prints the median seconds per notebook of each and the ratio ours /
baseline. Both must give every notebook full marks (checked).

    python bench/grading.py [--copies N] [--repeats N] [--jobs N] [--json]
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from workbook.exercises import EXERCISES
from workbook.grading import grade_notebooks, solve_folder

ROOT = Path(__file__).resolve().parents[1]


def class_folder(root: Path, copies: int) -> Path:
    solved, folder = root / "solved", root / "class"
    solve_folder(solved)
    folder.mkdir()
    for path in sorted(solved.glob("*.ipynb")):
        for k in range(copies):
            shutil.copyfile(path, folder / f"learner{k}_{path.name}")
    return folder


def timed(folder: Path, sandbox: bool, jobs: int) -> tuple:
    """(seconds per notebook, rows) of one grading of `folder`."""
    t = time.perf_counter()
    rows = grade_notebooks(folder, sandbox=sandbox, jobs=jobs, seed=2026, cell_timeout=120, notebook_timeout=600)
    return (time.perf_counter() - t) / len({r["notebook"] for r in rows}), rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-grading-") as tmp:
        folder = class_folder(Path(tmp), args.copies)
        ours_t, base_t = [], []
        for _ in range(args.repeats):
            for sandbox, times in ((True, ours_t), (False, base_t)):
                seconds, rows = timed(folder, sandbox, args.jobs)
                if not all(r["passed"] for r in rows) or len(rows) != len(EXERCISES) * args.copies:
                    bad = [(r["notebook"], r["status"], r["hint"]) for r in rows if not r["passed"]]
                    print(f"bench/grading.py: sandbox={sandbox} did not give full marks: {bad[:3]}", file=sys.stderr)
                    return 1
                times.append(seconds)
    ours, base = statistics.median(ours_t), statistics.median(base_t)
    result = {"notebooks": len(EXERCISES) * args.copies, "jobs": args.jobs, "sandboxed_s_per_notebook": round(ours, 2),
              "unsandboxed_s_per_notebook": round(base, 2), "ratio": round(ours / base, 2)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{result['notebooks']} solved notebooks, {args.jobs} at a time: {ours:.2f} s per notebook in the "
              f"sandbox, {base:.2f} s without; sandboxed / unsandboxed = {ours / base:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
