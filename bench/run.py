"""Benchmark: the main job, and the collision check that dominates its planning.

1. The main job (`python -m workbook run --world all`: perceive, recognise,
   write the requests and pick-and-place every object in worlds 1, 2 and 3)
   timed by wall clock against its budget of 180 s on the 2-core machine;
   the ratio printed is budget / wall time (above 1: inside the budget).
2. Side by side in one process, alternating: one collision check of an arm
   configuration against the collision map of world 3,
   * ours: voxels merged into runs along x, 16 boxes to a compound body,
     with a bounding-box broad phase (`workbook.manipulation.Planner`);
   * baseline: one PyBullet body per voxel, every body asked for its
     closest points (the plain way to put a voxel map into PyBullet).
   Prints the mean microseconds of processor time per check (and of wall
   time, which other processes on a shared machine inflate) and the ratio.

Exits 1 if the two checks disagree on any configuration, or if the job
does not place all 16 objects: a timing is only worth printing for the same
answers and the work done.

    python bench/run.py [--checks N] [--skip-job] [--json]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time

import numpy as np
import pybullet as pb

from workbook import quick
from workbook.manipulation import Picker, perception_map
from workbook.sim import build_scene
from workbook.jobs import run_world

BUDGET_S = 180.0
# The checks' clocks: this thread's processor time (PyBullet's DIRECT client computes in it), which the
# other processes on a shared machine do not inflate, and the wall clock, which they do, the longer
# check the more: a ratio of wall times went from 10x to 64x with the machine's load.
CLOCKS = {"cpu": time.thread_time, "wall": time.perf_counter}


def per_voxel_bodies(planner):
    """The baseline map: one static box body per voxel of planner.map_voxels."""
    half = [planner.voxel / 2] * 3
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=planner.client)
    bodies = []
    for centres in planner.map_voxels.values():
        if len(centres):
            out = pb.createMultiBody(0, col, batchPositions=centres.tolist(), physicsClientId=planner.client)
            bodies += list(out) if isinstance(out, (list, tuple)) else [out]
    return bodies


def baseline_check(planner, side, q, bodies) -> bool:
    robot = planner.robot
    robot.set_arm(side, q)
    arm = set(robot.arm_links(side))
    for body in list(planner.furniture.values()) + bodies:
        if any(c[3] in arm for c in pb.getClosestPoints(robot.body, body, planner.margin, physicsClientId=planner.client)):
            return False
    _, self_pairs = planner.arm_pairs[side]     # the same self-collision pairs as ours
    return not any(pb.getClosestPoints(robot.body, robot.body, 0.0, linkIndexA=a, linkIndexB=b,
                                       physicsClientId=planner.client) for a, b in self_pairs)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checks", type=int, default=50 if quick() else 400)
    parser.add_argument("--skip-job", action="store_true", help="only the collision-check comparison")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = {}
    if not args.skip_job:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            reports = [run_world(w, out_dir=tmp) for w in (1, 2, 3)]
            wall = time.perf_counter() - t0
        out["job"] = {"seconds": round(wall, 1), "budget_s": BUDGET_S, "budget_ratio": round(BUDGET_S / wall, 2),
                      "placed": sum(r.placed_correctly for r in reports),
                      "requested": sum(r.requested for r in reports)}
    with build_scene(3) as scene:
        picker = Picker(scene)
        perception, _ = picker.look()
        planner = picker.planner
        planner.sync(picker.robot)
        planner.set_map(*perception_map(perception, planner.voxel))
        bodies = per_voxel_bodies(planner)
        rng = np.random.default_rng(0)
        side = "left"
        qs = [rng.uniform(planner.robot.lower[side], planner.robot.upper[side]) for _ in range(args.checks)]
        # the same answers, or the comparison means nothing
        agree = sum(planner.free(side, q) == baseline_check(planner, side, q, bodies) for q in qs)
        if agree != len(qs):
            picker.close()
            print(f"bench/run.py: ours and the baseline disagree on {len(qs) - agree} of {len(qs)} "
                  "collision checks", file=sys.stderr)
            return 1
        times = {clock: ([], []) for clock in CLOCKS}
        for q in qs:
            for check, kept in ((lambda: planner.free(side, q), 0), (lambda: baseline_check(planner, side, q, bodies), 1)):
                start = {clock: fn() for clock, fn in CLOCKS.items()}
                check()
                for clock, fn in CLOCKS.items():
                    times[clock][kept].append(fn() - start[clock])
        picker.close()
    (ours, base), (ours_wall, base_wall) = ((sum(t[0]) / len(qs) * 1e6, sum(t[1]) / len(qs) * 1e6)
                                            for t in (times["cpu"], times["wall"]))
    out["collision_check"] = {"checks": args.checks, "voxels": int(sum(len(v) for v in planner.map_voxels.values())),
                              "agree": agree, "ours_us": round(ours, 1), "baseline_us": round(base, 1),
                              "ratio": round(base / ours, 1), "ours_wall_us": round(ours_wall, 1),
                              "baseline_wall_us": round(base_wall, 1), "wall_ratio": round(base_wall / ours_wall, 1)}
    failed = "job" in out and out["job"]["placed"] != out["job"]["requested"]
    if failed:   # the time of a job that did not do its work is no benchmark
        print(f"bench/run.py: the main job placed {out['job']['placed']} of {out['job']['requested']}",
              file=sys.stderr)
    if args.json:
        print(json.dumps(out, indent=2))
        return int(failed)
    if "job" in out:
        j = out["job"]
        print(f"main job, worlds 1-3: {j['placed']}/{j['requested']} placed in {j['seconds']:.0f} s "
              f"(budget {BUDGET_S:.0f} s: {j['budget_ratio']:.1f}x inside it)")
    c = out["collision_check"]
    print(f"collision check, world 3 map of {c['voxels']} voxels, {c['checks']} random arm configurations "
          f"({c['agree']} same answers), mean processor time: ours {c['ours_us']:.0f} us, one body per voxel "
          f"{c['baseline_us']:.0f} us, ratio {c['ratio']:.1f}x (wall clock: {c['ours_wall_us']:.0f} and "
          f"{c['baseline_wall_us']:.0f} us, {c['wall_ratio']:.1f}x)")
    return int(failed)


if __name__ == "__main__":
    sys.exit(main())
