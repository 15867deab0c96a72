"""Benchmark: training-set capture, in views per second.

Captures `--samples-per-object` views of each of the 8 catalogue objects
(default 500: the full 4000) with every core, from nothing (a fresh folder:
a capture resumes from the chunks it finds), and prints views per second.
The original exercise took 5 to 10 s per view. The capture is kept in
`--out` (default out/bench/capture, replaced), where bench/train.py trains
on it.

    python bench/capture.py [--samples-per-object N] [--out DIR] [--json]
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from workbook import quick
from workbook.capture import capture

OUT = "out/bench/capture"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-object", type=int, default=20 if quick() else 500)
    parser.add_argument("--out", default=OUT, help=f"where the capture is kept (default {OUT})")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fresh = Path(tempfile.mkdtemp(prefix=".capture-", dir=out.parent))   # beside out: renamed into place
    try:
        t0 = time.perf_counter()
        manifest = capture(fresh, samples_per_object=args.samples_per_object, seed=0, progress=not args.json)
        seconds = time.perf_counter() - t0
    except BaseException:
        shutil.rmtree(fresh, ignore_errors=True)
        raise
    shutil.rmtree(out, ignore_errors=True)
    fresh.rename(out)
    result = {"benchmark": "capture", "views": manifest["views"], "seconds": round(seconds, 1),
              "views_per_second": round(manifest["views"] / seconds, 1), "missed": manifest["missed"],
              "out": str(out)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{result['views']} views in {result['seconds']} s: {result['views_per_second']} views/s "
              f"({result['missed']} views found nothing; kept in {out}); the original took 5-10 s per view")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
