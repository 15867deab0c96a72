"""Benchmark: training-set capture, in views per second.

Captures `--samples-per-object` views of each of the 8 catalogue objects
(default 500: the full 4000) into a temporary folder with every core, and
prints views per second. The original exercise took 5 to 10 s per view.

    python bench/capture.py [--samples-per-object N] [--json]
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time

from workbook import quick
from workbook.capture import capture


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-object", type=int, default=20 if quick() else 500)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        manifest = capture(out, samples_per_object=args.samples_per_object, seed=0, progress=not args.json)
        seconds = time.perf_counter() - t0
    result = {"benchmark": "capture", "views": manifest["views"], "seconds": round(seconds, 1),
              "views_per_second": round(manifest["views"] / seconds, 1), "missed": manifest["missed"]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{result['views']} views in {result['seconds']} s: {result['views_per_second']} views/s "
              f"({result['missed']} views found nothing); the original took 5-10 s per view")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
