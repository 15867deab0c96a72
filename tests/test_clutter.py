"""Random clutter: seeded scenes, visible fractions, accuracy by visibility,
and pick-and-place on the families' CI slices, the same wherever it runs."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbook.cli import CLUTTER_FAMILIES
from workbook.jobs import (CLEARANCE, CLOSE_GAPS, FAMILIES, accuracy_by_visibility, clutter_scene,
    failures_by_kind, pick_figures, pick_pose_accuracy, picks_disturbing, run_clutter, run_clutter_picks)
from workbook import quick
from workbook.base import WorkbookError


# The committed evaluation (`make evaluate`, docs/evaluation/report.json): the README quotes its figures
# (tests/test_evaluation.py checks that it does); the CI slices below assert them.
REPORT = Path(__file__).resolve().parents[1] / "docs" / "evaluation" / "report.json"
SLICE_TOLERANCE = 1   # objects: another processor's floating-point paths may move one object across a threshold


def measured(name: str) -> dict:
    """The committed report's figures of the evaluation `name`."""
    return json.loads(REPORT.read_text())["evaluations"][name]["figures"]


@pytest.fixture(scope="module")
def close_slice() -> dict:
    """run --clutter's pick-and-place on the close family's CI slice (its first scenes, as the committed
    evaluation names them) on 2 joblib processes, run once for the tests below that read or compare it."""
    from workbook.base import Backend
    return run_clutter_picks(measured("pick_and_place_close_50")["slice"]["scenes"], seed=0, family="close",
                             backend=Backend(workers=2))


def as_text(records) -> list:
    """Records as they read back from --json (each failure as its text)."""
    return json.loads(json.dumps(records, default=str))


def test_a_scene_is_the_same_for_the_same_seed_and_holds_3_to_8_objects():
    a, b = clutter_scene(4, seed=7), clutter_scene(4, seed=7)
    assert a == b
    assert 3 <= len(a) <= 8 and len({r["object"] for r in a}) == len(a)
    assert all(0.0 <= r["visible"] <= 1.0 for r in a)
    assert clutter_scene(5, seed=7) != a


def test_accuracy_by_visibility_bins_the_records():
    records = [{"visible": v, "correct": c} for v, c in ((0.1, False), (0.3, True), (0.6, True), (0.9, True),
                                                          (0.95, False), (1.0, True))]
    rows = accuracy_by_visibility(records)
    assert [r["objects"] for r in rows] == [1, 1, 1, 3, 4]
    assert rows[-1]["summary"] and rows[-1]["accuracy"] == 0.75


# The clutter figures (series 0, 50 scenes each) are the committed evaluation's (docs/evaluation/report.json,
# which the README quotes: tests/test_evaluation.py), asserted with a tolerance: other processors take other
# floating-point paths in the libraries, which can move an object or two across a threshold, so each rate
# may differ from the report's by RATE_TOLERANCE (1.5 percentage points, about 4 of the 270 objects) and
# each count of objects by COUNT_TOLERANCE of it (2%).
RATE_TOLERANCE = 0.015
COUNT_TOLERANCE = 0.02
EXAMPLE = {"correct": 268, "objects": 273, "within_2cm": 264}   # figures for the check's own test


def evaluated(family: str) -> dict:
    """The committed evaluation's recognition figures of `family`'s 50 scenes."""
    f = measured(f"recognition_{family}_50")
    return {"correct": f["correct"], "objects": f["objects"], "within_2cm": f["pick_within_2cm"]}


def assert_readme_figures(records, readme):
    """The records' accuracy (objects at least half visible, labelled right) and pick-pose share
    (of those, within 2 cm) at the README's figures, within the stated tolerances."""
    well_visible = accuracy_by_visibility(records)[-1]
    assert well_visible["summary"] and well_visible["from"] == 0.5   # at least half visible
    assert well_visible["objects"] == pytest.approx(readme["objects"], rel=COUNT_TOLERANCE), well_visible
    assert well_visible["accuracy"] == pytest.approx(readme["correct"] / readme["objects"], abs=RATE_TOLERANCE), \
        well_visible
    pick = pick_pose_accuracy(records)
    assert pick["objects"] == well_visible["correct"]
    assert pick["share"] == pytest.approx(readme["within_2cm"] / readme["correct"], abs=RATE_TOLERANCE), pick


def test_the_spread_series_0_labels_its_well_visible_objects_and_places_pick_poses_at_the_evaluations_rates():
    # series 0; about 10 s on two cores, so quick mode runs it too. 96.0% with Euclidean clustering; 97.1%
    # with the edge-aware segmentation (s16); 98.2% with its seam test (Comparator.seams)
    records = run_clutter(50, seed=0)
    assert_readme_figures(records, evaluated("spread"))
    assert any(r["visible"] < 0.9 for r in records)  # some objects are hidden in part


def test_the_close_family_labels_its_well_visible_objects_and_places_pick_poses_at_the_evaluations_rates():
    # Issue 16's figure, all 50 scenes of the close family (`clutter --scenes 50 --family close`; about
    # 40 s on two cores). Euclidean clustering labelled 74.0% right, the edge-aware segmentation 92.1%
    # (its misses: pairs 0.2-3.3 mm apart, one segment); with its seam test 261 of 265 (98.5%).
    assert_readme_figures(run_clutter(50, seed=0, family="close"), evaluated("close"))


def test_the_readme_figures_check_fails_on_a_rate_outside_the_tolerance():
    """The check above can fail: records with 5 of 268 right ones wrong (1.8 points below) are
    refused, and 3 wrong (1.1 points) pass."""
    def records(wrong):
        right = [{"visible": 1.0, "correct": True, "pick_error": 0.0}] * (EXAMPLE["within_2cm"] - wrong)
        far = [{"visible": 1.0, "correct": True, "pick_error": 0.05}] * (EXAMPLE["correct"] - EXAMPLE["within_2cm"])
        missed = [{"visible": 1.0, "correct": False, "pick_error": None}] * (EXAMPLE["objects"] - EXAMPLE["correct"] + wrong)
        return right + far + missed
    assert_readme_figures(records(0), EXAMPLE)
    assert_readme_figures(records(3), EXAMPLE)
    with pytest.raises(AssertionError):
        assert_readme_figures(records(5), EXAMPLE)


def test_clutter_cli(tmp_path):
    png = tmp_path / "c.png"
    proc = subprocess.run([sys.executable, "-m", "workbook", "clutter", "--scenes", "3", "--seed", "1", "--json",
                           "--png", str(png)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["scenes"] == 3 and len(out["rows"]) == 5 and png.stat().st_size > 5000
    with pytest.raises(WorkbookError, match="scenes"):
        run_clutter(0)


def test_the_close_family_keeps_every_object_0_to_1_5_cm_from_its_nearest_neighbour():
    # measured on the built, settled scenes by PyBullet's closest points (clutter.nearest_gaps); settling
    # moves an object by at most a millimetre here, which the bounds allow
    records = [r for i in range(8) for r in clutter_scene(i, seed=0, family="close")]
    gaps = [r["gap"] for r in records]
    assert len(records) >= 8 * 3 and all(r["family"] == "close" for r in records)
    assert all(-0.001 <= g <= CLOSE_GAPS[1] + 0.001 for g in gaps), gaps
    assert min(gaps) < 0.001                      # touching included
    assert sum(g < 0.01 for g in gaps) > len(gaps) / 2 > sum(g > 0.01 for g in gaps) > 0   # spread over the range
    # the spread family, placed CLEARANCE apart (an object that topples while settling may end nearer)
    spread = [r["gap"] for i in range(3) for r in clutter_scene(i, seed=0)]
    assert float(np.median(spread)) >= CLEARANCE > CLOSE_GAPS[1]


def test_clutter_refuses_an_unknown_family_and_the_cli_reports_the_family(tmp_path):
    with pytest.raises(WorkbookError, match="family"):
        run_clutter(1, family="piled")
    proc = subprocess.run([sys.executable, "-m", "workbook", "clutter", "--scenes", "2", "--family", "close",
                           "--json", "--png", str(tmp_path / "c.png")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["family"] == "close" and {r["family"] for r in out["records"]} == {"close"}
    assert all(r["gap"] <= CLOSE_GAPS[1] + 0.001 for r in out["records"])
    proc = subprocess.run([sys.executable, "-m", "workbook", "run", "--family", "close", "--json"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--family" in proc.stderr and proc.stdout == ""


def test_the_command_lines_families_are_the_clutter_series_families():
    assert CLUTTER_FAMILIES == FAMILIES == ("spread", "close")


def test_the_pickable_objects_are_decided_from_the_scene_before_any_pick():
    """run --clutter's denominator: which objects could be picked is decided from the scene as built,
    before any pick (jobs.pickable_objects), so it is the same whichever method then picks. Checked:
    on a scene built afresh and never picked, pickable_objects gives the records' pickable of a run with
    grasp assist on, and leaves the robot's joints exactly as they were (that the picks that follow are
    the same is the next test's)."""
    import pybullet as pb
    from workbook.jobs import clutter_pick_scene, fill_clutter, pickable_objects
    from workbook.manipulation import PickParams
    from workbook.sim import build_scene
    from workbook.world import load_catalogue, load_world
    catalogue, world = load_catalogue(), load_world(1)
    world.objects, world.name = [], "clutter3"
    with build_scene(world, catalogue, settle=0.0) as scene:
        placed, _ = fill_clutter(scene, catalogue, 3, 0, "close")
        groups = {b.arm: b.group for b in world.boxes}
        poses = {n: scene.object_pose(n) for n in placed}
        boxes = {n: pb.getAABB(scene.bodies[n], physicsClientId=scene.client) for n in placed}
        sides = {n: "left" if poses[n][0][1] > 0 else "right" for n in placed}
        joints = list(range(pb.getNumJoints(scene.robot.body, physicsClientId=scene.client)))
        before = pb.getJointStates(scene.robot.body, joints, physicsClientId=scene.client)
        fresh = pickable_objects(scene, sides, poses, boxes, PickParams())
        assert pb.getJointStates(scene.robot.body, joints, physicsClientId=scene.client) == before
    assert groups and set(fresh) == set(placed) and any(fresh.values())
    picked = {r["object"]: r["pickable"] for r in clutter_pick_scene(3, 0, assist=True, family="close")}
    assert picked == fresh


def _same_records_on_every_backend(job, scenes: int, **kwargs) -> dict:
    """`job` (run_clutter) on the same `scenes` with 1 joblib process, 2 joblib
    processes and a Dask LocalCluster of 2 workers (each finishing its scenes in its own order, which the
    job puts back in scene order): backend name -> its result."""
    from workbook.base import Backend
    backends = {"1 worker": Backend(workers=1), "2 workers": Backend(workers=2), "local cluster 2": Backend(local_cluster=2)}
    return {name: job(scenes, seed=0, backend=b, **kwargs) for name, b in backends.items()}


def test_clutter_records_are_the_same_on_1_worker_2_workers_and_a_local_cluster():
    """Issue 28: the records of a series do not depend on where its scenes ran (no state shared across the
    tasks of a worker: each scene builds its own PyBullet client and draws from its own seeds)."""
    runs = _same_records_on_every_backend(run_clutter, 6 if quick() else 20, family="close")
    first = runs["1 worker"]
    assert len({r["scene"] for r in first}) == (6 if quick() else 20)
    for name, records in runs.items():
        assert records == first, name


def test_pick_records_are_the_same_on_1_worker_2_workers_and_a_local_cluster(close_slice):
    """run --clutter's records (placed, failures, what each pick did to its neighbours; they hold no
    timing) on the same scenes are identical whichever backend ran them (a 50-scene run that once
    differed in 8 scenes had run older code: docs/evaluation.md, tests/test_run_same_code.py). The
    close slice's first scenes on 2 processes (the fixture) against the same scenes on 1 process and on
    a Dask LocalCluster of 2 workers; two scenes in quick mode, six in full mode."""
    from workbook.base import Backend
    scenes = 2 if quick() else 6
    on_two = [r for r in close_slice["records"] if r["scene"] < scenes]
    assert {r["scene"] for r in on_two} == set(range(scenes))
    for name, backend in {"1 worker": Backend(workers=1), "local cluster 2": Backend(local_cluster=2)}.items():
        assert run_clutter_picks(scenes, seed=0, family="close", backend=backend)["records"] == on_two, name


# Clutter pick-and-place, scene by scene in one process: what a worker carries from one scene to the next
# (module caches, PyBullet's per-process file caches, the order of string sets under another hash seed)
# must not reach the records, nor must the machine's load. Issue 28: a 50-scene spread run once differed
# from two later runs in 8 scenes.
SCENES = """
import json, sys
from workbook.jobs import clutter_pick_scene
print(json.dumps({i: clutter_pick_scene(i, 0, family="close") for i in map(int, sys.argv[1:])}, default=str))
"""


def _scenes_in_one_process(order, hash_seed: int, core=None) -> dict:
    """close clutter scenes `order` picked one after another in one fresh process (with PYTHONHASHSEED
    `hash_seed`, pinned to `core` if given): scene -> its records (failures as their text)."""
    pin = None if core is None else (lambda: os.sched_setaffinity(0, {core}))
    proc = subprocess.run([sys.executable, "-c", SCENES, *map(str, order)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONHASHSEED": str(hash_seed)}, preexec_fn=pin, timeout=1200)
    assert proc.returncode == 0, proc.stderr
    return {int(k): v for k, v in json.loads(proc.stdout.splitlines()[-1]).items()}


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs os.sched_setaffinity (Linux)")
def test_clutter_picks_are_the_same_after_another_scene_under_another_hash_seed_and_on_a_busy_core(close_slice):
    """Close scenes 0 and 1: in the slice's run (2 worker processes under the test run's hash seeds,
    scene 0 the first task of its process) and here in the order 1, 0 in one process (scene 0 after
    another scene) under PYTHONHASHSEED=2, pinned to one core that a busy process shares: the same
    records."""
    core = min(os.sched_getaffinity(0))
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                            preexec_fn=lambda: os.sched_setaffinity(0, {core}))
    try:
        backward = _scenes_in_one_process([1, 0], hash_seed=2, core=core)
        assert busy.poll() is None                     # the busy process was there all along
    finally:
        busy.kill()
        busy.wait()
    sliced = as_text(close_slice["records"])
    assert set(backward) == {0, 1} and all(backward.values())
    for scene in (0, 1):
        assert backward[scene] == [r for r in sliced if r["scene"] == scene], scene


def test_run_clutters_figures_count_failures_by_their_kind():
    """Issue 27: the pick figures count failures by their FailureKind (records keep the kinds' names, so
    that a record read back from the JSON counts the same), never by the failure's text; a name that is no
    kind is refused, not counted as none."""
    from workbook.manipulation import Failure, FailureKind as K

    def record(failure=None, disturbed=(), **fields):
        return {"recognised": True, "pickable": True, "placed": failure is None, "knocked_off": False,
                "failure": failure, "failure_kind": failure.kind.name if failure else None,
                "disturbed": [str(f) for f in disturbed], "disturbed_kinds": [f.kind.name for f in disturbed],
                **fields}
    knocked, toppled = Failure(K.KNOCKED_NEIGHBOUR, "soap"), Failure(K.TOPPLED_NEIGHBOUR, "glue")
    misleading = Failure(K.TOPPLED_NEIGHBOUR, "knocked eraser off the table")   # its text reads as the other kind
    records = [record(), record(knocked, [knocked, toppled]), record(misleading, [misleading]),
               record(Failure(K.NO_GRASP, "top: toppled over"), knocked_off=True),
               record(Failure(K.NO_GRASP, "side: unreachable")), record(recognised=False, placed=False),
               record(pickable=False, placed=False)]
    figures = pick_figures(records)
    assert (figures["picks_knocking_a_neighbour_off"], figures["picks_toppling_a_neighbour"]) == (1, 2)
    assert (figures["objects"], figures["recognised"], figures["pickable"], figures["placed"]) == (7, 6, 5, 1)
    assert figures["knocked_off"] == 1 and figures["rate"] == pytest.approx(1 / 5)
    assert list(failures_by_kind(records).items()) == [("NO_GRASP", 2), ("KNOCKED_NEIGHBOUR", 1),
                                                       ("TOPPLED_NEIGHBOUR", 1)]   # the enum's order
    assert pick_figures(json.loads(json.dumps(records, default=str))) == figures   # as read back from --json
    with pytest.raises(KeyError):
        picks_disturbing([record(disturbed_kinds=["KNOCKED_NEIGHBOURS"])], K.KNOCKED_NEIGHBOUR)


@pytest.mark.parametrize("family", FAMILIES)
def test_each_familys_ci_slice_of_pick_and_place_places_knocks_off_and_topples_as_the_evaluation_measured(
        family, request):
    """Issue 28: pick-and-place on each family's CI slice (its first scenes; 6 spread, 8 close), with every
    figure the README states for it (placed of the recognised and pickable, objects knocked off the table,
    picks that knocked a neighbour off or toppled one) at the committed evaluation's value, within
    SLICE_TOLERANCE objects. The slice's records are the same as in the evaluation's 50-scene run (the
    records of a scene do not depend on the run it is part of)."""
    expected = measured(f"pick_and_place_{family}_50")["slice"]
    summary = (request.getfixturevalue("close_slice") if family == "close"
               else run_clutter_picks(expected["scenes"], seed=0, family=family))
    figures = pick_figures(summary["records"])
    for key in ("objects", "recognised", "pickable", "placed", "knocked_off", "picks_knocking_a_neighbour_off",
                "picks_toppling_a_neighbour"):
        assert abs(figures[key] - expected[key]) <= SLICE_TOLERANCE, (key, figures, expected)


def _close_scene_2_picked(check_reach_first: bool):
    """Close clutter scene 2 (series 0) built and picked as run --clutter does, with or without deciding
    first which objects are pickable (jobs.pickable_objects): each request's (object, placed, failure)
    and the objects knocked off the table."""
    import pybullet as pb
    from workbook.base import DEFAULT_MODEL
    from workbook.jobs import fill_clutter, pickable_objects, run_scene
    from workbook.learning import load_model
    from workbook.manipulation import PickParams
    from workbook.sim import build_scene
    from workbook.world import PickItem, PickList, load_catalogue, load_world
    catalogue, world = load_catalogue(), load_world(1)
    world.objects, world.name = [], "clutter2"
    with build_scene(world, catalogue, settle=0.0) as scene:
        placed, _ = fill_clutter(scene, catalogue, 2, 0, "close")
        groups = {b.arm: b.group for b in world.boxes}
        poses = {n: scene.object_pose(n) for n in placed}
        boxes = {n: pb.getAABB(scene.bodies[n], physicsClientId=scene.client) for n in placed}
        items = [PickItem(n, groups["left" if poses[n][0][1] > 0 else "right"]) for n in placed]
        if check_reach_first:
            sides = {item.name: "left" if item.group == groups["left"] else "right" for item in items}
            pickable_objects(scene, sides, poses, boxes, PickParams())
        report = run_scene(scene, pick_list=PickList(world.test_scene_num, items, path=None),
                           classifier=load_model(DEFAULT_MODEL), seed=2, params=PickParams())
    return [(r.object, r.placed, str(r.failure)) for r in report.rows], list(report.knocked_off)


def test_deciding_what_is_pickable_leaves_the_picks_that_follow_as_they_were():
    """Issue 28: a clutter figure moved when the pickable count came to be decided before the picks: the
    reach IK moved the scene's own arm through its trials and back, and though the joints were put back,
    close scene 2's sticky notes then ended off the table instead of in their box (close 50 scenes: 206
    of 238 placed became 205). The IK now runs on a kinematic copy of the robot; the picks are the same
    with the check made first as without it."""
    assert _close_scene_2_picked(check_reach_first=True) == _close_scene_2_picked(check_reach_first=False)
