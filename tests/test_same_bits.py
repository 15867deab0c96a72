"""The main job's fast paths give the same bits as the plain ways they replace (issue 29: every output
of `run --world all` byte-identical): the IK's rotation error, the collision map's distinct cells, the
planner copy's one-call arm reset and the collision check's kept link boxes."""
import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from workbook.manipulation import Planner, unique_cells
from workbook.sim import HOME, Robot, rotation_error
from workbook.world import load_world


def test_the_rotation_error_is_scipys_to_the_last_bit():
    rng = np.random.default_rng(3)
    for k in range(2000):
        target = rng.normal(size=4)
        current = target + rng.normal(size=4) * (1e-5 if k % 2 else 1.0)   # near (the IK's end) and far
        plain = (Rotation.from_quat(target) * Rotation.from_quat(current).inv()).as_rotvec()
        assert rotation_error(target.reshape(1, 4), current.reshape(1, 4)).tobytes() == plain.tobytes()


def test_another_scipy_without_the_private_routines_gets_rotation_itself(monkeypatch):
    from workbook.sim import _rotations

    class Moved:                     # a scipy whose private routines take other arguments
        def from_quat(self, *args, **kwargs):
            raise TypeError("unexpected keyword argument 'scalar_first'")
    assert _rotations._chosen() is _rotations._compiled      # this scipy: the compiled routines
    monkeypatch.setattr(_rotations, "_quat", Moved())
    assert _rotations._chosen() is _rotations._plain
    monkeypatch.setattr(_rotations, "_quat", None)           # ... or none at all
    assert _rotations._chosen() is _rotations._plain


def test_the_distinct_cells_are_numpys_rows_in_numpys_order():
    rng = np.random.default_rng(4)
    for _ in range(200):
        keys = rng.integers(-50, 50, size=(int(rng.integers(1, 5000)), 3)) * rng.integers(1, 5, size=3)
        keys += rng.integers(-10**6, 10**6, size=3)
        plain, fast = np.unique(keys, axis=0), unique_cells(keys)
        assert fast.dtype == plain.dtype and fast.shape == plain.shape and fast.tobytes() == plain.tobytes()


@pytest.fixture
def two_robots():
    clients = [pb.connect(pb.DIRECT) for _ in range(2)]
    yield [Robot.load(clients[0]), Robot.load(clients[1], kinematic=True)]
    for c in clients:
        pb.disconnect(c)


def test_a_kinematic_copy_sets_an_arm_to_the_same_poses_boxes_and_joint_states(two_robots):
    plain, copy = two_robots
    rng = np.random.default_rng(5)
    n = pb.getNumJoints(plain.body, physicsClientId=plain.client)
    for k in range(40):
        side = ("left", "right")[k % 2]
        q = rng.uniform(plain.lower[side], plain.upper[side])
        for r in (plain, copy):
            r.set_arm(side, q)
        states = [(pb.getJointStates(r.body, list(range(n)), physicsClientId=r.client),
                   [pb.getLinkState(r.body, i, computeForwardKinematics=True, physicsClientId=r.client)
                    for i in range(n)],
                   [pb.getAABB(r.body, i, physicsClientId=r.client) for i in range(-1, n)]) for r in (plain, copy)]
        assert states[0] == states[1]


def test_the_collision_check_sees_the_other_arm_and_the_body_wherever_they_were_set():
    """The check keeps the boxes of the links it does not move; setting the other arm, the fingers or the
    whole robot (sync) must give the answers of a planner that boxes every link afresh."""
    world = load_world(1)
    with Planner(world) as kept, Planner(world) as fresh:
        rng = np.random.default_rng(6)
        qs = [rng.uniform(kept.robot.lower["left"], kept.robot.upper["left"]) for _ in range(60)]
        others = [HOME["right"], np.array([-0.3, 0.4, -0.5, -1.2, 0.0, -0.5, 0.0]), HOME["right"]]
        answers = {"kept": [], "fresh": []}
        for other in others:
            for name, planner in (("kept", kept), ("fresh", fresh)):
                planner.robot.set_arm("right", other)
                planner.robot.set_fingers("right", 0.02)
                if name == "fresh":
                    planner._still.clear()          # every link boxed again
                answers[name] += [planner.collisions("left", q) for q in qs]
        assert answers["kept"] == answers["fresh"]
        assert len({tuple(a) for a in answers["kept"]}) > 1     # the configurations do not all give one answer
        # with the right arm reached across, some left-arm configurations hit it that do not at HOME
        hits = [("self" in a) for a in answers["kept"]]
        assert hits[60:120] != hits[:60]
