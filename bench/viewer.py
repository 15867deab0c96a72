"""Benchmark: drawing a collision map of thousands of voxels in meshcat.

Side by side in one process, alternating, on the same map (4 000 voxels of
2 cm: a table top and a cluster), to a fresh meshcat server:

* ours: `workbook.view.show_voxels`, every cube in one merged triangle
  mesh, one message to the server;
* baseline: one meshcat box per voxel (a set_object and a set_transform
  each), the plain way to draw them.

Prints the median milliseconds of each and the ratio. Both draw every voxel
(the baseline counts the boxes it sent; tests/test_viewer.py checks that
ours sends one mesh of 12 triangles per voxel).

    python bench/viewer.py [--voxels N] [--repeats N] [--json]
"""
from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
import time

import numpy as np

from workbook import quick
from workbook.view import start_viewer, show_voxels


def the_map(voxels: int, size: float = 0.02) -> dict:
    """A dict name -> (M, 3) voxel centres like Planner.map_voxels: a table
    top of `voxels - 2` cubes at z = 0.61 m and a cluster of two."""
    rng = np.random.default_rng(1)
    side = int(np.ceil(np.sqrt(voxels))) + 8
    cells = rng.permutation(side * side)[:voxels - 2]
    table = (np.column_stack(np.divmod(cells, side)) + 0.5) * size
    return {"table": np.column_stack([table, np.full(len(table), 0.61)]),
            "cluster:0": np.array([[0.5, 0.0, 0.65], [0.5, 0.0, 0.67]])}


def per_voxel_boxes(vis, voxels: dict, size: float, path: str = "bench/boxes"):
    """Baseline: one meshcat box per voxel."""
    import meshcat.geometry as g
    import meshcat.transformations as tf
    vis[path].delete()
    material = g.MeshLambertMaterial(color=0x8c99b3, opacity=0.5)
    box = g.Box([size] * 3)
    i = 0
    for centres in voxels.values():
        for centre in centres:
            vis[path][str(i)].set_object(box, material)
            vis[path][str(i)].set_transform(tf.translation_matrix(centre))
            i += 1
    return i


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--voxels", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3 if quick() else 7)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    voxels, size = the_map(args.voxels), 0.02
    m = sum(len(v) for v in voxels.values())
    with contextlib.redirect_stdout(sys.stderr):   # meshcat prints its URL; --json keeps stdout for JSON
        vis = start_viewer()
    ours_t, base_t = [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        show_voxels(vis, voxels, size, path="bench/mesh")
        ours_t.append(1000 * (time.perf_counter() - t))
        t = time.perf_counter()
        boxes = per_voxel_boxes(vis, voxels, size)
        base_t.append(1000 * (time.perf_counter() - t))
    if boxes != m:
        print(f"bench/viewer.py: the baseline drew {boxes} boxes for {m} voxels", file=sys.stderr)
        return 1
    ours, base = statistics.median(ours_t), statistics.median(base_t)
    out = {"benchmark": "viewer", "voxels": m, "repeats": args.repeats, "ours_ms": round(ours, 1),
           "baseline_ms": round(base, 1), "ratio": round(base / ours, 1)}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"collision map of {m} voxels in meshcat: one merged mesh {ours:.0f} ms, one box per voxel "
              f"{base:.0f} ms, ratio {base / ours:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
