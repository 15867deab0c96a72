"""Benchmark: feature extraction per cluster against per-point Python loops.

On the clusters of world 3, in one process, median milliseconds per cluster:

* ours: `workbook.perception.cluster_features` with the normals given (the
  histograms and the box, vectorised);
* baseline: the write-ups' way, a Python loop over the points converting each
  colour to HSV with matplotlib's rgb_to_hsv, one point at a time, and
  appending it to lists, then np.histogram per channel; the same loop over
  the normals.

Both get the same normals (Open3D's, per cluster, timed separately; the
pipeline's own, from the image grid, are timed in bench/recognition.py).
Prints the ratio.

    python bench/features.py [--repeats N] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from matplotlib.colors import rgb_to_hsv

from workbook import quick
from workbook.sim import Camera, frame_to_cloud, build_scene
from workbook.perception import FeatureConfig, cluster_features, estimate_normals, view_frame_normals, perceive


def loop_features(colors, normals, config: FeatureConfig):
    """Baseline: per-point loops, as the write-ups built their histograms
    (of the normals as given: turned into the view frame by the caller)."""
    channels = ([], [], [])
    for rgb in colors:
        h, s, v = rgb_to_hsv([[list(rgb)]])[0][0]
        channels[0].append(h)
        channels[1].append(s)
        channels[2].append(v)
    parts = [np.histogram(c, bins=config.colour_bins, range=(0, 1))[0] for c in channels]
    nx, ny, nz = [], [], []
    for x, y, z in normals:
        nx.append(x)
        ny.append(y)
        nz.append(z)
    parts += [np.histogram(c, bins=config.normal_bins, range=(-1, 1))[0] for c in (nx, ny, nz)]
    features = np.concatenate(parts).astype(float)
    return features / len(colors)


def median_ms(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(1000 * (time.perf_counter() - t0))
    return statistics.median(times)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3 if quick() else 15)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with build_scene(3) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    clusters = perceive(cloud).clusters
    config = FeatureConfig(extents=False)  # the baseline has no box either
    normals = [estimate_normals(c.points, config.normal_radius, config.normal_max_nn, c.viewpoint) for c in clusters]
    turned = [view_frame_normals(n, c.points, c.viewpoint) if config.normal_frame == "view" else n
              for c, n in zip(clusters, normals)]   # the loop bins normals as given; ours turns them itself
    for c, n, t in zip(clusters, normals, turned):  # the same histograms, give or take a value on a bin edge
        diff = np.abs(cluster_features(c, config, n) - loop_features(c.colors, t, config))
        assert diff.max() <= 1.0 / len(c) + 1e-12 and diff.sum() <= 4.0 / len(c) + 1e-12
    ours = [median_ms(lambda: cluster_features(c, config, n), args.repeats) for c, n in zip(clusters, normals)]
    base = [median_ms(lambda: loop_features(c.colors, t, config), args.repeats) for c, t in zip(clusters, turned)]
    est = [median_ms(lambda: estimate_normals(c.points, config.normal_radius, config.normal_max_nn, c.viewpoint),
                     args.repeats) for c in clusters]
    result = {"benchmark": "features", "clusters": len(clusters), "points": [len(c) for c in clusters],
              "ours_ms_per_cluster": round(statistics.mean(ours), 3),
              "loop_ms_per_cluster": round(statistics.mean(base), 3),
              "ratio": round(sum(base) / sum(ours), 1),
              "normals_ms_per_cluster": round(statistics.mean(est), 3)}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"world 3, {len(clusters)} clusters of {min(result['points'])}-{max(result['points'])} points, "
          f"median of {args.repeats} runs")
    print(f"histograms, ours:          {result['ours_ms_per_cluster']:8.3f} ms per cluster")
    print(f"histograms, per-point loop: {result['loop_ms_per_cluster']:7.3f} ms per cluster")
    print(f"ratio: {result['ratio']}x   (normal estimation, the same in both: "
          f"{result['normals_ms_per_cluster']:.2f} ms per cluster)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
