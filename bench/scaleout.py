"""Benchmark: a capture and a clutter series on a local Dask cluster against
the local backend (joblib processes), on the same machine.

Runs the same tasks both ways, alternating run by run, and prints the
median seconds of each and their ratio; the Dask side includes starting
and closing its LocalCluster (it is what `--local-cluster N` costs). Checks
that both give the same capture hash and the same clutter records.

    python bench/scaleout.py [--samples-per-object 100] [--scenes 50] [--workers 2] [--repeats 3] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from workbook import quick
from workbook.learning import capture
from workbook.jobs import run_clutter
from workbook.base import Backend


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-object", type=int, default=4 if quick() else 100)
    parser.add_argument("--scenes", type=int, default=2 if quick() else 50)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2,
                        help="joblib processes, and the local cluster's worker processes (default: the cores)")
    parser.add_argument("--repeats", type=int, default=1 if quick() else 3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    backends = {"joblib": Backend(workers=args.workers), "dask": Backend(local_cluster=args.workers)}
    seconds = {job: {name: [] for name in backends} for job in ("capture", "clutter")}
    answers = {job: {} for job in seconds}
    for _ in range(args.repeats):
        for name, backend in backends.items():
            with tempfile.TemporaryDirectory() as out:
                t0 = time.perf_counter()
                manifest = capture(out, samples_per_object=args.samples_per_object, progress=False, backend=backend)
                seconds["capture"][name].append(time.perf_counter() - t0)
            answers["capture"].setdefault(name, manifest["data_hash"])
            t0 = time.perf_counter()
            records = run_clutter(args.scenes, seed=0, backend=backend)
            seconds["clutter"][name].append(time.perf_counter() - t0)
            answers["clutter"].setdefault(name, records)
    for job, got in answers.items():
        assert got["joblib"] == got["dask"], f"{job}: the two backends disagree"
    result = {"benchmark": "scaleout", "workers": args.workers, "repeats": args.repeats,
              "capture_views": 8 * args.samples_per_object, "clutter_scenes": args.scenes,
              "capture_hash": answers["capture"]["joblib"]}
    for job, by in seconds.items():
        med = {name: statistics.median(v) for name, v in by.items()}
        result[job] = {"joblib_s": round(med["joblib"], 1), "dask_s": round(med["dask"], 1),
                       "dask_over_joblib": round(med["dask"] / med["joblib"], 2)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for job, what in (("capture", f"{result['capture_views']} views"), ("clutter", f"{args.scenes} scenes")):
            r = result[job]
            print(f"{job} of {what}: joblib ({args.workers} processes) {r['joblib_s']} s, "
                  f"Dask LocalCluster ({args.workers} workers, start and close included) {r['dask_s']} s: "
                  f"{r['dask_over_joblib']}x (medians of {args.repeats}); same results")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
