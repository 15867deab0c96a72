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

Prints median milliseconds per frame and the ratio.

    python bench/recognition.py [--repeats N] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from features import loop_features  # noqa: E402  (the baseline's per-point histograms)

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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3 if quick() else 15)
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
        ours_t, base_t = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            rec = recognize(cloud, classifier)
            t1 = time.perf_counter()
            labels, _ = baseline(cloud, classifier, config)
            t2 = time.perf_counter()
            ours_t.append(1000 * (t1 - t0))
            base_t.append(1000 * (t2 - t1))
        assert sorted(labels) == sorted(rec.labels)  # the same answer
        results[f"world{world}"] = {"objects": len(rec.labels), "ours_ms": round(statistics.median(ours_t), 1),
                                    "baseline_ms": round(statistics.median(base_t), 1)}
        results[f"world{world}"]["ratio"] = round(statistics.median(base_t) / statistics.median(ours_t), 1)
    total = {k: sum(r[f"{k}_ms"] for r in results.values()) for k in ("ours", "baseline")}
    out = {"benchmark": "recognition", "repeats": args.repeats, "results": results,
           "overall_ratio": round(total["baseline"] / total["ours"], 1)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"cloud in, labelled centroids out; median of {args.repeats} runs per world")
    for world, r in results.items():
        print(f"{world}: {r['objects']} objects, ours {r['ours_ms']:.1f} ms, baseline {r['baseline_ms']:.1f} ms, "
              f"ratio {r['ratio']}x")
    print(f"all three frames: ours {total['ours']:.1f} ms, baseline {total['baseline']:.1f} ms, "
          f"ratio {out['overall_ratio']}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
