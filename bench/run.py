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

`--against DIR`: instead of 1., the main job of this checkout and of the
package `workbook_main` in DIR (another checkout's `workbook`, renamed: see
bench/_against.py) side by side in this process, alternating, `--repeats`
rounds (each round runs both, the first of them swapped from round to
round); prints each side's median processor time (`time.process_time`,
which other programs on a shared machine hardly inflate) and wall time,
the ratios (DIR's over ours) and the load average.

Exits 1 if the two checks disagree on any configuration, or if the job
does not place all 16 objects, or (with --against) unless every run of
both places 16 of 16 and writes the same files (output_1..3.yaml and the
three snapshots, byte for byte) and the same reports but for their
seconds and paths: a timing is only worth printing for the same answers
and the work done.

    python bench/run.py [--checks N] [--skip-job] [--against DIR [--repeats R]] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as pb

from workbook import quick
from workbook.manipulation import Picker, perception_map
from workbook.sim import build_scene
from workbook.jobs import run_world

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/ itself, for its helper when loaded by path
from _against import their  # noqa: E402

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


WORLDS = (1, 2, 3)
_PER_RUN = ("seconds", "snapshot", "requests_file")   # what may differ between two runs of the same job


def _outcome(value):
    """A report's JSON without the keys of _PER_RUN (its seconds and file paths), at every depth."""
    if isinstance(value, dict):
        return {k: _outcome(v) for k, v in value.items() if k not in _PER_RUN}
    if isinstance(value, list):
        return [_outcome(v) for v in value]
    return value


def timed_job(run) -> dict:
    """The main job on worlds 1-3 with `run` (a `run_world`) into a fresh folder: its processor and wall
    seconds, what it placed, the reports' outcomes and the bytes of every file it wrote."""
    with tempfile.TemporaryDirectory() as tmp:
        c0, t0 = time.process_time(), time.perf_counter()
        reports = [run(w, out_dir=tmp) for w in WORLDS]
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        files = {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir())}
    return {"cpu": cpu, "wall": wall, "placed": sum(r.placed_correctly for r in reports),
            "requested": sum(r.requested for r in reports), "outcome": _outcome([r.to_json() for r in reports]),
            "files": files}


def against(folder: str, repeats: int) -> dict:
    """Ours and `folder`'s main job side by side (see the module docstring): medians, ratios and checks."""
    theirs = their(folder, "jobs").run_world
    # both sides' models loaded before the first timing (each package keeps its own)
    their(folder, "recognition").default_classifier()
    from workbook.recognition import default_classifier
    default_classifier()
    load = [os.getloadavg()[0]]
    runs = {"ours": [], "theirs": []}
    for k in range(repeats):
        for who in (("ours", "theirs") if k % 2 == 0 else ("theirs", "ours")):
            runs[who].append(timed_job(run_world if who == "ours" else theirs))
            load.append(os.getloadavg()[0])
    every = runs["ours"] + runs["theirs"]
    first = every[0]
    out = {"repeats": repeats, "against": folder, "load_average": [round(x, 2) for x in load],
           "all_placed": all(r["placed"] == r["requested"] for r in every),
           "placed": [f"{r['placed']}/{r['requested']}" for r in every],
           "same_files": all(r["files"] == first["files"] for r in every), "files": sorted(first["files"]),
           "same_reports": all(r["outcome"] == first["outcome"] for r in every)}
    for who, rs in runs.items():
        out[who] = {"cpu_s": round(statistics.median(r["cpu"] for r in rs), 2),
                    "wall_s": round(statistics.median(r["wall"] for r in rs), 2),
                    "cpu_each": [round(r["cpu"], 2) for r in rs], "wall_each": [round(r["wall"], 2) for r in rs]}
    out["cpu_ratio"] = round(out["theirs"]["cpu_s"] / out["ours"]["cpu_s"], 2)
    out["wall_ratio"] = round(out["theirs"]["wall_s"] / out["ours"]["wall_s"], 2)
    out["ok"] = out["all_placed"] and out["same_files"] and out["same_reports"]
    return out


def print_against(a: dict):
    print(f"main job, worlds 1-3, side by side with {a['against']} ({a['repeats']} rounds, alternating; "
          f"load average {min(a['load_average']):.1f} to {max(a['load_average']):.1f}):")
    for who in ("ours", "theirs"):
        r = a[who]
        print(f"  {who:6s}: processor {r['cpu_s']:.1f} s, wall {r['wall_s']:.1f} s "
              f"(each run: {', '.join(map(str, r['cpu_each']))} s processor, {', '.join(map(str, r['wall_each']))} s wall)")
    print(f"  ratio (theirs / ours): processor {a['cpu_ratio']:.2f}x, wall {a['wall_ratio']:.2f}x; placed "
          f"{', '.join(a['placed'])}; files {'identical' if a['same_files'] else 'DIFFERENT'} "
          f"({', '.join(a['files'])}); reports {'identical' if a['same_reports'] else 'DIFFERENT'} "
          "but for seconds and paths")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checks", type=int, default=50 if quick() else 400)
    parser.add_argument("--skip-job", action="store_true", help="only the collision-check comparison")
    parser.add_argument("--against", metavar="DIR", help="the main job side by side with DIR's workbook_main")
    parser.add_argument("--repeats", type=int, default=1 if quick() else 2, help="rounds of --against")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = {}
    if args.against and not args.skip_job:
        out["against"] = against(args.against, args.repeats)
        if not out["against"]["ok"]:
            print("bench/run.py: the two main jobs did not both place every object with the same files and "
                  "reports: no timing", file=sys.stderr)
            if args.json:
                print(json.dumps(out, indent=2))
            return 1
    elif not args.skip_job:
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
    if "against" in out:
        print_against(out["against"])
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
