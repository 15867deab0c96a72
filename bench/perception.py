"""Benchmark: the perception pipeline against the write-ups' order.

On one frame of each of worlds 1, 2 and 3, in one process, alternating:

* ours: `perceive` with the `PerceptionParams()` defaults: pass-through,
  RANSAC, then on the object points only the outlier filter and the
  edge-aware comparator's segmentation (comparator.py) with their
  neighbours from the image grid, and the voxel grid;
  without the features' normals (no `GridNormals` stage), which the
  baseline does not make either (bench/recognition.py times them);
* baseline: the same stages and parameters the write-ups' way
  (`writeup_order.perceive_writeup`): the k-d tree statistical outlier
  filter on the full cloud first, then voxel grid, pass-through, RANSAC and
  k-d tree Euclidean clustering.

Prints the median milliseconds per stage and in total (cloud in, clusters
and centroids out; rendering excluded), the ratio baseline / ours for each
frame, and over the three frames together.

Growth: `perceive` on world 3's frame rendered at 320x240, 640x480 and
1280x960 (the same camera and field of view), each time against the
640x480 frame's, in the same rounds.

`--against DIR`: also time the same `perceive` of another checkout, in
this process, alternating with ours (DIR holds a copy of that checkout's
`workbook` package named `workbook_main`, for example
`git archive main workbook | tar -x -C DIR && mv DIR/workbook DIR/workbook_main`),
and print ours / theirs on each frame: how a change moved the time, with
the machine's load the same for both.

    python bench/perception.py [--repeats N] [--against DIR] [--json]
"""
from __future__ import annotations

import argparse
import importlib
import json
import platform
import statistics
import sys
import time
import warnings

from workbook import quick
from workbook.sim import Camera, Intrinsics, frame_to_cloud, build_scene
from workbook.perception import PerceptionParams, perceive, perceive_writeup

STAGE_NAMES = ("input", "pass_through", "ransac", "outlier", "voxel", "cluster")
SIZES = ((320, 240), (640, 480), (1280, 960))   # growth: world 3's frame at these resolutions


def median_ms(results) -> float:
    return round(statistics.median(r.total_ms for r in results), 2)


def cpu_ms(fn, *args) -> tuple:
    """(fn(*args), this thread's processor milliseconds for it: what other processes on a busy machine
    inflate far less than the wall clock)."""
    start = time.thread_time()
    out = fn(*args)
    return out, 1000 * (time.thread_time() - start)


def growth_frames() -> dict:
    """World 3's frame at each of SIZES ('WxH' -> Cloud): the same camera and field of view."""
    clouds = {}
    with build_scene(3) as scene:
        hfov = Camera.from_scene(scene).intrinsics.hfov
        for w, h in SIZES:
            camera = Camera.from_scene(scene, intrinsics=Intrinsics(w, h, hfov))
            clouds[f"{w}x{h}"] = frame_to_cloud(camera.render(seed=0))
    return clouds


def growth(clouds: dict, repeats: int, params) -> dict:
    """Median ms of `perceive` on each of `clouds` (growth_frames), alternating, and each over 640x480's."""
    runs, cpu = {k: [] for k in clouds}, {k: [] for k in clouds}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(repeats):
            for k, cloud in clouds.items():
                result, ms = cpu_ms(perceive, cloud, params)
                runs[k].append(result)
                cpu[k].append(ms)
    ms = {k: median_ms(v) for k, v in runs.items()}
    cpu = {k: round(statistics.median(v), 2) for k, v in cpu.items()}
    return {k: {"points": len(clouds[k]), "clusters": len(runs[k][0].clusters), "ms": ms[k],
                "over_640x480": round(ms[k] / ms["640x480"], 2), "cpu_ms": cpu[k],
                "cpu_over_640x480": round(cpu[k] / cpu["640x480"], 2)} for k in clouds}


def against(folder: str, clouds: dict, repeats: int) -> dict:
    """Ours and another checkout's `perceive` (package `workbook_main` in `folder`), alternating, per frame."""
    sys.path.insert(0, folder)
    theirs = importlib.import_module("workbook_main.perception")
    ours_p, theirs_p = PerceptionParams(), theirs.PerceptionParams()
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, cloud in clouds.items():
            out[name] = _side_by_side(cloud, repeats, (perceive, ours_p), (theirs.perceive, theirs_p))
    for a, b in (("1280x960", "640x480"),):
        if a in out and b in out:
            out[f"{a}_over_{b}"] = {who: round(out[a][f"{who}_ms"] / out[b][f"{who}_ms"], 2) for who in ("ours", "theirs")}
    return out


def _side_by_side(cloud, repeats: int, ours: tuple, theirs: tuple) -> dict:
    """Median wall and processor ms of two (perceive, params) on `cloud`, alternating."""
    a, b, ca, cb = [], [], [], []
    for _ in range(repeats):
        for results, cpus, (fn, p) in ((a, ca, ours), (b, cb, theirs)):
            result, ms = cpu_ms(fn, cloud, p)
            results.append(result)
            cpus.append(ms)
    ca, cb = statistics.median(ca), statistics.median(cb)
    return {"ours_ms": median_ms(a), "theirs_ms": median_ms(b),
            "theirs_over_ours": round(median_ms(b) / median_ms(a), 2),
            "ours_cpu_ms": round(ca, 2), "theirs_cpu_ms": round(cb, 2), "cpu_theirs_over_ours": round(cb / ca, 2)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3 if quick() else 15)
    parser.add_argument("--against", metavar="DIR", help="also time the package workbook_main in DIR (see above)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    params = PerceptionParams()
    pipelines = (("ours", lambda cloud: perceive(cloud, params)),
                 ("baseline", lambda cloud: perceive_writeup(cloud, params)))
    clouds = {}
    for world in (1, 2, 3):
        with build_scene(world) as scene:
            clouds[world] = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    perceive(clouds[1], params)  # warm up Open3D and SciPy
    results = {}
    for world, cloud in clouds.items():
        runs = {"ours": [], "baseline": []}
        for _ in range(args.repeats):
            for name, pipeline in pipelines:
                runs[name].append(pipeline(cloud))
        row = {"points": len(cloud)}
        for name, rs in runs.items():
            assert len({len(r.clusters) for r in rs}) == 1
            row[name] = {
                "clusters": len(rs[0].clusters),
                "total_ms": round(statistics.median(r.total_ms for r in rs), 2),
                "stages_ms": {s: round(statistics.median(next(x.ms for x in r.stages if x.name == s) for r in rs), 2)
                              for s in STAGE_NAMES},
            }
        row["ratio"] = round(row["baseline"]["total_ms"] / row["ours"]["total_ms"], 1)
        results[f"world{world}"] = row
    total = {name: sum(r[name]["total_ms"] for r in results.values()) for name in ("ours", "baseline")}
    overall = round(total["baseline"] / total["ours"], 1)
    out = {"benchmark": "perception", "repeats": args.repeats, "machine": platform.machine(),
           "python": platform.python_version(), "results": results, "overall_ratio": overall,
           "growth": growth(frames := growth_frames(), args.repeats, params)}
    if args.against:
        out["against"] = against(args.against, {**{f"world{w}": c for w, c in clouds.items()},
                                                **{k: frames[k] for k in ("640x480", "1280x960")}}, args.repeats)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"median of {args.repeats} runs per world, ms ({platform.machine()}, Python {platform.python_version()})")
    header = f"{'world':7} {'pipeline':9} " + " ".join(f"{s:>12}" for s in STAGE_NAMES) + f" {'total':>8} {'clusters':>8}"
    print(header)
    for world, row in results.items():
        for name in ("ours", "baseline"):
            r = row[name]
            print(f"{world:7} {name:9} " + " ".join(f"{r['stages_ms'][s]:>12.1f}" for s in STAGE_NAMES)
                  + f" {r['total_ms']:>8.1f} {r['clusters']:>8}")
        print(f"{'':7} {'ratio':9} baseline / ours = {row['ratio']}x")
    print(f"all three frames: ours {total['ours']:.1f} ms, baseline {total['baseline']:.1f} ms, "
          f"ratio {overall}x; slowest frame of ours {max(r['ours']['total_ms'] for r in results.values()):.1f} ms")
    print("growth, world 3: " + "; ".join(f"{k} ({g['points']} points) {g['ms']:.1f} ms, {g['over_640x480']}x "
                                          f"640x480 (processor {g['cpu_ms']:.1f} ms, {g['cpu_over_640x480']}x)"
                                          for k, g in out["growth"].items()))
    for world, row in out.get("against", {}).items():
        if "_over_" in world:
            print(f"{world.replace('_over_', ' / ')}: ours {row['ours']}x, {args.against} {row['theirs']}x")
            continue
        print(f"{world}: ours {row['ours_ms']:.1f} ms, {args.against} {row['theirs_ms']:.1f} ms, "
              f"theirs / ours {row['theirs_over_ours']}x (processor: {row['ours_cpu_ms']:.1f} and "
              f"{row['theirs_cpu_ms']:.1f} ms, {row['cpu_theirs_over_ours']}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
