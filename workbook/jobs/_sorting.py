"""The main job: a world's objects perceived, recognised and sorted into their boxes by the PR2.

    with build_scene(3) as scene:
        report = run_scene(scene)                  # perceive, recognise, pick, place: a RunReport
    report.placed_correctly                        # judged from the physics

    report = run_world(1, out_dir="out")           # the same, with output_1.yaml and a snapshot

Success is read from the physics once everything has settled (see
`workbook.jobs.judge_run`): an object counts as placed when its origin (the
middle of its base) lies within the right box's walls and below its rim, one
request per object.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from tqdm.auto import tqdm

from ..sim import Camera, frame_to_cloud, build_scene
from ..learning import UNKNOWN
from ..manipulation import FailureKind, Picker, PickParams
from ..base import object_of
from ..perception import majority_label, match_clusters
from ..view import plot_images, save_figure, snapshot
from ._judge import up_axes, disturbed, judge_run, knocked_off, on_tables, settle
from ._report import PickRecord, RunReport, SeenCluster
from ..recognition import (Recognition, load_requests, plan_requests, recognize, write_requests, fuse, look_around,
    object_tables, perceive_tables)
from ..world import load_pick_list


def recognise_tables(scene, classifier=None, seed: int = 0) -> tuple:
    """Objects on several tables: turn to look at each, fuse the views,
    perceive table by table and label the clusters. Returns (Recognition,
    the true name of each cluster's majority of points, or None)."""
    views = look_around(scene, seed=seed)
    found = perceive_tables(fuse([v.cloud for v in views]), scene.world, views)
    rec = recognize(found, classifier)   # its clusters: found's, with fragments joined or dropped
    truth = [None if (k := majority_label(c)) is None else c.names[k] for c in rec.perception.clusters]
    return rec, truth


def recognise_view(scene, classifier=None, seed: int = 0) -> tuple:
    """One table: render the torso camera once, perceive and label. Returns
    (Recognition, the true object of each cluster, or None)."""
    cloud = frame_to_cloud(Camera.from_scene(scene, base_yaw=scene.robot.base_yaw()).render(seed=seed))
    rec = recognize(cloud, classifier)
    return rec, [m.object for m in match_clusters(rec.perception, cloud)]


def _request_entries(requests: dict, world, out_dir) -> tuple:
    """(the requests' file or None, their entries with 'pick' and 'place' (3,) m):
    read back from `out_dir/output_N.yaml` when `out_dir` is given."""
    if out_dir is not None:
        out_file = write_requests(requests, Path(out_dir) / f"output_{world.test_scene_num}.yaml")
        return out_file, load_requests(out_file)
    return None, [{**r, "pick": np.array([r["pick_pose"]["position"][k] for k in "xyz"]),
                   "place": np.array([r["place_pose"]["position"][k] for k in "xyz"])}
                  for r in requests["object_list"]]


def _pick_watched(scene, picker: Picker, entry, box, true_name, attempts: int) -> PickRecord:
    """One request picked with at most `attempts` attempts, its neighbours
    watched (see `disturbed`), judged once the physics has settled (see
    `settle`: a counted number of steps, so that an object still sliding
    off the table when the arm is home is seen off it): the PickRecord of
    the picker's result, with what it did to its neighbours."""
    resting, ups = set(on_tables(scene, picker.params)), up_axes(scene)
    r = picker.pick_and_place(entry, box, judge=true_name, attempts=attempts)
    settle(scene, picker.params)
    return PickRecord.of(r, disturbed(scene, resting, ups, true_name, picker.params))


def _execute_requests(scene, picker: Picker, entries, rec: Recognition, truth, pick_list, progress: bool) -> tuple:
    """Pick and place every request entry with its arm. The pick list's
    order is a preference: a request that finds no free grasp (NO_GRASP) on
    its first attempt while others wait is put after them, and tried again
    (from a fresh view, with the attempts it has left) once they are done;
    a first attempt that fails otherwise goes on at once with the rest. Each
    request is put back at most once, so the run is bounded by counts.
    Returns (a list, in the entries' order, of (PickRecord, the true name of
    the cluster nearest its pick pose, that object's right box), the order
    the requests were carried out in (their indices))."""
    world = scene.world
    boxes_by_arm = {b.arm: b for b in world.boxes}
    group_box = {b.group: b for b in world.boxes}
    groups = {item.name: item.group for item in pick_list.items}
    attempts = picker.params.max_attempts
    queue, first, done, order, waited = list(range(len(entries))), {}, {}, [], set()
    bar = tqdm(total=len(entries), desc=f"world {world.name}", unit="object") if progress else None
    while queue:
        i = queue.pop(0)
        entry = entries[i]
        k = int(np.argmin(np.linalg.norm(rec.centroids - entry["pick"], axis=1)))
        true_name = truth[k]
        defer = i not in first and bool(queue) and attempts >= 2
        left = 1 if defer else attempts - (first[i].attempts if i in first else 0)
        box = boxes_by_arm[entry["arm_name"]]
        r = _pick_watched(scene, picker, entry, box, true_name, left)
        if defer and r.failure is not None and not r.failure.kind.ends_request:
            first[i] = r
            if r.failure.kind is FailureKind.NO_GRASP:      # no free grasp: wait behind the others
                queue.append(i)
                waited.add(i)
                continue
            r = _pick_watched(scene, picker, entry, box, true_name, attempts - 1)   # anything else: at once
        if i in first:      # one request, all its attempts
            r = first[i].then(r, deferred=i in waited)
        r = replace(r, label_correct=true_name is not None and object_of(true_name) == entry["object_name"])
        done[i] = (r, true_name, group_box.get(groups.get(object_of(true_name))))   # true_name: an instance, e.g. soap#2
        order.append(i)
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return [done[i] for i in range(len(entries))], order


def run_scene(scene, *, pick_list=None, classifier=None, seed: int = 0, assist: bool = False,
              params: PickParams = PickParams(), out_dir=None, progress: bool = False) -> RunReport:
    """The main job on a built scene: render, recognise, write the requests
    (`out_dir/output_N.yaml` when `out_dir` is given), then execute every
    request with its arm (see `picker.Picker`, shaped by `params`). Returns a
    RunReport: one PickRecord per request (object, whether its label was
    right, arm, placed in the right box, seconds, attempts, failure: a
    failures.Failure that renders as the report's text) and the physics
    checks (objects knocked off the table, the robot's deepest penetration
    of a table or box)."""
    t0 = time.perf_counter()
    world = scene.world
    if pick_list is None:
        pick_list = load_pick_list(world.test_scene_num, scene.catalogue, groups=[b.group for b in world.boxes])
    looked_around = len(object_tables(world)) > 1
    rec, truth = (recognise_tables if looked_around else recognise_view)(scene, classifier, seed)
    requests = plan_requests(rec, pick_list, world.boxes, world.test_scene_num)
    out_file, entries = _request_entries(requests, world, out_dir)
    picker = Picker(scene, seed=seed, assist=assist, params=params, classifier=classifier)
    try:
        rows, order = _execute_requests(scene, picker, entries, rec, truth, pick_list, progress)
    finally:
        picker.close()
    # Judged once everything has come to rest: each object inside the box of its true group, once.
    rows, settled = judge_run(scene, rows, params)
    distractors = {p.name for p in world.objects if p.distractor}
    clusters = tuple(map(SeenCluster.of, rec.labels, truth, rec.confidence, rec.centroids))
    catalogue_objects = [p.name for p in world.objects if not p.distractor]
    return RunReport(
        world=world.name, test_scene_num=world.test_scene_num, clusters=clusters, looked_around=looked_around,
        recognised=tuple(sorted({c.object for c in clusters if c.object is not None
                                 and object_of(c.object) == c.label} & set(catalogue_objects))),
        distractors_labelled=tuple(sorted(c.object for c in clusters
                                          if c.object in distractors and c.label != UNKNOWN)),
        requests_file=None if out_file is None else str(out_file),
        rows=rows, not_found=tuple(requests["not_found"]),
        order=tuple(rows[i].object for i in order), reordered=order != sorted(order),
        knocked_off=tuple(knocked_off(scene, params)), on_tables=tuple(on_tables(scene, params)),
        settle_steps=settled, max_penetration_m=round(picker.monitor.penetration, 4),
        assist=assist, seconds=round(time.perf_counter() - t0, 2))


def run_world(world, *, catalogue=None, classifier=None, seed: int = 0, assist: bool = False,
              params: PickParams = PickParams(), out_dir="out", gui: bool = False, progress: bool = False,
              pick_list=None) -> RunReport:
    """Build `world` (1, 2, 3, 'challenge', a path or a World), run the main
    job on it (see `run_scene`; `pick_list` a PickList, default the world's
    own), write `out_dir/output_N.yaml` and a PNG snapshot of the scene
    afterwards; returns the RunReport with its `snapshot`."""
    with build_scene(world, catalogue, gui=gui) as scene:
        report = run_scene(scene, pick_list=pick_list, classifier=classifier, seed=seed, assist=assist,
                           params=params, out_dir=out_dir, progress=progress)
        image = snapshot(scene)
    png = Path(out_dir) / f"run_{report.world}.png"
    fig = plot_images([image], [f"{report.world}: {report.placed_correctly} of {report.requested} placed"],
                      size=8.0)
    save_figure(fig, png)
    plt.close(fig)
    return replace(report, snapshot=str(png))
