"""The PR2 in a PyBullet client: joints by name, inverse kinematics, joint
trajectories executed with position control, and the parallel gripper.

    robot = Robot.load(client)                     # data/pr2.urdf, fixed base
    q = robot.ik("left", position, quaternion)     # (7,) rad, or None
    robot.execute(scene, "left", [q0, q])          # physics steps while it moves

Poses are in the world frame (metres; quaternions x, y, z, w). Arm
configurations are (7,) float64 radians in `ARM_JOINTS` order.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from ..base import WorkbookError
from ._rotations import rotation_error
from ..world import (ARM_JOINTS, ARMS, BASE_JOINT, FINGER_OFFSET, FINGER_PAD, FINGER_TRAVEL, TORSO_JOINT,
    TORSO_LIMITS, URDF_PATH, arm_joints)

# Where the arms wait, out of the camera's view: raised to the side and folded.
HOME = {"left": np.array([1.9, 1.1, 1.55, -2.05, 0.0, -0.6, 0.0]),
        "right": np.array([-1.9, 1.1, -1.55, -2.05, 0.0, -0.6, 0.0])}
IK_POSITION_TOL = 0.005       # metres
IK_ANGLE_TOL = np.radians(3)  # radians
IK_DAMPING = 0.05            # damped least squares: lambda
IK_MAX_STEP = 0.3            # largest joint change per refinement step, rad
IK_ITERATIONS = 60            # damped least-squares steps from each start
IK_SEEDS = 20                 # starts: the given seed, PyBullet's guess, the current arm, HOME, then random ones
CONTINUOUS_RANGE = np.pi      # continuous joints are searched within +/- this
FINGER_FRICTION = 1.2
SPEED_FRACTION = 0.5          # trajectories run at this fraction of each joint's velocity limit
_ZERO_ARM = [[0.0]] * 7       # the arm's joint velocities after a teleport
_DAMPING_6 = IK_DAMPING ** 2 * np.eye(6)


def quat_angle(q1, q2) -> float:
    """Angle in radians between two orientations (x, y, z, w)."""
    d = abs(float(np.dot(np.asarray(q1, float), np.asarray(q2, float))))
    return 2.0 * np.arccos(min(1.0, d))


@dataclass
class Robot:
    """The PR2 body `body` in PyBullet client `client`.

    `joints` and `links` map names to PyBullet indices (a link has the index
    of the joint that carries it). `lower`/`upper`/`velocity` are per arm,
    (7,) arrays in `ARM_JOINTS` order; continuous joints get +/- pi.
    """

    client: int
    body: int
    joints: dict
    links: dict
    lower: dict = field(default_factory=dict)
    upper: dict = field(default_factory=dict)
    velocity: dict = field(default_factory=dict)
    effort: dict = field(default_factory=dict)
    movable_joints: list = field(init=False)   # the joints that are not fixed, found once when it is made
    # side -> times the arm or its fingers were set, "body" -> times the whole robot was (see `reset`): the planner
    # keeps the bounding boxes of the links a check does not move while the counts of the others stay the same
    moves: dict = field(init=False)
    _arm_index: dict = field(init=False, repr=False)    # side -> its joints' indices in ARM_JOINTS order
    kinematic: bool = False     # a copy whose physics never steps (the planner's): see `set_arm`

    def __post_init__(self):
        self.moves = {side: 0 for side in (*ARMS, "body")}
        self._arm_index = {side: [self.joints[f"{side}_{j}_joint"] for j in ARM_JOINTS] for side in ARMS}
        self.movable_joints = [i for i in range(pb.getNumJoints(self.body, physicsClientId=self.client))
                               if pb.getJointInfo(self.body, i, physicsClientId=self.client)[2] != pb.JOINT_FIXED]

    @classmethod
    def load(cls, client: int, *, base_yaw: float = 0.0, torso: float = TORSO_LIMITS[0],
             kinematic: bool = False) -> "Robot":
        """Load `data/pr2.urdf` with a fixed base, arms at `HOME`, the base
        turned by `base_yaw` (rad) and the torso joint at `torso` (m);
        `kinematic`: a copy for planning whose physics is never stepped."""
        body = pb.loadURDF(str(URDF_PATH), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                           physicsClientId=client)
        if body < 0:
            raise WorkbookError(f"{URDF_PATH}: PyBullet could not load the robot")
        joints, links = {}, {}
        for i in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, i, physicsClientId=client)
            joints[info[1].decode()] = i
            links[info[12].decode()] = i
        robot = cls(client, body, joints, links, kinematic=kinematic)
        for side in ARMS:
            spec = arm_joints(side)
            robot.lower[side] = np.array([-CONTINUOUS_RANGE if j.lower is None else j.lower for j in spec])
            robot.upper[side] = np.array([CONTINUOUS_RANGE if j.upper is None else j.upper for j in spec])
            robot.velocity[side] = np.array([j.velocity for j in spec])
            robot.effort[side] = np.array([j.effort for j in spec])
        # Velocity motors are on by default in PyBullet; hold every joint where it is instead.
        for name, i in joints.items():
            if pb.getJointInfo(body, i, physicsClientId=client)[2] != pb.JOINT_FIXED:
                pb.setJointMotorControl2(body, i, pb.VELOCITY_CONTROL, force=0, physicsClientId=client)
        for side in ARMS:
            for finger in robot.finger_joints(side):
                pb.changeDynamics(body, finger, lateralFriction=FINGER_FRICTION, spinningFriction=0.002,
                                  frictionAnchor=1, physicsClientId=client)
        robot.reset(base_yaw=base_yaw, torso=torso)
        return robot

    def time_step(self) -> float:
        """The simulation's time step (s), as the robot's PyBullet client runs it (scene.TIME_STEP)."""
        return float(pb.getPhysicsEngineParameters(physicsClientId=self.client)["fixedTimeStep"])

    # -- joints --------------------------------------------------------------------------------
    def arm_indices(self, side: str) -> list:
        return list(self._arm_index[side])

    def finger_joints(self, side: str) -> list:
        return [self.joints[f"{side}_left_finger_joint"], self.joints[f"{side}_right_finger_joint"]]

    def tool_link(self, side: str) -> int:
        return self.links[f"{side}_tool_link"]

    def arm_links(self, side: str) -> list:
        """Indices of the links that move with the arm, shoulder to fingertips."""
        first = self.joints[f"{side}_shoulder_pan_joint"]
        last = self.links[f"{side}_tool_link"]
        return list(range(first, last + 1))

    def reset(self, *, base_yaw: float = 0.0, torso: float = TORSO_LIMITS[0], arms: dict | None = None):
        """Put the robot in a configuration at once (no physics): the base
        turn, the torso, both arms (`arms`: side -> (7,), default `HOME`),
        grippers open. Motors are set to hold it."""
        self.moves["body"] += 1
        self._reset_joint(self.joints[BASE_JOINT], base_yaw, hold=True)
        self._reset_joint(self.joints[TORSO_JOINT], torso, hold=True)
        for head in ("head_pan_joint", "head_tilt_joint"):
            self._reset_joint(self.joints[head], 0.0, hold=True)
        for side in ARMS:
            q = (arms or HOME)[side]
            self.set_arm(side, q)
            self.hold_arm(side, q)
            for finger in self.finger_joints(side):
                self._reset_joint(finger, 0.0, hold=True)

    def _reset_joint(self, index, value, hold=False, force=1000.0):
        pb.resetJointState(self.body, index, value, 0.0, physicsClientId=self.client)
        if hold:
            pb.setJointMotorControl2(self.body, index, pb.POSITION_CONTROL, targetPosition=value, force=force,
                                     physicsClientId=self.client)

    def set_arm(self, side: str, q):
        """Teleport one arm to `q` (7,) rad: for planning, not for the simulation of a motion.
        A kinematic copy's seven joints are set in one call (the same positions and poses); a simulated
        robot's one joint at a time, as always (PyBullet's one call leaves the physics that follows
        different in its last bits, seen in the main job's snapshots)."""
        self.moves[side] += 1
        if self.kinematic:
            pb.resetJointStatesMultiDof(self.body, self._arm_index[side], [[float(v)] for v in q],
                                        targetVelocities=_ZERO_ARM, physicsClientId=self.client)
            return
        for index, value in zip(self._arm_index[side], q):
            pb.resetJointState(self.body, index, float(value), 0.0, physicsClientId=self.client)

    def hold_arm(self, side: str, q):
        pb.setJointMotorControlArray(self.body, self.arm_indices(side), pb.POSITION_CONTROL,
                                     targetPositions=list(map(float, q)), forces=list(self.effort[side]),
                                     physicsClientId=self.client)

    def arm_configuration(self, side: str) -> np.ndarray:
        states = pb.getJointStates(self.body, self.arm_indices(side), physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def base_yaw(self) -> float:
        return pb.getJointState(self.body, self.joints[BASE_JOINT], physicsClientId=self.client)[0]

    def torso(self) -> float:
        return pb.getJointState(self.body, self.joints[TORSO_JOINT], physicsClientId=self.client)[0]

    def link_pose(self, link: int):
        """(position (3,), quaternion (4,)) of a link frame, world frame."""
        state = pb.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)
        return np.array(state[4]), np.array(state[5])

    def attach(self, side: str, body: int) -> int:
        """The optional grasp assist: fix `body` to the gripper of `side` where
        it is (like the original's grasp plugin); returns the constraint's id."""
        palm = self.links[f"{side}_gripper_link"]
        ls = pb.getLinkState(self.body, palm, physicsClientId=self.client)
        bp, bq = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        inv_p, inv_q = pb.invertTransform(ls[4], ls[5])
        rel_p, rel_q = pb.multiplyTransforms(inv_p, inv_q, bp, bq)
        return pb.createConstraint(self.body, palm, body, -1, pb.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0], rel_q,
                                   physicsClientId=self.client)

    def tool_pose(self, side: str):
        """(position, quaternion) of the tool centre point between the finger pads."""
        return self.link_pose(self.tool_link(side))

    # -- inverse kinematics ------------------------------------------------------------------------
    def ik(self, side: str, position, quaternion, *, seed=None, max_iterations: int = IK_ITERATIONS,
           max_seeds: int = IK_SEEDS, rng: np.random.Generator | None = None):
        """A (7,) arm configuration within the joint limits that puts the tool
        within IK_POSITION_TOL and IK_ANGLE_TOL of the pose, or None.

        PyBullet's IK (`calculateInverseKinematics`) gives the first guess;
        it moves every joint of the robot and ignores the limits of
        continuous joints, so its arm joints are clipped to the limits and
        refined by damped least squares on the arm alone, with PyBullet's
        Jacobian (`calculateJacobian`), until the reached pose is within
        tolerance. `seed` (7,), if given, is refined first (a nearby
        solution keeps a short motion short). If that fails, the refinement restarts from the arm's
        current configuration, `HOME` and random configurations from `rng`
        (default: a generator seeded 0): at most `max_seeds` starts of
        `max_iterations` steps each (1200 Jacobian steps by default; the
        worlds' picks need at most 10 starts), so a
        failure never hangs. The bound is a count, not a time: the same
        call gives the same answer on any machine. The arm is left where
        it was.
        """
        position = np.asarray(position, float)
        quaternion = np.asarray(quaternion, float)
        target = quaternion.reshape(1, 4)
        start = self.arm_configuration(side)
        rng = rng if rng is not None else np.random.default_rng(0)
        lo, hi = self.lower[side], self.upper[side]
        movable = self.movable()
        slots = [movable.index(i) for i in self.arm_indices(side)]
        full = np.array([s[0] for s in pb.getJointStates(self.body, movable, physicsClientId=self.client)])
        tool = self.tool_link(side)
        guess = pb.calculateInverseKinematics(self.body, tool, position.tolist(), quaternion.tolist(),
                                              maxNumIterations=100, physicsClientId=self.client)
        seeds = ([np.asarray(seed, float)] if seed is not None else []) + [np.array(guess)[slots], start, HOME[side]]
        zeros = [0.0] * len(movable)
        try:
            for k in range(max_seeds):
                q = np.clip(seeds[k] if k < len(seeds) else rng.uniform(lo, hi), lo, hi)
                for _ in range(max_iterations):
                    self.set_arm(side, q)
                    p, r = self.tool_pose(side)
                    e_pos = position - p
                    e_rot = rotation_error(target, r.reshape(1, 4))
                    if np.linalg.norm(e_pos) <= 0.8 * IK_POSITION_TOL and np.linalg.norm(e_rot) <= 0.8 * IK_ANGLE_TOL:
                        return q
                    full[slots] = q
                    jt, jr = pb.calculateJacobian(self.body, tool, [0.0, 0.0, 0.0], full.tolist(), zeros, zeros,
                                                  physicsClientId=self.client)
                    J = np.array((*jt, *jr))[:, slots]
                    dq = J.T @ np.linalg.solve(J @ J.T + _DAMPING_6, np.concatenate((e_pos, e_rot)))
                    step = np.abs(dq).max()
                    if step > IK_MAX_STEP:
                        dq *= IK_MAX_STEP / step
                    q = np.clip(q + dq, lo, hi)
            return None
        finally:
            self.set_arm(side, start)

    def movable(self) -> list:
        """Indices of the joints that are not fixed (PyBullet's degrees of freedom), in order."""
        return self.movable_joints

    # -- motion in the simulation ------------------------------------------------------------------
    def trajectory(self, side: str, waypoints, dt: float) -> np.ndarray:
        """(T, 7) joint targets, one per time step `dt` (s), through `waypoints`
        (a list of (7,) configurations) along straight joint-space segments,
        each timed so that no joint exceeds SPEED_FRACTION of its velocity limit."""
        vmax = self.velocity[side] * SPEED_FRACTION
        out = [np.asarray(waypoints[0], float)[None]]
        for a, b in zip(waypoints[:-1], waypoints[1:]):
            a, b = np.asarray(a, float), np.asarray(b, float)
            duration = float(np.max(np.abs(b - a) / vmax))
            n = max(1, int(np.ceil(duration / dt)))
            s = np.linspace(0.0, 1.0, n + 1)[1:]
            # smoothstep timing: start and stop at rest
            s = s * s * (3 - 2 * s)
            out.append(a + s[:, None] * (b - a))
        return np.concatenate(out)

    def execute(self, scene, side: str, waypoints, *, settle_steps: int = 60, on_step=None) -> float:
        """Drive the arm through `waypoints` with position control (positions
        and velocities of the timed trajectory) while the physics steps.
        Returns the largest joint tracking error seen (rad)."""
        arm = self.arm_indices(side)
        forces = list(self.effort[side])
        dt = self.time_step()
        targets = self.trajectory(side, waypoints, dt)
        velocities = np.gradient(targets, dt, axis=0) if len(targets) > 1 else np.zeros_like(targets)
        zero, kp, kd = [0.0] * 7, [0.3] * 7, [1.0] * 7
        q_list, v_list = targets.tolist(), velocities.tolist()      # PyBullet's arguments, made once
        worst = 0.0
        for k in range(len(targets) + settle_steps):
            i = min(k, len(targets) - 1)
            q = targets[i]
            pb.setJointMotorControlArray(self.body, arm, pb.POSITION_CONTROL, targetPositions=q_list[i],
                                         targetVelocities=v_list[k] if k < len(targets) else zero, forces=forces,
                                         positionGains=kp, velocityGains=kd, physicsClientId=self.client)
            scene.step_n(1)
            if on_step is not None:
                on_step()
            if k % 8 == 0:
                worst = max(worst, float(np.max(np.abs(self.arm_configuration(side) - q))))
        return worst

    def gripper_opening(self, side: str) -> float:
        """Distance between the finger pads' inner faces, metres."""
        q = [s[0] for s in pb.getJointStates(self.body, self.finger_joints(side), physicsClientId=self.client)]
        return float(2 * (FINGER_OFFSET - FINGER_PAD[1]) - sum(q))

    @staticmethod
    def finger_position(opening: float | None) -> float:
        """The finger joint position (m, each finger) that leaves the pads
        `opening` metres apart (None: wide open)."""
        full = 2 * (FINGER_OFFSET - FINGER_PAD[1])
        return 0.0 if opening is None else float(np.clip((full - opening) / 2, 0.0, FINGER_TRAVEL))

    def set_fingers(self, side: str, opening: float | None = None):
        """Teleport the fingers to `opening` (m apart; None: wide open): for planning."""
        self.moves[side] += 1
        for finger in self.finger_joints(side):
            pb.resetJointState(self.body, finger, self.finger_position(opening), 0.0, physicsClientId=self.client)

    def open_gripper(self, scene, side: str, opening: float | None = None, steps: int = 60):
        """Open the fingers to `opening` metres apart (None: wide open) while the physics steps."""
        for finger in self.finger_joints(side):
            pb.setJointMotorControl2(self.body, finger, pb.POSITION_CONTROL, targetPosition=self.finger_position(opening),
                                     force=20.0, maxVelocity=0.1, physicsClientId=self.client)
        scene.step_n(steps)

    def touched(self, side: str) -> set:
        """Bodies (other than the robot) that both fingers of `side` touch."""
        sets = [{c[2] for c in pb.getContactPoints(self.body, linkIndexA=f, physicsClientId=self.client)
                 if c[2] != self.body} for f in self.finger_joints(side)]
        return sets[0] & sets[1]

    def close_gripper(self, scene, side: str, *, force: float = 12.0, max_steps: int = 240) -> set:
        """Close both fingers under a force limit (N each) until both touch
        the same body (or they are shut), then keep squeezing a moment.
        Returns the bodies both fingers touch (empty: nothing caught)."""
        for finger in self.finger_joints(side):
            pb.setJointMotorControl2(self.body, finger, pb.POSITION_CONTROL, targetPosition=FINGER_TRAVEL,
                                     force=force, maxVelocity=0.08, physicsClientId=self.client)
        for step in range(max_steps):
            scene.step_n(1)
            if step % 4 == 0 and self.touched(side):
                break
        scene.step_n(30)   # let the squeeze build up
        return self.touched(side)

    def holding(self, side: str, min_opening: float = 0.004) -> bool:
        """Whether the fingers are stopped apart by something: the gripper's
        own sense of holding an object (no ground truth)."""
        return self.gripper_opening(side) > min_opening


class PenetrationMonitor:
    """A scene hook (see `Scene.hooks`) that watches the physics while the
    robot moves: the deepest penetration of the robot into a table or a box
    (`penetration`, metres, positive = inside), sampled every `every` steps."""

    def __init__(self, scene, every: int = 8):
        self.scene, self.every, self.count = scene, every, 0
        self.penetration = 0.0
        robot = scene.static["robot"]
        self.pairs = [(robot, body) for name, body in scene.static.items() if name.startswith(("table:", "box:"))]

    def __call__(self):
        self.count += 1
        if self.count % self.every:
            return
        for a, b in self.pairs:
            for c in pb.getContactPoints(a, b, physicsClientId=self.scene.client):
                self.penetration = max(self.penetration, -c[8])
