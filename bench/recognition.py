"""Benchmark: the whole frame, cloud in, labelled centroids out.

On one frame of each of worlds 1, 2 and 3, in one process, alternating:

* ours: `recognition.recognize`: the perception pipeline (with the
  features' normals from the image grid), the features of all clusters at
  once, the default SVM and its unknown-object test;
* baseline: a per-frame callback in the style of the write-ups: perception
  their way (`writeup_params`: the k-d tree outlier filter on the full cloud
  first), then for each cluster Open3D's normals (PCL's in the write-ups)
  and the colour and normal histograms built point by point in Python loops
  (matplotlib's rgb_to_hsv per point), then the same SVM and the same
  unknown-object test.

Prints median milliseconds per frame (wall clock, and this thread's
processor time of the process, all its threads, which other processes on a busy
machine inflate far less)
and the ratio.

`--against DIR`: also time `recognize` of another checkout in this process,
alternating with ours (DIR holds that checkout's `workbook` package renamed
`workbook_main`; see bench/_against.py), on the same three frames, and print
theirs / ours per frame and over the three; the labels and centroids must
be the same bits on both sides.

    python bench/recognition.py [--repeats N] [--against DIR] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import fields
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from features import loop_features  # noqa: E402  (the baseline's per-point histograms)
from _against import their  # noqa: E402

from workbook import quick  # noqa: E402
from workbook.sim import Camera, frame_to_cloud  # noqa: E402
from workbook.base import DEFAULT_MODEL
from workbook.learning import UNKNOWN, colour_part, load_model  # noqa: E402
from workbook.perception import FeatureConfig, estimate_normals, extents, view_frame_normals  # noqa: E402
from workbook.perception import perceive_writeup  # noqa: E402
from workbook.recognition import recognize  # noqa: E402
from workbook.sim import build_scene  # noqa: E402


def baseline(cloud, classifier, config):
    result = perceive_writeup(cloud)
    rows = []
    for c in result.clusters:
        normals = estimate_normals(c.points, config.normal_radius, config.normal_max_nn, c.viewpoint)
        if config.normal_frame == "view":  # the features the model knows: normals turned to face the camera's way
            normals = view_frame_normals(normals, c.points, c.viewpoint)
        rows.append(np.concatenate([loop_features(c.colors, normals, config), extents(c.points)]))
    if not rows:
        return [], result.centroids
    X = np.stack(rows)
    predicted = classifier.pipeline.predict(X)
    test = classifier.novelty
    far = test.distances(colour_part(X, config), predicted) > test.threshold
    return [UNKNOWN if f else classifier.classes[i] for i, f in zip(predicted, far)], result.centroids


def _timed(fn, *args) -> tuple:
    """(fn(*args), wall ms, processor ms of the whole process: the baseline's Open3D normals run on several threads)."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, 1000 * (time.perf_counter() - wall), 1000 * (time.process_time() - cpu)


def against(folder, clouds: dict, classifier, repeats: int) -> dict:
    """Ours and another checkout's `recognize` (package `workbook_main` in `folder`), alternating, per frame:
    median wall and processor ms of each and theirs / ours; the labels and centroids compared bit for bit."""
    theirs = their(folder, "recognition")
    their_cloud = their(folder, "geometry").Cloud
    their_classifier = theirs.default_classifier()
    out = {}
    for world, cloud in clouds.items():
        copy = their_cloud(**{f.name: getattr(cloud, f.name) for f in fields(cloud)})
        times = {"ours": ([], []), "theirs": ([], [])}
        theirs.recognize(copy, their_classifier)   # warm up
        for _ in range(repeats):
            for who, fn, c, m in (("ours", recognize, cloud, classifier), ("theirs", theirs.recognize, copy,
                                                                             their_classifier)):
                rec, wall, cpu = _timed(fn, c, m)
                times[who][0].append(wall)
                times[who][1].append(cpu)
                got = (who, rec.labels, rec.centroids.tobytes())
                if who == "ours":
                    ours_got = got
                elif got[1:] != ours_got[1:]:
                    raise SystemExit(f"world {world}: {folder} labels or centroids differ from ours")
        row = {f"{who}_{kind}_ms": round(statistics.median(t[k]), 2)
               for who, t in times.items() for k, kind in ((0, "wall"), (1, "cpu"))}
        row["theirs_over_ours_wall"] = round(row["theirs_wall_ms"] / row["ours_wall_ms"], 2)
        row["theirs_over_ours_cpu"] = round(row["theirs_cpu_ms"] / row["ours_cpu_ms"], 2)
        out[f"world{world}"] = row
    total = {k: sum(r[k] for r in out.values()) for k in ("ours_cpu_ms", "theirs_cpu_ms")}
    out["three_frames"] = {**{k: round(v, 2) for k, v in total.items()},
                           "theirs_over_ours_cpu": round(total["theirs_cpu_ms"] / total["ours_cpu_ms"], 2)}
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3 if quick() else 15)
    parser.add_argument("--against", metavar="DIR", help="also time the package workbook_main in DIR (see above)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    classifier = load_model(DEFAULT_MODEL)
    config = FeatureConfig()
    clouds = {}
    for world in (1, 2, 3):
        with build_scene(world) as scene:
            clouds[world] = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    recognize(clouds[1], classifier)  # warm up
    results = {}
    for world, cloud in clouds.items():
        ours_t, base_t, ours_c, base_c = [], [], [], []
        for _ in range(args.repeats):
            rec, wall, cpu = _timed(recognize, cloud, classifier)
            ours_t.append(wall)
            ours_c.append(cpu)
            (labels, _), wall, cpu = _timed(baseline, cloud, classifier, config)
            base_t.append(wall)
            base_c.append(cpu)
        assert sorted(labels) == sorted(rec.labels)  # the same answer
        row = {"objects": len(rec.labels), "ours_ms": round(statistics.median(ours_t), 1),
               "baseline_ms": round(statistics.median(base_t), 1),
               "ours_cpu_ms": round(statistics.median(ours_c), 2), "baseline_cpu_ms": round(statistics.median(base_c), 2)}
        row["ratio"] = round(statistics.median(base_t) / statistics.median(ours_t), 1)
        row["cpu_ratio"] = round(statistics.median(base_c) / statistics.median(ours_c), 1)
        results[f"world{world}"] = row
    total = {k: sum(r[f"{k}_ms"] for r in results.values()) for k in ("ours", "baseline", "ours_cpu", "baseline_cpu")}
    out = {"benchmark": "recognition", "repeats": args.repeats, "results": results,
           "overall_ratio": round(total["baseline"] / total["ours"], 1),
           "overall_cpu_ratio": round(total["baseline_cpu"] / total["ours_cpu"], 1)}
    if args.against:
        out["against"] = against(args.against, clouds, classifier, args.repeats)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"cloud in, labelled centroids out; median of {args.repeats} runs per world")
    for world, r in results.items():
        print(f"{world}: {r['objects']} objects, ours {r['ours_ms']:.1f} ms, baseline {r['baseline_ms']:.1f} ms, "
              f"ratio {r['ratio']}x")
    print(f"all three frames: ours {total['ours']:.1f} ms, baseline {total['baseline']:.1f} ms, "
          f"ratio {out['overall_ratio']}x; processor time: ours {total['ours_cpu']:.1f} ms, baseline "
          f"{total['baseline_cpu']:.1f} ms, ratio {out['overall_cpu_ratio']}x")
    for world, r in out.get("against", {}).items():
        print(f"{world}: ours {r['ours_cpu_ms']:.1f} ms, {args.against} {r['theirs_cpu_ms']:.1f} ms processor, "
              f"theirs / ours {r['theirs_over_ours_cpu']}x"
              + (f" (wall {r['ours_wall_ms']:.1f} and {r['theirs_wall_ms']:.1f} ms)" if "ours_wall_ms" in r else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
