"""The `grade-notebooks` command: a class's submitted notebooks graded, each in its own sandbox."""
from __future__ import annotations

import secrets
import sys
import time
from pathlib import Path

from ..base import WorkbookError, atomic_write_text
from ..grading import Limits, grade_notebooks, rows_to_csv, write_gradescope
from ._common import table

def cmd_grade_notebooks(args) -> dict:
    t0 = time.perf_counter()
    done = (lambda name, rows: print(f"{name}: {sum(r['score'] for r in rows)} of {sum(r['points'] for r in rows)} "
                                     f"points ({rows[0]['status']})", file=sys.stderr)) if not args.json else None
    limits = Limits(memory=int(args.memory_limit * 2 ** 30), cpu=args.cpu_limit, processes=args.max_processes,
                    file_size=int(args.max_file_size * 2 ** 30))
    seed = secrets.randbits(63) if args.seed is None else args.seed
    if seed < 0:
        raise WorkbookError(f"expected a seed >= 0, got {seed}", field="--seed")
    rows = grade_notebooks(args.folder, cell_timeout=args.cell_timeout, notebook_timeout=args.notebook_timeout,
                           quick=not args.full, cells=args.cells, jobs=args.jobs, progress=done,
                           sandbox=not args.no_sandbox, limits=limits, seed=seed)
    if args.csv:
        atomic_write_text(Path(args.csv), rows_to_csv(rows))
    if args.gradescope:
        write_gradescope(rows, args.gradescope)
    result = {"folder": str(args.folder), "rows": rows, "csv": args.csv, "gradescope": args.gradescope,
              "seed": seed, "sandbox": not args.no_sandbox,
              "notebooks": len({r["notebook"] for r in rows}), "seconds": round(time.perf_counter() - t0, 1)}
    if not args.json:
        print(table([[r["notebook"], r["exercise"] or "-", "yes" if r["passed"] else "NO", f"{r['score']}/{r['points']}",
                      f"{r['seconds']:.1f}", r["status"], r["hint"]] for r in rows],
                    ["notebook", "exercise", "passed", "points", "seconds", "status", "hint"]))
        print(f"{result['notebooks']} notebooks graded in {result['seconds']:.0f} s"
              + (f"; scores in {args.csv}" if args.csv else ""))
    return result
