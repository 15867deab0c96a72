"""Benchmark: wall time of the SVM study (`python -m workbook train`).

Trains on an existing capture (default out/bench/capture, made by
bench/capture.py; `--data out/capture` for the one `python -m workbook
capture` makes) into a temporary model file, and prints the seconds taken
and the CV accuracy.

    python bench/train.py [--data DIR] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from workbook.base import WorkbookError
from workbook.learning import train


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="out/bench/capture")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        try:
            card = train(args.data, Path(tmp) / "bench.skops")
        except WorkbookError as exc:   # no capture there, say: one line (run bench/capture.py first)
            print(f"bench/train.py: {exc}", file=sys.stderr)
            return 2
        seconds = time.perf_counter() - t0
    result = {"benchmark": "train", "views": card["capture"]["views"], "grid": len(card["grid"]),
              "seconds": round(seconds, 1), "cv_mean": card["cv"]["mean"], "cv_std": card["cv"]["std"]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"SVM study on {result['views']} views ({result['grid']} kernel x C settings, 5-fold CV, "
              f"confusion matrices, learning curve): {result['seconds']} s; "
              f"CV accuracy {result['cv_mean']:.4f} +/- {result['cv_std']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
