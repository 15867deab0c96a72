"""Benchmark: how long `python -m workbook --help` and `run --help` take, and a capture worker's imports.

Side by side in one process, alternating, each in a fresh interpreter:

* ours: `python -m workbook ... --help` as it is, answered from
  `workbook.cli` before the commands' modules load;
* baseline: the same help after importing `workbook.cli` first,
  that is, what every command pays to start and what `--help` cost when the
  command modules were imported at the top of `workbook.cli` (since
  `cli._dispatch` imports only the command that runs, `workbook.cli` loads
  none of them, and the two are the same work);
* a capture worker's imports (`workbook.learning._capture`, which brings the
  scene, the catalogue and the perception) as they are, Open3D not imported
  until called (workbook._lazy.lazy_module), against the same after
  `import open3d`, as every such module imported it before.

Prints the median milliseconds of each and the ratio. Both sides of a help
row print the same help text (checked).

    python bench/startup.py [--repeats N] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from workbook import quick

ROOT = Path(__file__).resolve().parents[1]
EAGER = "import sys, runpy, workbook.cli; sys.argv[0] = 'workbook'; runpy.run_module('workbook', run_name='__main__')"
WORKER = "import workbook.learning._capture"
WORKER_EAGER = "import open3d, workbook.learning._capture"


def timed(argv: list) -> tuple:
    """(milliseconds, stdout) of one fresh interpreter running argv."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t = time.perf_counter()
    done = subprocess.run([sys.executable, *argv], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    return 1000 * (time.perf_counter() - t), done.stdout


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3 if quick() else 7)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    for command in (["--help"], ["run", "--help"]):
        ours_t, base_t = [], []
        for _ in range(args.repeats):
            t, ours_text = timed(["-m", "workbook", *command])
            ours_t.append(t)
            t, base_text = timed(["-c", EAGER, *command])
            base_t.append(t)
        if ours_text != base_text:
            print(f"bench/startup.py: `{' '.join(command)}` printed different help", file=sys.stderr)
            return 1
        ours, base = statistics.median(ours_t), statistics.median(base_t)
        rows.append({"command": " ".join(command), "ours_ms": round(ours), "baseline_ms": round(base),
                     "ratio": round(base / ours, 1)})
    ours_t, base_t = [], []
    for _ in range(args.repeats):
        ours_t.append(timed(["-c", WORKER])[0])
        base_t.append(timed(["-c", WORKER_EAGER])[0])
    ours, base = statistics.median(ours_t), statistics.median(base_t)
    rows.append({"command": "a capture worker's imports", "ours_ms": round(ours), "baseline_ms": round(base),
                 "ratio": round(base / ours, 1)})
    if args.json:
        print(json.dumps({"benchmark": "startup", "repeats": args.repeats, "rows": rows}, indent=2))
    else:
        for r in rows[:-1]:
            print(f"python -m workbook {r['command']}: {r['ours_ms']} ms, after importing the commands "
                  f"{r['baseline_ms']} ms, ratio {r['ratio']}x")
        r = rows[-1]
        print(f"{r['command']}: {r['ours_ms']} ms, with Open3D imported first {r['baseline_ms']} ms, "
              f"ratio {r['ratio']}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
