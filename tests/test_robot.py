"""The PR2 model against the reference kinematics, its IK, trajectories and motion."""
import math

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from workbook.sim import HOME, SPEED_FRACTION, Robot, TIME_STEP, build_scene
from workbook.world import URDF_PATH, make_urdf

# The reference figures (shared/reference/original-project-figures.md), written out here
# independently of workbook/world/_robot_model.py: joint -> (origin from parent, axis, lower, upper), s = +1 left.
Q = math.pi / 4


def reference(s):
    return {
        "shoulder_pan": ((0, s * 0.188, 0), (0, 0, 1), s * Q - 1.5, s * Q + 1.5),
        "shoulder_lift": ((0.1, 0, 0), (0, 1, 0), -0.5236, 1.3963),
        "upper_arm_roll": ((0, 0, 0), (1, 0, 0), s * 1.55 - 2.35, s * 1.55 + 2.35),
        "elbow_flex": ((0.4, 0, 0), (0, 1, 0), -2.3213, 0.0),
        "forearm_roll": ((0, 0, 0), (1, 0, 0), None, None),
        "wrist_flex": ((0.321, 0, 0), (0, 1, 0), -2.18, 0.0),
        "wrist_roll": ((0, 0, 0), (1, 0, 0), None, None),
    }


@pytest.fixture(scope="module")
def robot():
    client = pb.connect(pb.DIRECT)
    yield Robot.load(client)
    pb.disconnect(client)


def _info(robot, joint):
    info = pb.getJointInfo(robot.body, robot.joints[joint], physicsClientId=robot.client)
    return {"type": info[2], "lower": info[8], "upper": info[9], "axis": info[13], "origin": info[14],
            "parent": info[16]}


def test_the_committed_urdf_is_the_one_robot_model_generates():
    assert URDF_PATH.read_text() == make_urdf(), "run: python -m workbook.world._robot_model"


def _origin(robot, child, parent):
    """The child link frame in the parent link frame (PyBullet's parentFramePos
    is relative to the parent's centre of mass, so compute it from link frames)."""
    pp, pq = robot.link_pose(robot.links[parent])
    cp, cq = robot.link_pose(robot.links[child])
    inv_p, inv_q = pb.invertTransform(pp, pq)
    return np.array(pb.multiplyTransforms(inv_p, inv_q, cp, cq)[0])


@pytest.mark.parametrize("side, s", [("left", 1.0), ("right", -1.0)])
def test_each_arm_has_the_reference_origins_axes_and_limits(robot, side, s):
    robot.set_arm(side, np.zeros(7))
    parent = "torso_lift_link"
    for name, (origin, axis, lower, upper) in reference(s).items():
        j = _info(robot, f"{side}_{name}_joint")
        np.testing.assert_allclose(_origin(robot, f"{side}_{name}_link", parent), origin, atol=1e-6, err_msg=name)
        parent = f"{side}_{name}_link"
        np.testing.assert_allclose(j["axis"], axis, atol=1e-6, err_msg=name)
        if lower is None:
            assert j["type"] == pb.JOINT_REVOLUTE and j["lower"] == 0.0 and j["upper"] == -1.0, name  # continuous
        else:
            assert (j["lower"], j["upper"]) == (pytest.approx(lower, abs=1e-5), pytest.approx(upper, abs=1e-5)), name
    grip = _info(robot, f"{side}_gripper_joint")
    assert grip["type"] == pb.JOINT_FIXED
    np.testing.assert_allclose(_origin(robot, f"{side}_gripper_link", parent), (0.075, 0, 0), atol=1e-6)
    for finger, sign in (("left", 1), ("right", -1)):
        f = _info(robot, f"{side}_{finger}_finger_joint")
        assert f["type"] == pb.JOINT_PRISMATIC and (f["lower"], f["upper"]) == (0.0, pytest.approx(0.05))
        np.testing.assert_allclose(_origin(robot, f"{side}_{finger}_finger_link", f"{side}_gripper_link"),
                                   (0.075, sign * 0.06, 0), atol=1e-6)
        np.testing.assert_allclose(np.abs(f["axis"]), (0, 1, 0), atol=1e-6)
    robot.set_arm(side, HOME[side])


def test_the_base_turns_and_the_torso_lifts_as_in_the_reference(robot):
    base = _info(robot, "world_joint")
    assert base["type"] == pb.JOINT_REVOLUTE and base["upper"] < base["lower"]  # continuous
    np.testing.assert_allclose(base["axis"], (0, 0, 1))
    np.testing.assert_allclose(_origin(robot, "base_link", "base_footprint"), (0, 0, 0.051), atol=1e-6)
    torso = _info(robot, "torso_lift_joint")
    assert torso["type"] == pb.JOINT_PRISMATIC
    np.testing.assert_allclose(torso["axis"], (0, 0, -1))
    lift = robot.torso()
    np.testing.assert_allclose(_origin(robot, "torso_lift_link", "base_link"), (-0.05, 0, 0.939 - lift), atol=1e-6)
    assert (torso["lower"], torso["upper"]) == (pytest.approx(0.01), pytest.approx(0.2))
    np.testing.assert_allclose(_origin(robot, "camera_link", "torso_lift_link"), (0.065, 0, 0.4), atol=1e-6)
    # the base's footprint: 0.65 x 0.65 m, about 0.29 m high
    lo, hi = pb.getAABB(robot.body, robot.links["base_link"], physicsClientId=robot.client)
    assert hi[0] - lo[0] == pytest.approx(0.65, abs=0.02) and hi[1] - lo[1] == pytest.approx(0.65, abs=0.02)
    assert hi[2] == pytest.approx(0.29, abs=0.02)


def test_every_link_has_a_positive_mass_and_primitive_geometry(robot):
    for name, link in robot.links.items():
        mass = pb.getDynamicsInfo(robot.body, link, physicsClientId=robot.client)[0]
        assert mass > 0, name
    shapes = {s[2] for s in pb.getVisualShapeData(robot.body, physicsClientId=robot.client)}
    assert shapes <= {pb.GEOM_BOX, pb.GEOM_CYLINDER}


def test_ik_reaches_poses_the_arm_can_reach_within_5_mm_and_3_degrees(robot):
    rng = np.random.default_rng(7)
    for side in ("left", "right"):
        lo, hi = robot.lower[side], robot.upper[side]
        for _ in range(8):
            # a pose the arm certainly reaches: the tool pose of a random configuration
            robot.set_arm(side, rng.uniform(lo + 0.2, hi - 0.2))
            position, quaternion = robot.tool_pose(side)
            robot.set_arm(side, HOME[side])
            q = robot.ik(side, position, quaternion, rng=rng)
            assert q is not None
            assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
            robot.set_arm(side, q)
            p, r = robot.tool_pose(side)
            # the README's figure (within 5 mm and 3 degrees), the angle by SciPy's rotations
            angle = (Rotation.from_quat(r) * Rotation.from_quat(quaternion).inv()).magnitude()
            assert np.linalg.norm(p - position) <= 0.005 and angle <= np.radians(3.0)
            np.testing.assert_allclose(robot.arm_configuration(side), q)
            robot.set_arm(side, HOME[side])


def test_ik_gives_up_on_an_unreachable_pose_within_its_iteration_bound(robot, monkeypatch):
    calls = []
    real = pb.calculateJacobian
    monkeypatch.setattr(pb, "calculateJacobian", lambda *a, **k: calls.append(1) or real(*a, **k))
    before = robot.arm_configuration("left")
    assert robot.ik("left", [2.5, 0.0, 0.8], [0, 0, 0, 1], max_iterations=20, max_seeds=3) is None
    assert 0 < len(calls) <= 3 * 20
    np.testing.assert_allclose(robot.arm_configuration("left"), before)  # the arm is left where it was


def test_trajectories_keep_every_joint_within_its_velocity_limit(robot):
    waypoints = [HOME["left"], np.zeros(7) + [0.5, 0.2, 1.0, -1.0, 0.5, -1.0, 0.3], HOME["left"]]
    T = robot.trajectory("left", waypoints, TIME_STEP)
    speed = np.abs(np.diff(T, axis=0)) / TIME_STEP
    assert np.all(speed <= robot.velocity["left"] + 1e-9)
    assert speed.max(axis=0).max() >= 0.5 * SPEED_FRACTION * robot.velocity["left"].min()  # it does move
    np.testing.assert_allclose(T[0], waypoints[0])
    np.testing.assert_allclose(T[-1], waypoints[-1])


def test_position_control_follows_the_trajectory_under_gravity():
    with build_scene(1) as scene:
        r = scene.robot
        goal = np.array([0.3, 0.3, 1.2, -1.2, 0.5, -0.8, 0.2])
        worst = r.execute(scene, "left", [r.arm_configuration("left"), goal])
        assert worst < 0.05
        np.testing.assert_allclose(r.arm_configuration("left"), goal, atol=0.01)
