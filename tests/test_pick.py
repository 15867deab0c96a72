"""Pick-and-place: grasps from clusters, the collision map and planner, whole
worlds judged from the physics, and the handling of faults."""
import json
import subprocess
import sys

import numpy as np
import pybullet as pb
import pytest

from workbook import quick
from workbook.jobs import (clutter_pick_scene, run_clutter_picks, _sorting as sorting_module, judge_run, knocked_off,
    on_tables, PickRecord, run_scene, run_world)
from workbook.base import WorkbookError
from workbook.manipulation import (Failure, FailureKind, _picker as picker_module, GraspParams, clutter_candidates,
    grasp_candidates, grasp_clear, object_box, Picker, PickParams, PickPlan, PickResult, inside_box, Planner,
    target_pieces, voxelize)
from workbook.sim import FINGER_FRICTION, HOME, build_scene
from workbook.world import PickItem, PickList, Placement, load_world


def box_points(centre, size, yaw, n=4000, seed=0):
    """Points on the visible faces (top and sides) of an upright box."""
    rng = np.random.default_rng(seed)
    local = rng.uniform(-0.5, 0.5, (n, 3)) * size
    face = rng.integers(0, 3, n)
    local[face == 0, 2] = size[2] / 2                           # top
    local[face == 1, 0] = np.sign(local[face == 1, 0]) * size[0] / 2
    local[face == 2, 1] = np.sign(local[face == 2, 1]) * size[1] / 2
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return local @ R.T + centre


# -- grasps from a cluster --------------------------------------------------------------------------

def test_the_upright_box_of_a_cluster_recovers_its_size_and_turn():
    centre, size, yaw = np.array([0.6, 0.1, 0.66]), np.array([0.14, 0.06, 0.1]), 0.7
    box = object_box(box_points(centre, size, yaw))
    np.testing.assert_allclose(box.extents, size, atol=0.005)
    np.testing.assert_allclose(box.centre, centre, atol=0.005)
    assert abs(abs(box.axes[0] @ [np.cos(yaw), np.sin(yaw)]) - 1) < 1e-3      # long axis along the box's x
    assert box.top == pytest.approx(0.71, abs=1e-3) and box.bottom == pytest.approx(0.61, abs=1e-3)


def test_grasps_close_across_the_narrow_side_from_above_and_from_the_side():
    size, yaw = np.array([0.14, 0.05, 0.1]), 0.3
    box = object_box(box_points(np.array([0.6, 0.0, 0.66]), size, yaw))
    grasps = grasp_candidates(box, table_z=0.61)
    kinds = [g.kind for g in grasps]
    assert "top" in kinds and "side" in kinds
    short = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    for g in grasps:
        R = g.rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert abs(abs(R[:, 1] @ short) - 1) < 1e-3            # the fingers close across the 5 cm side
        if g.kind == "top":
            np.testing.assert_allclose(R[:, 0], [0, 0, -1], atol=1e-9)     # approach straight down
            assert g.position[2] == pytest.approx(0.71 - GraspParams().depth, abs=2e-3)
        else:
            assert abs(R[2, 0]) < 1e-9                            # approach horizontal
        assert g.position[2] >= 0.61 + GraspParams().finger_clearance - 1e-9


def test_an_object_wider_than_the_open_gripper_gets_no_grasp():
    box = object_box(box_points(np.array([0.6, 0.0, 0.66]), np.array([0.2, GraspParams().max_opening + 0.02, 0.1]), 0.0))
    assert grasp_candidates(box, table_z=0.61) == []


def test_a_low_object_is_grasped_with_the_pads_clear_of_the_table():
    box = object_box(box_points(np.array([0.6, 0.0, 0.63]), np.array([0.12, 0.05, 0.04]), 0.0))
    top = [g for g in grasp_candidates(box, table_z=0.61) if g.kind == "top"][0]
    assert top.position[2] == pytest.approx(0.61 + GraspParams().finger_clearance)


# -- the collision map and the planner ------------------------------------------------------------

def test_voxelize_keeps_one_centre_per_occupied_voxel():
    points = np.array([[0.001, 0.001, 0.001], [0.019, 0.019, 0.019], [0.021, 0.0, 0.0]])
    centres = voxelize(points, 0.02)
    np.testing.assert_allclose(centres, [[0.01, 0.01, 0.01], [0.03, 0.01, 0.01]])
    assert voxelize(np.zeros((0, 3))).shape == (0, 3)


DOWN = [0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5)]     # the tool pointing straight down


@pytest.fixture(scope="module")
def planner():
    with Planner(load_world(1)) as p:
        yield p


def _tool_at(planner, side, q):
    planner.robot.set_arm(side, q)
    return planner.robot.tool_pose(side)[0]


def test_the_map_blocks_configurations_that_touch_it_and_ignore_lets_them_through(planner):
    q = np.array([0.3, 0.3, 1.2, -1.2, 0.5, -0.8, 0.2])
    tool = _tool_at(planner, "left", q)
    planner.set_map({})
    assert planner.free("left", q)
    planner.set_map({"thing": tool + np.random.default_rng(0).normal(0, 0.01, (50, 3))})
    assert "thing" in planner.collisions("left", q)
    assert planner.free("left", q, ignore=("thing",))
    planner.set_map({})


def test_the_furniture_is_an_obstacle_without_any_map(planner):
    planner.set_map({})
    q = planner.robot.ik("left", [0.6, 0.1, 0.6], DOWN)    # the tool in the table top
    assert q is not None
    assert "table:main" in planner.collisions("left", q)


def test_rrt_connect_goes_around_an_obstacle_on_the_straight_path(planner):
    planner.set_map({})
    planner.robot.set_arm("left", HOME["left"])
    a = planner.robot.ik("left", [0.5, 0.45, 0.95], DOWN)
    b = planner.robot.ik("left", [0.5, -0.05, 0.95], DOWN)
    middle = _tool_at(planner, "left", (a + b) / 2)
    planner.set_map({"wall": middle + np.random.default_rng(1).uniform(-0.06, 0.06, (400, 3))})
    assert planner.free("left", a) and planner.free("left", b)
    assert not planner.segment_free("left", a, b)
    path = planner.plan("left", a, b)
    assert path is not None and len(path) > 2
    np.testing.assert_allclose(path[0], a)
    np.testing.assert_allclose(path[-1], b)
    assert all(planner.segment_free("left", p, q) for p, q in zip(path[:-1], path[1:]))
    planner.set_map({})


def test_a_goal_in_collision_fails_at_once(planner):
    q = np.array([0.3, 0.3, 1.2, -1.2, 0.5, -0.8, 0.2])
    tool = _tool_at(planner, "left", q)
    planner.set_map({"thing": tool + np.random.default_rng(2).uniform(-0.05, 0.05, (300, 3))})
    assert planner.plan("left", HOME["left"], q) is None
    planner.set_map({})


# -- whole worlds, judged from the physics --------------------------------------------------------

@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    return out, {w: run_world(w, out_dir=out) for w in (1, 2, 3)}


def test_all_16_objects_end_up_in_the_right_box(runs):
    _, reports = runs
    assert sum(r.requested for r in reports.values()) == 16
    for w, report in reports.items():
        assert report.not_found == ()
        for row in report.rows:
            assert row.label_correct and row.placed, (w, row)
    assert sum(r.placed_correctly for r in reports.values()) == 16


def test_placement_is_read_from_the_physics_not_the_plan():
    world = load_world(1)
    box = {b.group: b for b in world.boxes}["red"]
    assert inside_box(np.array(box.position) - [0, 0, 0.1], box)
    assert not inside_box(np.array(box.position) + [0, 0, 0.1], box)          # above the rim
    assert not inside_box(np.array(box.position) + [box.size[0], 0, -0.1], box)  # beside it


def test_nothing_is_knocked_off_and_the_robot_never_sinks_into_table_or_box(runs):
    _, reports = runs
    for report in reports.values():
        assert report.knocked_off == ()
        assert report.max_penetration_m <= 0.01
        assert report.assist is False


def test_the_run_writes_requests_and_snapshots(runs):
    out, reports = runs
    for w, report in reports.items():
        assert (out / f"output_{w}.yaml").is_file()
        assert (out / f"run_world{w}.png").stat().st_size > 10_000


def test_friction_grasps_by_default_and_the_assist_only_when_asked(monkeypatch):
    made = []
    real = pb.createConstraint
    monkeypatch.setattr(pb, "createConstraint", lambda *a, **k: made.append(1) or real(*a, **k))
    with build_scene(1) as scene:
        report = run_scene(scene)
    assert made == [] and report.placed_correctly == 3
    with build_scene(1) as scene:
        report = run_scene(scene, assist=True)
    assert len(made) == 3 and report.assist is True and report.placed_correctly == 3


# -- faults ------------------------------------------------------------------------------------

def test_an_unreachable_object_is_retried_then_reported_and_the_run_finishes(monkeypatch):
    from workbook.sim import Robot
    monkeypatch.setattr(Robot, "ik", lambda self, *a, **k: None)
    with build_scene(1) as scene:
        report = run_scene(scene, params=PickParams(max_attempts=2))
    assert report.requested == 3 and report.placed_correctly == 0
    for row in report.rows:
        assert row.attempts == 2 and not row.placed
        assert row.failure.kind is FailureKind.NO_GRASP and "unreachable" in row.failure.detail
        assert [f.kind for f in row.history] == [FailureKind.NO_GRASP] * 2


def test_a_grasp_that_slips_is_retried_then_reported(monkeypatch):
    from workbook.sim import Robot
    monkeypatch.setattr(Robot, "holding", lambda self, side, min_opening=0.0: False)   # the hand feels nothing
    with build_scene(1) as scene:
        report = run_scene(scene, params=PickParams(max_attempts=2))
        positions = scene.object_positions()
    for row in report.rows:
        assert not row.placed and row.attempts == 2
        assert row.failure == Failure(FailureKind.SLIPPED) and row.history[-1].kind is FailureKind.SLIPPED
    # each object was put down again where the robot let go: still on the table
    assert all(p[2] > 0.55 for p in positions.values())


def test_an_object_dropped_on_the_way_is_looked_for_again_and_picked(monkeypatch):
    real_release, real_look = Picker._release_path, Picker.look
    slippery = {}

    def drop_first(self, side, *args, **kwargs):
        if not slippery:     # on the first carry only, object and fingers lose their grip: it falls
            body = min(self.robot.touched(side))
            slippery[(body, -1)] = pb.getDynamicsInfo(body, -1, physicsClientId=self.scene.client)[1]
            for finger in self.robot.finger_joints(side):
                slippery[(self.robot.body, finger)] = FINGER_FRICTION
            for (b, link) in slippery:
                pb.changeDynamics(b, link, lateralFriction=0.0, frictionAnchor=0, physicsClientId=self.scene.client)
            self.scene.step(1.0)
        return real_release(self, side, *args, **kwargs)

    def look(self, near=None):
        for (b, link), friction in slippery.items():     # all as before once it has fallen
            pb.changeDynamics(b, link, lateralFriction=friction, frictionAnchor=int(b == self.robot.body),
                              physicsClientId=self.scene.client)
        return real_look(self, near)

    monkeypatch.setattr(Picker, "_release_path", drop_first)
    monkeypatch.setattr(Picker, "look", look)
    with build_scene(1) as scene:
        report = run_scene(scene)
    first = report.rows[0]
    assert FailureKind.DROPPED in [f.kind for f in first.history] and first.attempts >= 2
    assert report.requested == 3 and report.placed_correctly >= 2


def test_run_cli_json_and_bad_input(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "workbook", "run", "--world", "1", "--json", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["total"]["placed_correctly"] == 3 and result["total"]["requested"] == 3
    rows = result["worlds"][0]["rows"]
    assert {"object", "label_correct", "arm", "placed", "seconds", "attempts", "failure"} <= set(rows[0])
    assert json.loads((tmp_path / "run_report.json").read_text())["total"] == result["total"]
    for args, needle in ((["--attempts", "0"], "--attempts"), (["--world", "9"], "9")):
        bad = subprocess.run([sys.executable, "-m", "workbook", "run", *args, "--out", str(tmp_path / "bad")],
                             capture_output=True, text=True)
        errors = [line for line in bad.stderr.splitlines() if line.startswith("error:")]
        assert bad.returncode == 2 and len(errors) == 1 and needle in errors[0] and "Traceback" not in bad.stderr
        assert not (tmp_path / "bad" / "run_report.json").exists()


# -- the judge of the physics -------------------------------------------------------------------

def _scene_with(objects, settle=2.0):
    """World 1's furniture (no robot) with `objects`: a list of (name, pose x, y, z, yaw, roll, pitch)."""
    from workbook.world import Placement
    world = load_world(1)
    world.objects = [Placement(name, tuple(pose)) for name, pose in objects]
    return build_scene(world, settle=settle, robot=False)


def test_objects_lying_on_their_side_on_the_table_are_on_it_and_one_on_the_floor_is_knocked_off():
    lying = [("glue", (0.55, -0.25, 0.66, 0.3, np.pi / 2, 0.0)), ("book", (0.60, 0.05, 0.70, 0.0, np.pi / 2, 0.0)),
             ("snacks", (0.55, 0.30, 0.70, 0.5, 0.0, np.pi / 2))]
    with _scene_with(lying + [("soap", (1.3, 0.0, 0.0, 0.0, 0.0, 0.0))]) as scene:
        lows = {n: pb.getAABB(b, physicsClientId=scene.client)[0][2] for n, b in scene.bodies.items()}
        assert lows["book"] < 0.59 and lows["snacks"] < 0.59      # tilted boxes' AABBs reach below the top
        assert on_tables(scene) == ["book", "glue", "snacks"]
        assert knocked_off(scene) == ["soap"]


def test_a_pile_on_the_table_is_on_it_and_an_object_in_a_box_is_neither():
    world = load_world(1)
    red = {b.group: b for b in world.boxes}["red"]
    objects = [("eraser", (0.6, 0.0, 0.61, 0.0, 0.0, 0.0)), ("sticky_notes", (0.6, 0.0, 0.67, 0.0, 0.0, 0.0)),
               ("soap2", (red.position[0], red.position[1], red.position[2] - red.size[2] + red.wall, 0, 0, 0))]
    with _scene_with(objects) as scene:
        assert on_tables(scene) == ["eraser", "sticky_notes"]    # the notes rest on the eraser
        assert knocked_off(scene) == []


def test_the_run_is_judged_after_everything_has_come_to_rest():
    # glue lying on its side, rolling across the table at 0.15 m/s: still on the table after 1 s, on the floor later
    with _scene_with([("glue", (0.70, 0.0, 0.64, 0.0, np.pi / 2, 0.0))], settle=0.5) as scene:
        body = scene.bodies["glue"]
        pb.resetBaseVelocity(body, [0.15, 0.0, 0.0], [0.0, 0.15 / 0.016, 0.0], physicsClientId=scene.client)
        seen = []
        scene.hooks.append(lambda: seen.append(scene.object_pose("glue")[0]))
        rows, steps = judge_run(scene, [])
        assert seen[PickParams().settle_steps - 1][2] > 0.6          # after the first second it was still on the table
        assert steps > PickParams().settle_steps
        assert scene.object_pose("glue")[0][2] < 0.1
        assert knocked_off(scene) == ["glue"] and on_tables(scene) == []


def test_an_object_reported_placed_at_its_attempt_that_ends_on_the_table_is_not_counted():
    world = load_world(1)
    green = {b.group: b for b in world.boxes}["green"]
    with _scene_with([("biscuits", (0.54, -0.24, 0.61, -0.8, 0.0, 0.0))]) as scene:
        body = scene.bodies["biscuits"]
        inside = [green.position[0], green.position[1], green.position[2] - green.size[2] + 0.1]
        pb.resetBasePositionAndOrientation(body, inside, [0, 0, 0, 1], physicsClientId=scene.client)
        scene.step(1.0)
        in_box = inside_box(scene.object_pose("biscuits")[0], green)
        result = PickRecord("biscuits", "right", placed=in_box)
        assert result.placed                                          # in the box when its attempt ended
        # then it is back on the table (knocked out of the box, say): the report follows the table
        pb.resetBasePositionAndOrientation(body, [0.6, 0.0, 0.7], [0, 0, 0, 1], physicsClientId=scene.client)
        rows, _ = judge_run(scene, [(result, "biscuits", green)])
        assert rows[0].placed is False and rows[0].failure == Failure(FailureKind.NOT_IN_BOX)
        assert on_tables(scene) == ["biscuits"]


def test_one_physical_object_satisfies_one_request_only():
    # a fragment of the biscuits labelled soap: both requests are matched to the biscuits, which lie in their box
    world = load_world(1)
    green = {b.group: b for b in world.boxes}["green"]
    floor = green.position[2] - green.size[2] + green.wall
    with _scene_with([("biscuits", (green.position[0], green.position[1], floor, 0.0, 0.0, 0.0))]) as scene:
        fragment = PickRecord("soap", "right")
        whole = PickRecord("biscuits", "right")
        rows, _ = judge_run(scene, [(fragment, "biscuits", green), (whole, "biscuits", green)])
    assert [r.object for r in rows] == ["soap", "biscuits"]            # rows stay in request order
    assert rows[1].placed and not rows[0].placed                       # the request that named it claims it
    assert rows[0].failure == Failure(FailureKind.COUNTED_ELSEWHERE, "biscuits")
    assert sum(r.placed for r in rows) == 1
    with _scene_with([("biscuits", (green.position[0], green.position[1], floor, 0.0, 0.0, 0.0))]) as scene:
        rows, _ = judge_run(scene, [(PickRecord("soap", "right"), "biscuits", green),
                                    (PickRecord("soap2", "right"), "biscuits", green)])
    assert [r.placed for r in rows] == [True, False]                   # no rightful claim: the first request


@pytest.mark.skipif(quick(), reason="full mode only: pick-and-place on six clutter scenes takes minutes")
def test_pick_and_place_on_the_first_six_clutter_scenes_puts_36_of_the_38_pickable_objects_in_the_right_box():
    # 33 of 35 before issue 16; 35 of 36 with the edge-aware segmentation, fragments joined and the clutter
    # grasps; with the seam test all 40 objects are recognised, 38 pickable, 36 placed (measured with
    # `run --clutter 6 --family spread`). The glue of scene 0 leaves the table during its own two attempts (the
    # second finds it no longer where it was seen; no other pick moved it): no pick knocks a neighbour off
    summary = run_clutter_picks(6, seed=0, workers=2)
    assert (summary["objects"], summary["recognised"], summary["pickable"]) == (40, 40, 38)
    assert summary["placed"] >= 36
    assert summary["picks_knocking_a_neighbour_off"] == 0 and summary["knocked_off"] <= 1
    assert all(r["failure"] for r in summary["records"] if r["knocked_off"])
    assert all(r["scene"] in range(6) for r in summary["records"])


@pytest.mark.skipif(quick(), reason="full mode only: pick-and-place on eight close clutter scenes takes minutes")
def test_pick_and_place_on_the_first_eight_close_clutter_scenes_places_85_percent_and_knocks_no_neighbour_off():
    # The close family's first eight scenes, run by hand in full mode (CI's slice is in tests/test_clutter.py;
    # the 50-scene figure is `run --clutter 50 --family close`: 206 of 238, 86.6%). Measured: 56 of the 59 objects recognised, 49 of them pickable, 46 placed
    # (93.9%), no neighbour knocked off or toppled. Asserted: the perception's counts exactly, and the issue's
    # figures for the physics (at least 85% placed, no neighbour knocked off the table).
    summary = run_clutter_picks(8, seed=0, workers=2, family="close")
    assert summary["family"] == "close" and all(r["family"] == "close" for r in summary["records"])
    assert (summary["objects"], summary["recognised"], summary["pickable"]) == (59, 56, 49)
    assert summary["placed"] / summary["pickable"] >= 0.85, summary["placed"]
    assert summary["picks_knocking_a_neighbour_off"] == 0
    assert all(r["failure"] for r in summary["records"] if r["knocked_off"])   # off the table only at its own pick


# -- parameters and failures as data --------------------------------------------------------------

def test_pick_params_are_frozen_and_refuse_bad_values_naming_the_field():
    params = PickParams()
    with pytest.raises(AttributeError):
        params.lift = 0.2
    for bad, name in ((dict(max_attempts=0), "max_attempts"), (dict(lift=-0.1), "lift"),
                      (dict(settle_steps=3000), "settle_steps"), (dict(grasp=None), "grasp"),
                      (dict(transit_z="high"), "transit_z"), (dict(rest_speed=float("nan")), "rest_speed")):
        with pytest.raises(WorkbookError) as caught:
            PickParams(**bad)
        assert caught.value.field == name
    with pytest.raises(WorkbookError) as caught:
        GraspParams(off_centre=1.5)
    assert caught.value.field == "off_centre"
    with pytest.raises(WorkbookError):
        PickParams(plan_iterations=2.5)


def test_a_deeper_grasp_depth_lowers_the_top_grasps_by_as_much():
    box = object_box(box_points(np.array([0.6, 0.0, 0.66]), np.array([0.14, 0.05, 0.1]), 0.0))
    shallow = [g for g in grasp_candidates(box, 0.61, params=GraspParams(depth=0.01)) if g.kind == "top"]
    deep = [g for g in grasp_candidates(box, 0.61, params=GraspParams(depth=0.05)) if g.kind == "top"]
    assert shallow[0].position[2] - deep[0].position[2] == pytest.approx(0.04)


def test_failures_render_as_the_reports_text_and_only_an_empty_view_ends_a_request():
    assert str(Failure(FailureKind.NOT_PERCEIVED, "no plane")) == "could not perceive the table (no plane)"
    assert str(Failure(FailureKind.NO_GRASP, "top: unreachable")) == "top: unreachable"
    assert str(Failure(FailureKind.COUNTED_ELSEWHERE, "soap")) == "soap counted for another request"
    assert str(Failure(FailureKind.SLIPPED)) == "grasp slipped"
    assert json.dumps({"failure": Failure(FailureKind.DROPPED)}, default=str) == '{"failure": "dropped on the way"}'
    assert {k for k in FailureKind if k.ends_request} == {FailureKind.NO_CLUSTERS, FailureKind.MOVED}


def test_the_plan_carries_its_transit_height_and_the_picker_keeps_no_plan_state():
    params = PickParams()
    with build_scene(1) as scene:
        picker = Picker(scene, params=params)
        try:
            before = set(vars(picker))
            planned = picker.plan_pick("right", scene.object_pose("biscuits")[0] + [0, 0, 0.05])
            assert set(vars(picker)) == before                       # nothing new set on the picker by planning
        finally:
            picker.close()
    assert planned.failure is None and planned.grasp is not None and planned.path
    table_z = float(np.median(planned.perception.table.points[:, 2]))
    assert planned.transit == pytest.approx(max(params.transit_z, table_z + params.transit_above_table))
    assert planned.transit > 0.95                                    # the table (0.61 m) sets it, 0.35 m above it


# -- clutter: neighbours, the pick list's order ---------------------------------------------------

def test_a_neighbour_knocked_off_or_toppled_during_a_pick_is_that_picks_failure(monkeypatch):
    # The first pick (biscuits) "knocks" soap2 onto the floor and lays soap on its side on the table: the
    # physics then judges them (contacts, the objects' up axes), and the failure is the biscuits pick's.
    real = Picker.pick_and_place

    def clumsy(self, request, box, **kwargs):
        result = real(self, request, box, **kwargs)
        if request["object_name"] == "biscuits":
            c = self.scene.client
            pb.resetBasePositionAndOrientation(self.scene.bodies["soap2"], [1.2, 0.8, 0.1], [0, 0, 0, 1],
                                               physicsClientId=c)
            (x, y, _), _ = pb.getBasePositionAndOrientation(self.scene.bodies["soap"], physicsClientId=c)
            pb.resetBasePositionAndOrientation(self.scene.bodies["soap"], [x, y, 0.66],
                                               pb.getQuaternionFromEuler([np.pi / 2, 0, 0]), physicsClientId=c)
            self.scene.step(1.0)
        return result

    monkeypatch.setattr(Picker, "pick_and_place", clumsy)
    with build_scene(1) as scene:
        report = run_scene(scene, params=PickParams(max_attempts=1))
    rows = {r.object: r for r in report.rows}
    biscuits = rows["biscuits"]
    assert biscuits.placed                                       # its own object is in the box ...
    assert [f.kind for f in biscuits.disturbed] == [FailureKind.KNOCKED_NEIGHBOUR, FailureKind.TOPPLED_NEIGHBOUR]
    assert biscuits.failure == Failure(FailureKind.KNOCKED_NEIGHBOUR, "soap2")      # ... but the pick failed
    assert str(biscuits.disturbed[1]) == "toppled soap"
    assert "soap2" in report.knocked_off
    assert all(not r.disturbed for name, r in rows.items() if name != "biscuits")


def test_a_neighbour_still_rolling_off_the_table_when_the_pick_ends_is_that_picks_failure():
    # The pick (a stand-in, no robot) ends with the glue lying on its side rolling towards the table's edge at
    # 0.15 m/s: on the table at that moment, on the floor a second later. The neighbours are judged once the
    # physics has settled, so the pick is charged with it (judged at once, as before, it was missed).
    class Rolling:
        params = PickParams()

        def __init__(self, scene):
            self.scene = scene

        def pick_and_place(self, entry, box, judge=None, attempts=None):
            body = self.scene.bodies["glue"]
            pb.resetBaseVelocity(body, [0.15, 0.0, 0.0], [0.0, 0.15 / 0.016, 0.0], physicsClientId=self.scene.client)
            return PickResult(entry["object_name"], "right")

    world = load_world(1)
    green = {b.group: b for b in world.boxes}["green"]
    with _scene_with([("glue", (0.70, 0.0, 0.64, 0.0, np.pi / 2, 0.0)),
                      ("biscuits", (0.55, -0.25, 0.61, 0.0, 0.0, 0.0))]) as scene:
        assert on_tables(scene) == ["biscuits", "glue"]
        result = sorting_module._pick_watched(scene, Rolling(scene), {"object_name": "biscuits"}, green, "biscuits", 1)
        assert knocked_off(scene) == ["glue"]
    assert result.disturbed == (Failure(FailureKind.KNOCKED_NEIGHBOUR, "glue"),)


@pytest.mark.skipif(quick(), reason="full mode only: pick-and-place on one close clutter scene takes a minute or two")
def test_the_rise_after_a_lift_never_swings_the_held_object_through_a_neighbour():
    # close clutter scene 21 (series 0): the snacks' top grasp ends its lift with the right shoulder at its limit;
    # the rise's IK jumps 4.45 rad to another arm configuration, and the unchecked joint path between them swung
    # the snacks through the biscuits, off the table. A rise that jumps is now left out (the carry, planned and
    # checked with the object in hand, starts from the lift's top).
    records = {r["object"]: r for r in clutter_pick_scene(21, 0, family="close")}
    assert not any(r["knocked_off"] for r in records.values())
    assert records["snacks"]["placed"] and records["snacks"]["disturbed"] == []
    assert records["biscuits"]["placed"]


def test_undisturbed_picks_report_no_neighbour_and_keep_the_pick_lists_order(runs):
    _, reports = runs
    for report in reports.values():
        assert all(row.disturbed == () and not row.deferred for row in report.rows)
        assert report.reordered is False and report.order == tuple(row.object for row in report.rows)


def test_a_request_with_no_free_grasp_waits_for_the_next_one_and_the_report_says_so(monkeypatch):
    # biscuits, first on world 1's list, finds no free grasp while soap stands on the table (as if soap
    # hemmed it in); the robot picks soap and soap2 first, looks again, and then picks the biscuits
    real = Picker.plan_pick

    def hemmed_in(self, side, pick):
        soap_down = self.scene.object_pose("soap")[0][2] > 0.55
        near_biscuits = np.linalg.norm(np.asarray(pick)[:2] - self.scene.object_pose("biscuits")[0][:2]) < 0.05
        if soap_down and near_biscuits:
            return PickPlan(None, failure=Failure(FailureKind.NO_GRASP, "top: approach in collision"))
        return real(self, side, pick)

    monkeypatch.setattr(Picker, "plan_pick", hemmed_in)
    with build_scene(1) as scene:
        report = run_scene(scene)
    rows = {r.object: r for r in report.rows}
    assert [r.object for r in report.rows] == ["biscuits", "soap", "soap2"]   # rows in the pick list's order
    assert report.reordered is True and report.order == ("soap", "soap2", "biscuits")
    assert rows["biscuits"].deferred and rows["biscuits"].placed
    assert rows["biscuits"].history[0].kind is FailureKind.NO_GRASP and rows["biscuits"].attempts == 2
    assert report.placed_correctly == 3 and not rows["soap"].deferred


def between_neighbours_world():
    """World 1's table with the sticky notes (4.3 cm along x, 5.5 cm along y) between soap2 in front and the
    glue behind, 1.4 cm from each (a close-family gap, just over the Euclidean clustering's 1.25 cm)."""
    world = load_world(1)
    world.objects = [Placement("sticky_notes", (0.56, 0.0, 0.61, -0.68, 0.0, 0.0)),     # its catalogue yaw undone
                     Placement("soap2", (0.56 - 0.0215 - 0.014 - 0.02, 0.0, 0.61, np.pi / 2 + 1.0, 0.0, 0.0)),
                     Placement("glue", (0.56 + 0.0215 + 0.014 + 0.016, 0.0, 0.61, 0.0, 0.0, 0.0))]
    world.name = "between"
    return world


def plan_sticky_notes(scene):
    """The right arm's plan to pick the sticky notes of `scene` (a fresh Picker, closed after)."""
    picker = Picker(scene)
    try:
        return picker.plan_pick("right", scene.object_pose("sticky_notes")[0] + [0, 0, 0.06])
    finally:
        picker.close()


def test_a_grasp_between_two_close_neighbours_is_found_free_and_the_object_placed(monkeypatch):
    pick_list = PickList(1, [PickItem("sticky_notes", "green")], path=None)
    with build_scene(between_neighbours_world()) as scene:
        planned = plan_sticky_notes(scene)
        report = run_scene(scene, pick_list=pick_list)
    assert planned.failure is None and planned.grasp.kind == "top"
    closing = planned.grasp.rotation[:, 1]
    assert abs(closing[0]) < 0.5            # it closes across y, where there is room, not towards the neighbours
    row = report.rows[0]
    assert row.placed and row.attempts == 1 and row.disturbed == () and report.knocked_off == ()
    # the grasps of before (the box's two axes and the side) find none: every one ends in collision
    monkeypatch.setattr(picker_module, "clutter_candidates", lambda *a, **k: [])
    with build_scene(between_neighbours_world()) as scene:
        before = plan_sticky_notes(scene)
    assert before.failure is not None and before.failure.kind is FailureKind.NO_GRASP
    assert "collision" in before.failure.detail or "neighbour" in before.failure.detail


class _Cluster:
    """A cluster's points, as perception gives them (find_fragments needs its length and points)."""

    def __init__(self, points):
        self.points = np.asarray(points, float)

    def __len__(self):
        return len(self.points)


def test_a_fragment_of_the_target_is_part_of_it_for_the_grasps_and_a_neighbours_piece_stays_an_obstacle():
    # A 4 cm wide box seen cut in two: 3.2 cm of it (400 points) and its far edge (30 points, 4 mm wide) beyond a
    # slit, as segmentation cuts close clutter. Re-perceived with perception alone, the edge was a neighbour right
    # where the pads go down, and no top grasp across the box was free; joined as recognition joins it (same
    # label or unknown), the box is whole and grasped across its 4 cm. A piece labelled another object's stays one.
    centre, size = np.array([0.6, 0.0, 0.66]), np.array([0.10, 0.04, 0.10])
    whole = box_points(centre, size, 0.0, n=6000)
    main = whole[whole[:, 1] < 0.012][:400]
    edge = whole[(whole[:, 1] > 0.016) & (whole[:, 2] > 0.70)][:30]
    clusters = [_Cluster(main), _Cluster(edge)]
    calls = []

    def labels(same):
        def label(cs):
            calls.append(len(cs))
            return ["glue", "glue" if same else "soap"]
        return label

    assert target_pieces(clusters, 0, labels(True)) == (0, (1,))
    assert target_pieces(clusters, 1, labels(True)) == (0, (1,))          # picked at the piece: its object
    assert target_pieces(clusters, 0, labels(False)) == (0, ())           # another object's piece: an obstacle
    assert target_pieces([_Cluster(main)], 0, labels(True)) == (0, ()) and len(calls) == 3   # no piece, no labels
    params = PickParams()

    class Perceived:
        centroids = np.array([main.mean(axis=0), edge.mean(axis=0)])

    Perceived.clusters = clusters
    stub = type("Stub", (), {"params": params})()

    def tops_across(pieces):
        box = object_box(np.concatenate([clusters[k].points for k in (0, *pieces)]), params.grasp.top_slice)
        free, _ = Picker.candidates(stub, Perceived, 0, box, 0.61, np.array([0.0, -0.2, 1.0]), pieces)
        return [g for g in free if g.kind == "top" and abs(g.rotation[:, 1] @ [0, 1, 0]) > 0.9]

    assert tops_across(()) == []                                          # the edge blocks every pad
    across = tops_across((1,))
    assert across and 0.04 <= across[0].width < 0.05                     # the box, whole: 4 cm across


def test_grasp_clear_sees_a_neighbour_beside_the_pads_or_under_the_palm_and_not_one_beyond():
    box = object_box(box_points(np.array([0.6, 0.0, 0.66]), np.array([0.05, 0.04, 0.1]), 0.0))
    grasp = [g for g in grasp_candidates(box, 0.61) if g.kind == "top"][0]
    closing, opening = grasp.rotation[:, 1], GraspParams().opening(grasp.width)
    at_pad = grasp.position + (opening / 2 + 0.005) * closing
    assert not grasp_clear(grasp, at_pad[None], opening, 0.1)
    assert not grasp_clear(grasp, (at_pad + [0, 0, 0.08])[None], opening, 0.1)     # where the pad passes on the way down
    assert grasp_clear(grasp, (grasp.position + (opening / 2 + 0.03) * closing)[None], opening, 0.1)
    assert grasp_clear(grasp, np.zeros((0, 3)), opening, 0.1)
    more = clutter_candidates(box, 0.61, np.array([0.0, -0.2, 1.0]))
    spans = [g.width for g in more if g.kind == "top"]
    assert min(spans) == pytest.approx(box.extents[1], abs=1e-9) and max(spans) <= GraspParams().max_opening
    assert {g.kind for g in more} == {"top", "side"}
