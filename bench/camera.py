"""Benchmark: render a 640x480 frame and turn it into a world-frame cloud.

Run side by side in one process, median milliseconds over repeats:

* render: PyBullet's TinyRenderer (colour, depth, segmentation) plus noise;
* cloud: `workbook.sim.frame_to_cloud` (vectorised NumPy) against a
  baseline that back-projects pixel by pixel in a Python loop, as a
  first attempt often does. The ratio is printed.

`--against DIR`: also render and make the cloud of the 640x480 frame with
another checkout's `workbook.sim` (DIR holds its package renamed
`workbook_main`, as for bench/perception.py), alternating with ours run by
run, and print theirs / ours; exits 1 unless both give the same frames and
points bit for bit.

    python bench/camera.py [--repeats N] [--against DIR] [--json]
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from workbook import quick
from workbook.sim import Camera, Intrinsics, frame_to_cloud, build_scene


def loop_cloud(frame):
    """Baseline: one pixel at a time."""
    K, T = frame.intrinsics.K, frame.world_from_camera
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    points, colours = [], []
    H, W = frame.depth.shape
    for v in range(H):
        for u in range(W):
            z = frame.depth[v, u]
            if np.isfinite(z):
                p = np.array([(u - cx) * z / fx, (v - cy) * z / fy, z])
                points.append(T[:3, :3] @ p + T[:3, 3])
                colours.append(frame.rgb[v, u] / 255.0)
    return np.array(points), np.array(colours)


def median_ms(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(1000 * (time.perf_counter() - t0))
    return statistics.median(times), out


def against(folder: str, camera, repeats: int) -> dict:
    """Ours and another checkout's render and frame_to_cloud of `camera`'s frame, alternating, with
    the same seeds; medians of wall and processor ms, and whether every frame and cloud agreed."""
    sys.path.insert(0, str(Path(folder).resolve()))
    theirs = importlib.import_module("workbook_main.sim")
    their_camera = theirs.Camera(**{f.name: getattr(camera, f.name) for f in dataclasses.fields(camera)})
    sides = {"ours": (camera, frame_to_cloud), "theirs": (their_camera, theirs.frame_to_cloud)}
    times = {f"{who}_{what}": [] for who in sides for what in ("render", "cloud", "cloud_cpu")}
    same = True
    for seed in range(repeats):
        got = {}
        for who, (cam, to_cloud) in sides.items():
            t0 = time.perf_counter()
            frame = cam.render(seed=seed)
            t1, c1 = time.perf_counter(), time.thread_time()
            cloud = to_cloud(frame)
            times[f"{who}_cloud_cpu"].append(1000 * (time.thread_time() - c1))
            times[f"{who}_render"].append(1000 * (t1 - t0))
            times[f"{who}_cloud"].append(1000 * (time.perf_counter() - t1))
            got[who] = (frame.rgb, frame.depth, frame.labels, cloud.points, cloud.colors, cloud.pixels)
        same &= all(np.array_equal(a, b, equal_nan=True) for a, b in zip(got["ours"], got["theirs"]))
    ms = {k: round(statistics.median(v), 2) for k, v in times.items()}
    return {**ms, "same": bool(same), **{f"{what}_theirs_over_ours": round(ms[f"theirs_{what}"] / ms[f"ours_{what}"], 2)
                                         for what in ("render", "cloud", "cloud_cpu")}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3 if quick() else 15)
    parser.add_argument("--against", metavar="DIR", help="also time the package workbook_main in DIR")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows, side = {}, None
    with build_scene(3) as scene:
        for w, h in ((640, 480), (320, 240)):
            camera = Camera.from_scene(scene, intrinsics=Intrinsics(w, h, 1.5))
            seeds = iter(range(10_000))
            render_ms, frame = median_ms(lambda: camera.render(seed=next(seeds)), args.repeats)
            cloud_ms, cloud = median_ms(lambda: frame_to_cloud(frame), args.repeats)
            row = {"render_ms": round(render_ms, 1), "cloud_ms": round(cloud_ms, 2), "points": len(cloud)}
            if (w, h) == (640, 480):
                loop_ms, (points, _) = median_ms(lambda: loop_cloud(frame), max(1, args.repeats // 5))
                assert np.allclose(points, cloud.points)  # the same answer, only slower
                row["loop_cloud_ms"] = round(loop_ms, 1)
                row["cloud_speed_ratio"] = round(loop_ms / cloud_ms, 1)
                if args.against:
                    side = against(args.against, camera, args.repeats)
            rows[f"{w}x{h}"] = row
    result = {"benchmark": "camera", "world": 3, "repeats": args.repeats, "python": platform.python_version(),
              "machine": platform.machine(), "results": rows, **({"against": side} if side else {})}
    status = 0 if side is None or side["same"] else 1
    if args.json:
        print(json.dumps(result, indent=2))
        return status
    print(f"world 3, median of {args.repeats} runs ({platform.machine()}, Python {platform.python_version()})")
    print(f"{'image':>8} {'points':>8} {'render ms':>10} {'to cloud ms':>12} {'loop baseline ms':>17} {'ratio':>7}")
    for size, r in rows.items():
        loop = f"{r['loop_cloud_ms']:.0f}" if "loop_cloud_ms" in r else "-"
        ratio = f"{r['cloud_speed_ratio']:.0f}x" if "cloud_speed_ratio" in r else "-"
        print(f"{size:>8} {r['points']:>8} {r['render_ms']:>10.1f} {r['cloud_ms']:>12.2f} {loop:>17} {ratio:>7}")
    if side:
        print(f"640x480 against {args.against}: render {side['ours_render']} / {side['theirs_render']} ms "
              f"(theirs / ours {side['render_theirs_over_ours']}x), to cloud {side['ours_cloud']} / "
              f"{side['theirs_cloud']} ms ({side['cloud_theirs_over_ours']}x; processor "
              f"{side['cloud_cpu_theirs_over_ours']}x), " + ("the same frames and points" if side["same"]
                                                           else "DIFFERENT frames or points"))
    return status


if __name__ == "__main__":
    raise SystemExit(main())
