"""Pick-and-place driven by perception: grasps from each object's cluster,
the PR2 executing every request in the physics, and the main job's report.

    with build_scene(3) as scene:
        report = run_scene(scene)                  # perceive, recognise, pick, place
    report["placed_correctly"]                     # judged from the physics

Grasp poses come from the cluster alone (its centroid and its upright
oriented bounding box), never from the ground truth; success is read from
the physics once everything has settled: an object counts as placed when
its origin (the middle of its base) lies within the right box's walls and
below its rim.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from .errors import WorkbookError
from .classifier import UNKNOWN
from .collision import shape_vertices
from .footprint import footprint
from .planning import VOXEL, Held, Planner
from .robot_model import FINGER_PAD
from .transforms import make_transform, rpy_matrix

PRE_GRASP = 0.10        # metres back along the approach before the grasp
LIFT = 0.12             # metres straight up after closing
GRASP_DEPTH = 0.03      # the pads' centre this far below the object's top (top grasps)
FINGER_CLEARANCE = 0.035  # pads' centre at least this high above the table (from above, their lower edge 1 cm)
CLOSE_MARGIN = 0.005    # clearance demanded near the grasp (approach and lift), metres
PLACE_CLEARANCE = 0.06  # the held object's bottom this far above the box's rim when released
MAX_OPENING = 0.095     # widest object the open gripper takes, metres (pads 0.1 apart)
PRESHAPE = 0.03         # the hand opens this much wider than the object before a grasp, metres
OFF_CENTRE = 0.6        # off-centre top grasps this share of the way from the middle to where the pads reach the end
FINGER_PAD_HALF_LENGTH = 0.035  # metres kept between an off-middle grasp point and the object's end
TOP_SLICE = 0.015       # metres below a cluster's top whose points measure its footprint
MAX_ATTEMPTS = 3        # tries per object, each from a fresh view, before it is reported
TRANSIT_Z = 0.95        # the tool travels between table and boxes at least this high, metres,
TRANSIT_ABOVE_TABLE = 0.35  # and at least this far above the table it picks from
PLAN_ITERATIONS = 1000  # RRT-Connect samples of one search (see Planner.plan); the worlds' need at most about 250
IK_TRIES = 3            # IK solutions tried for each grasp's pre-grasp
SETTLE_STEPS = 240      # simulated steps (1 s) everything settles before the run is judged, at least,
SETTLE_MAX_STEPS = 2400  # and at most (10 s), while any object still moves:
REST_SPEED = 0.005      # faster than this (m/s)
REST_SPIN = 0.05        # or turning faster than this (rad/s)
CONTACT_DISTANCE = 0.001  # bodies this close (m) or closer touch, for the judge of the physics
RELEASE_SEARCHES = 4    # carry paths planned in the search for a way into the box, over all places and turns
                        # (the worlds' picks need one)


@dataclass
class ObjectBox:
    """Upright oriented bounding box of a cluster: `centre` (3,) m, `axes`
    (2, 2) unit horizontal directions (long, short), `extents` (3,) m along
    (long, short, z); `top`/`bottom` z in metres."""

    centre: np.ndarray
    axes: np.ndarray
    extents: np.ndarray
    top: float
    bottom: float


def object_box(points: np.ndarray, top_slice: float = TOP_SLICE) -> ObjectBox:
    """The upright bounding box of (N, 3) cluster points (metres, world
    frame). Its horizontal axes are the principal directions of the points'
    x, y, and its footprint is measured on the points within `top_slice` of
    the top (when there are at least 10): the camera sees an object's top
    whole, while its sides, seen at a slant, smear the footprint wider."""
    points = np.asarray(points, float)
    if len(points) < 3:
        raise WorkbookError(f"a cluster of {len(points)} points is too small to grasp", field="points")
    top, bottom = float(points[:, 2].max()), float(points[:, 2].min())
    upper = points[points[:, 2] >= top - top_slice]
    xy = (upper if len(upper) >= 10 else points)[:, :2]
    mean = xy.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((xy - mean).T))
    axes = vecs[:, ::-1].T                      # rows: long, short
    local = (xy - mean) @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    centre_xy = mean + ((lo + hi) / 2) @ axes
    return ObjectBox(np.array([*centre_xy, (top + bottom) / 2]), axes,
                     np.array([*(hi - lo), top - bottom]), top, bottom)


@dataclass
class Grasp:
    """A tool pose for a grasp: `position` (3,) m, `rotation` (3, 3) whose
    columns are the tool's x (the approach), y (the closing direction) and z."""

    kind: str
    position: np.ndarray
    rotation: np.ndarray
    width: float

    @property
    def opening(self) -> float:
        """How far apart (m) the pads open for this grasp: the object's width and PRESHAPE."""
        return min(self.width + PRESHAPE, MAX_OPENING + 0.005)

    @property
    def quaternion(self) -> np.ndarray:
        from scipy.spatial.transform import Rotation
        return Rotation.from_matrix(self.rotation).as_quat()

    @property
    def approach(self) -> np.ndarray:
        return self.rotation[:, 0]

    def moved(self, offset) -> "Grasp":
        return Grasp(self.kind, self.position + np.asarray(offset, float), self.rotation, self.width)


def _frame(approach, closing) -> np.ndarray:
    x = np.asarray(approach, float) / np.linalg.norm(approach)
    y = np.asarray(closing, float) - np.dot(closing, x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def grasp_candidates(box: ObjectBox, table_z: float, shoulder=None) -> list:
    """Grasps of an object, best first. From above: closing across the short
    horizontal axis at the middle, then (for a long object) a little to
    either side of it, where a neighbour may leave the fingers more room,
    then across the long axis if the gripper spans it; each both ways round.
    Then from the side: approaching horizontally along the long axis, from
    the robot's side, closing across the short axis. Objects wider than the
    open gripper every way get none."""
    out = []
    long_axis, short_axis = (np.array([*a, 0.0]) for a in box.axes)
    length, width = box.extents[0], box.extents[1]
    z = max(box.top - GRASP_DEPTH, table_z + FINGER_CLEARANCE)
    centre = np.array([box.centre[0], box.centre[1], z])
    if width <= MAX_OPENING:
        shift = OFF_CENTRE * max(0.0, length / 2 - FINGER_PAD_HALF_LENGTH)
        for offset in ((0.0, shift, -shift) if shift > 0.01 else (0.0,)):
            for sign in (1.0, -1.0):
                out.append(Grasp("top", centre + offset * long_axis, _frame([0, 0, -1], sign * short_axis), width))
    if length <= MAX_OPENING:
        for sign in (1.0, -1.0):
            out.append(Grasp("top", centre, _frame([0, 0, -1], sign * long_axis), length))
    if width <= MAX_OPENING:
        # From the side: approach horizontally along the long axis, pointing away from the robot.
        toward = box.centre[:2] - (np.asarray(shoulder[:2]) if shoulder is not None else np.zeros(2))
        approach = long_axis if np.dot(long_axis[:2], toward) >= 0 else -long_axis
        z = max(box.bottom + min(box.extents[2] / 2, 0.05), table_z + FINGER_CLEARANCE)
        rot = _frame(approach, short_axis)
        if rot[2, 2] < 0:            # the hand's back up
            rot = _frame(approach, -short_axis)
        # the tool point a pad's length in from the object's near end, so the palm stays outside it
        inset = max(0.0, length / 2 - FINGER_PAD[0] / 2)
        out.append(Grasp("side", np.array([box.centre[0], box.centre[1], z]) - inset * approach, rot, width))
    return out


@dataclass
class PickResult:
    object: str
    arm: str
    label_correct: bool | None = None
    placed: bool = False       # from the physics: in the requested box right after the pick (run_scene
                               # judges again, against the true object's box, once everything has settled)
    attempts: int = 0
    seconds: float = 0.0
    grasp: str | None = None
    failure: str | None = None
    assisted: bool = False
    history: list = field(default_factory=list)   # what went wrong in each failed attempt

    def row(self) -> dict:
        return dict(self.__dict__)


def _inside_box(position, box) -> bool:
    """Whether a point (3,) lies within a drop box's walls, below its rim."""
    x, y, z = box.position
    sx, sy, sz = box.size
    p = np.asarray(position, float)
    return bool(abs(p[0] - x) < sx / 2 - box.wall and abs(p[1] - y) < sy / 2 - box.wall
                and z - sz - 0.01 <= p[2] <= z + 0.02)


@dataclass
class PickPlan:
    """What `Picker.plan_pick` found: the view's PerceptionResult, the target
    cluster's index, centroid (3,) and box, the chosen Grasp, the
    configurations of the pick (`plan`: descend, above, approach, lift,
    rise) and the `path` to above the object; `failure` says why not."""

    perception: object
    target: int | None = None
    centroid: np.ndarray | None = None
    box: ObjectBox | None = None
    grasp: Grasp | None = None
    plan: dict | None = None
    path: list | None = None
    failure: str | None = None


class Monitor:
    """Watches the physics while the robot moves: the deepest penetration of
    the robot into a table or a box (metres, positive = inside), sampled
    every `every` steps."""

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


class Picker:
    """Executes pick-and-place requests in `scene` with its PR2."""

    def __init__(self, scene, *, seed: int = 0, assist: bool = False, max_attempts: int = MAX_ATTEMPTS,
                 params=None):
        if scene.robot is None:
            raise WorkbookError("the scene has no robot: build it with build_scene(..., robot=True)")
        self.scene, self.robot = scene, scene.robot
        self.seed, self.assist, self.max_attempts, self.params = seed, assist, max_attempts, params
        self.planner = Planner(scene.world, base_yaw=self.robot.base_yaw(), seed=seed)
        self.rng = np.random.default_rng(seed)
        self.monitor = Monitor(scene)
        scene.hooks.append(self.monitor)   # it watches every physics step: motions, turns, the gripper
        self.frames = 0
        self.log: list = []     # every PickResult so far, in order
        from .survey import object_tables
        self.tables = object_tables(scene.world)
        # With objects on more than one table (the challenge world) the robot turns to look at each.
        self.survey = len(self.tables) > 1
        self.transit = TRANSIT_Z

    def close(self):
        if self.monitor in self.scene.hooks:
            self.scene.hooks.remove(self.monitor)
        self.planner.close()

    # -- perception for the map -----------------------------------------------------------------
    def look(self, near=None):
        """Render the torso camera and perceive: (PerceptionResult, cloud).
        With objects on several tables, first turn the base to face the table
        nearest `near` (3,), perceive that table alone, and turn back."""
        from .camera import frame_to_cloud
        from .perception import perceive
        params = self.params
        if self.survey:
            from .survey import table_params, turn_base
            table = self.table_near(near)
            turn_base(self.scene, float(np.arctan2(table.centre[1], table.centre[0])))
            params = table_params(table, self.params)
        frame = self.scene.camera(base_yaw=self.robot.base_yaw()).render(seed=self.seed + 1000 + self.frames)
        self.frames += 1
        if self.survey:
            turn_base(self.scene, 0.0)
        cloud = frame_to_cloud(frame)
        return perceive(cloud, params), cloud

    def table_near(self, position):
        """The object-carrying table under (or nearest) `position` (3,)."""
        p = np.zeros(3) if position is None else np.asarray(position, float)
        return min(self.tables.values(), key=lambda t: (not t.contains_xy(p[:2]),
                                                       np.hypot(p[0] - t.centre[0], p[1] - t.centre[1])))

    @staticmethod
    def collision_clouds(result, voxel: float = VOXEL):
        """The collision map's input from a PerceptionResult: ({'table': its
        RANSAC inliers laid on the fitted plane, 'cluster:k': each cluster's
        points}, {'table': a grid corner on the plane}) — so the table's
        voxels fill the layer just under its surface. Points (N, 3) metres."""
        clouds, origins = {}, {}
        if result.table is not None and len(result.table.points):
            pts = result.table.points.copy()
            a, b, c, d = result.plane
            surface = -(a * pts[:, 0] + b * pts[:, 1] + d) / c       # the plane's height under each point
            pts[:, 2] = surface - voxel / 2
            clouds["table"] = pts
            origins["table"] = (0.0, 0.0, float(np.median(surface)) - voxel)
        for k, cluster in enumerate(result.clusters):
            clouds[f"cluster:{k}"] = cluster.points
        return clouds, origins

    # -- motion ---------------------------------------------------------------------------------
    def _move(self, side, waypoints):
        self.robot.execute(self.scene, side, waypoints)

    def _line(self, side, grasp_from: Grasp, grasp_to: Grasp, seed, steps: int = 4):
        """IK solutions along the straight tool path between two poses (each
        seeded by the previous), or None if a point cannot be reached."""
        qs, q = [], seed
        for s in np.linspace(0, 1, steps + 1)[1:]:
            pose = grasp_from.moved(s * (grasp_to.position - grasp_from.position))
            q = self.planner.robot.ik(side, pose.position, grasp_to.quaternion, seed=q, rng=self.rng)
            if q is None:
                return None
            qs.append(q)
        return qs

    def _checked_line(self, side, start: Grasp, end: Grasp, seed, ignore=(), steps: int = 4, margin=None):
        """`_line`, and every segment of it collision-free: (configurations, None) or (None, reason)."""
        qs = self._line(side, start, end, seed, steps)
        if qs is None:
            return None, "unreachable"
        path = [seed] + qs
        if not all(self.planner.segment_free(side, a, b, ignore, margin) for a, b in zip(path[:-1], path[1:])):
            return None, "in collision"
        return qs, None

    def _plan_grasp(self, side, grasp: Grasp, ignore=(), tries: int = IK_TRIES):
        """Every configuration of a pick, or (None, reason): `descend` from the
        transit height down to the pre-grasp, `approach` to the grasp, `lift`,
        and `rise` back to the transit height. All collision-free; `ignore`
        (the target's own voxels) is left out of the map from the pre-grasp on.
        An arm reaches a pose in many ways: up to `tries` IK solutions for
        the pre-grasp are tried (the later ones from random starts)."""
        reason = "unreachable"
        for k in range(tries):
            seed = None if k == 0 else self.rng.uniform(self.planner.robot.lower[side], self.planner.robot.upper[side])
            plan, reason = self._plan_grasp_from(side, grasp, ignore, seed)
            if plan is not None:
                return plan, None
        return None, reason

    def _plan_grasp_from(self, side, grasp: Grasp, ignore, seed):
        pl = self.planner
        pre = grasp.moved(-PRE_GRASP * grasp.approach)
        q_pre = pl.robot.ik(side, pre.position, pre.quaternion, seed=seed, rng=self.rng)
        if q_pre is None:
            return None, "unreachable"
        if not pl.free(side, q_pre):
            return None, "pre-grasp in collision"
        above = Grasp(grasp.kind, np.array([*pre.position[:2], max(self.transit, pre.position[2])]), grasp.rotation,
                      grasp.width)
        up, why = self._checked_line(side, pre, above, q_pre)
        if up is None:
            return None, f"descent {why}"
        approach, why = self._checked_line(side, pre, grasp, q_pre, ignore, margin=CLOSE_MARGIN)
        if approach is None:
            return None, f"approach {why}"
        lifted = grasp.moved([0, 0, LIFT])
        lift, why = self._checked_line(side, grasp, lifted, approach[-1], ignore, steps=3, margin=CLOSE_MARGIN)
        if lift is None:
            return None, f"lift {why}"
        top = lifted.moved([0, 0, max(0.0, self.transit - lifted.position[2])])
        rise = self._line(side, lifted, top, lift[-1], steps=2) if top.position[2] > lifted.position[2] + 1e-3 else []
        if rise is None:
            return None, "rise unreachable"
        return {"descend": up[::-1][1:] + [q_pre], "above": up[-1], "approach": approach, "lift": lift,
                "rise": rise}, None

    def _plan_release(self, side, grasp: Grasp, box_obj: ObjectBox, place, start, ignore=(),
                      max_searches: int = RELEASE_SEARCHES):
        """From `start` (7,) at the transit height with the object in hand: a
        path to above `place` (3,) (the box's opening), and the line down to
        where the object's bottom is PLACE_CLEARANCE above the rim, the tool
        turned about z in a few ways. `ignore`: the voxels the object itself
        left behind on the table. At most `max_searches` carry paths are
        planned. Returns (carry path, lower line, paths planned), the first
        two None if none was found."""
        hang = grasp.position[2] - box_obj.bottom
        release = np.array([place[0], place[1], place[2] + PLACE_CLEARANCE + hang])
        above = release.copy()
        above[2] = max(self.transit, release[2])
        searches = 0
        for yaw in (0.0, np.pi / 2, -np.pi / 2, np.pi):
            if searches >= max_searches:
                break
            g_above = Grasp(grasp.kind, above, rpy_matrix(0.0, 0.0, yaw) @ grasp.rotation, grasp.width)
            q_above = self.planner.robot.ik(side, g_above.position, g_above.quaternion, rng=self.rng)
            if q_above is None:
                continue
            lower, _ = self._checked_line(side, g_above, Grasp(grasp.kind, release, g_above.rotation, grasp.width),
                                          q_above, ignore, steps=3)
            if lower is None:
                continue
            carry = self.planner.plan(side, start, q_above, ignore=ignore, max_iterations=PLAN_ITERATIONS)
            searches += 1
            if carry is not None:
                return carry, lower, searches
        return None, None, searches

    # -- one request ----------------------------------------------------------------------------
    def plan_pick(self, side: str, pick) -> "PickPlan":
        """Look, find the cluster nearest `pick` (3,) m, rebuild the collision
        map from this view, and plan a grasp of it with arm `side` (the first
        candidate that works) and the path from where the arm is to above it.
        Nothing moves in the simulation."""
        try:
            perception, _ = self.look(near=pick)
        except WorkbookError as exc:      # e.g. no table plane in this view: report it, do not stop the run
            return PickPlan(None, failure=f"could not perceive the table ({exc})")
        if not perception.clusters:
            return PickPlan(perception, failure="no clusters seen")
        d = np.linalg.norm(perception.centroids - np.asarray(pick, float), axis=1)
        target = int(np.argmin(d))
        if d[target] > 0.08:
            return PickPlan(perception, target, failure="object no longer where it was seen")
        box_obj = object_box(perception.clusters[target].points)
        table_z = float(np.median(perception.table.points[:, 2])) if perception.table is not None else box_obj.bottom
        self.transit = max(TRANSIT_Z, table_z + TRANSIT_ABOVE_TABLE)
        self.planner.sync(self.robot)
        self.planner.set_map(*self.collision_clouds(perception, self.planner.voxel))
        self.planner.hold(None)
        mine = (f"cluster:{target}",)   # the fingers may touch the object being picked, nothing else
        shoulder = self.robot.link_pose(self.robot.links[f"{side}_shoulder_pan_link"])[0]
        out = PickPlan(perception, target, perception.centroids[target], box_obj)
        reasons = []
        for grasp in grasp_candidates(box_obj, table_z, shoulder):
            self.planner.robot.set_fingers(side, grasp.opening)     # the hand pre-shaped for this object
            plan, reason = self._plan_grasp(side, grasp, ignore=mine)
            if plan is not None:
                out.grasp, out.plan = grasp, plan
                break
            reasons.append(f"{grasp.kind}: {reason}")
        self.planner.robot.set_fingers(side, out.grasp.opening if out.grasp else None)
        if out.plan is None:
            out.failure = "; ".join(dict.fromkeys(reasons)) or "too wide to grasp"
            return out
        out.path = self.planner.plan(side, self.robot.arm_configuration(side), out.plan["above"],
                                     max_iterations=PLAN_ITERATIONS)
        if out.path is None:
            out.failure = "no path to above the object"
        return out

    def pick_and_place(self, request: dict, box, *, judge: str | None = None) -> PickResult:
        """Execute one request (as `recognition.load_requests` gives it): find
        its cluster near the pick pose, grasp, lift, carry, release into `box`
        (a worlds.DropBox). Retries up to `max_attempts` times; never raises
        for a failed grasp, reports it. The robot acts on what it sees and
        feels (the cloud, finger contacts, the gripper's opening); `judge`,
        the true object's name, is used only to score the result."""
        t0 = time.perf_counter()
        side, name = request["arm_name"], request["object_name"]
        result = PickResult(object=name, arm=side, assisted=self.assist)
        pick = np.asarray(request["pick"], float)
        judged = judge if judge in self.scene.bodies else None
        for attempt in range(1, self.max_attempts + 1):
            result.attempts = attempt
            planned = self.plan_pick(side, pick)
            if planned.failure in ("no clusters seen", "object no longer where it was seen"):
                result.failure = planned.failure
                break
            if planned.failure is not None:
                result.failure = planned.failure
                result.history.append(result.failure)
                continue
            pick, box_obj, grasp, plan, path = (planned.centroid, planned.box, planned.grasp, planned.plan,
                                                planned.path)
            result.grasp = grasp.kind
            self.robot.open_gripper(self.scene, side, grasp.opening)
            self._move(side, path)
            self._move(side, [plan["above"]] + plan["descend"])
            self._move(side, [plan["descend"][-1]] + plan["approach"])
            touched = self.robot.close_gripper(self.scene, side)
            constraint = None
            if self.assist and touched:
                objects = sorted(touched - set(self.scene.static.values()))   # never the table or a box
                constraint = self._attach(side, objects[0]) if objects else None
            self._move(side, [plan["approach"][-1]] + plan["lift"])
            if not touched or not self.robot.holding(side):
                result.failure = "grasp slipped" if touched else "closed on nothing"
                result.history.append(result.failure)
                self._let_go(side, constraint)
                continue
            self._move(side, [plan["lift"][-1]] + plan["rise"])
            # carry: plan with the object in hand, against the map and the furniture
            T_tool = make_transform(grasp.rotation, grasp.position)
            T_obj = make_transform(np.column_stack([[*box_obj.axes[0], 0], [*box_obj.axes[1], 0], [0, 0, 1]]),
                                   box_obj.centre)
            self.planner.hold(Held(tuple(np.maximum(box_obj.extents, 0.01)), np.linalg.inv(T_tool) @ T_obj))
            q_top = ([plan["lift"][-1]] + plan["rise"])[-1]
            # the requested place first; if the arm cannot get there, the box's middle, then its other slots
            from .recognition import place_slot
            places = [np.asarray(request["place"], float), np.asarray(box.position, float)]
            places += [place_slot(box, k) for k in range(9)]
            places = list({tuple(np.round(p, 4)): p for p in places}.values())   # each place once, in order
            searches = 0     # bounded by RELEASE_SEARCHES carry paths over all places, never by time
            for place in places:
                carry, lower, n = self._plan_release(side, grasp, box_obj, place, q_top,
                                                     ignore=(f"cluster:{planned.target}",),
                                                     max_searches=RELEASE_SEARCHES - searches)
                searches += n
                if carry is not None or searches >= RELEASE_SEARCHES:
                    break
            self.planner.hold(None)
            if carry is None:
                result.failure = "no path to the box"
                result.history.append(result.failure)
                back = [q_top] + (plan["rise"][::-1] + [plan["lift"][-1]])[1:] + plan["lift"][::-1][1:] + [plan["approach"][-1]]
                self._move(side, back)   # put it back down where it was
                self._let_go(side, constraint)
                continue
            self._move(side, carry)
            self._move(side, [carry[-1]] + lower)
            dropped = not self.robot.holding(side)
            self._let_go(side, constraint)
            result.failure = "dropped on the way" if dropped else None
            if not dropped:
                break
            result.history.append(result.failure)
            # dropped: look again; if it fell back on the table, the next attempt finds it there
        if judged is not None:
            result.placed = _inside_box(self.scene.object_pose(judged)[0], box)
            if result.failure is None and not result.placed:
                result.failure = "not in the box"
        result.seconds = round(time.perf_counter() - t0, 2)
        self.log.append(result)
        return result

    def _attach(self, side, body):
        """The optional grasp assist: fix the object to the gripper (like the
        original's grasp plugin). Off unless Picker(assist=True)."""
        r = self.robot
        palm = r.links[f"{side}_gripper_link"]
        ls = pb.getLinkState(r.body, palm, physicsClientId=self.scene.client)
        bp, bq = pb.getBasePositionAndOrientation(body, physicsClientId=self.scene.client)
        inv_p, inv_q = pb.invertTransform(ls[4], ls[5])
        rel_p, rel_q = pb.multiplyTransforms(inv_p, inv_q, bp, bq)
        return pb.createConstraint(r.body, palm, body, -1, pb.JOINT_FIXED, [0, 0, 0], rel_p, [0, 0, 0], rel_q,
                                   physicsClientId=self.scene.client)

    def _let_go(self, side, constraint):
        """Open the hand, rise straight up to the transit height, go home."""
        from .robot import HOME
        if constraint is not None:
            pb.removeConstraint(constraint, physicsClientId=self.scene.client)
        self.robot.open_gripper(self.scene, side)
        self.scene.step(0.3)
        self.planner.sync(self.robot)
        q = self.robot.arm_configuration(side)
        p, quat = self.robot.tool_pose(side)
        here = Grasp("", p, np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3), 0.0)
        up = here.moved([0, 0, max(0.0, self.transit - p[2])])
        rise = self._line(side, here, up, q, steps=2) if up.position[2] > p[2] + 1e-3 else []
        start = (rise or [q])[-1]
        if rise:
            self._move(side, [q] + rise)
        back = (self.planner.plan(side, start, HOME[side], max_iterations=PLAN_ITERATIONS)
                or self.planner.plan(side, start, HOME[side], max_iterations=PLAN_ITERATIONS, margin=CLOSE_MARGIN))
        if back is not None:        # never an unchecked move: without a path the arm stays where it is
            self._move(side, back)


def run_scene(scene, *, pick_list=None, model=None, card=None, seed: int = 0, assist: bool = False,
              max_attempts: int = MAX_ATTEMPTS, out_dir=None, progress: bool = False) -> dict:
    """The main job on a built scene: render, recognise, write the requests
    (`out_dir/output_N.yaml` when `out_dir` is given), then execute every
    request with its arm. Returns a report: one row per request (object,
    whether its label was right, arm, placed in the right box, seconds,
    attempts, failure) and the physics checks (objects knocked off the
    table, the robot's deepest penetration of a table or box)."""
    from pathlib import Path

    from .camera import frame_to_cloud
    from .perception import majority_label, match_clusters
    from .recognition import load_requests, plan_requests, recognize, write_requests
    from .worlds import load_pick_list

    t0 = time.perf_counter()
    world = scene.world
    if pick_list is None:
        pick_list = load_pick_list(world.test_scene_num, scene.catalogue, groups=[b.group for b in world.boxes])
    from .survey import object_tables
    views = None
    if len(object_tables(world)) > 1:
        # Objects on several tables: turn to look at each, fuse the views, perceive table by table.
        from .recognition import Recognition, label_clusters, model_and_card
        from .survey import fuse, look_around, perceive_tables
        views = look_around(scene, seed=seed)
        found = perceive_tables(fuse([v.cloud for v in views]), world, views)
        model, card = model_and_card(model, card)
        labels, confidence, novelty = label_clusters(found.clusters, model, card)
        classes = list(card["classes"])
        rec = Recognition(labels, confidence, found.centroids, found, classes, novelty)
        truth = [None if (k := majority_label(c)) is None else c.names[k] for c in found.clusters]
    else:
        cloud = frame_to_cloud(scene.camera(base_yaw=scene.robot.base_yaw()).render(seed=seed))
        rec = recognize(cloud, model, card)
        truth = [m.object for m in match_clusters(rec.perception, cloud)]
    requests = plan_requests(rec, pick_list, world.boxes, world.test_scene_num)
    out_file = None
    if out_dir is not None:
        out_file = write_requests(requests, Path(out_dir) / f"output_{world.test_scene_num}.yaml")
        entries = load_requests(out_file)
    else:
        entries = [{**r, "pick": np.array([r["pick_pose"]["position"][k] for k in "xyz"]),
                    "place": np.array([r["place_pose"]["position"][k] for k in "xyz"])}
                   for r in requests["object_list"]]
    boxes_by_arm = {b.arm: b for b in world.boxes}
    group_box = {b.group: b for b in world.boxes}
    groups = {item.name: item.group for item in pick_list.items}
    picker = Picker(scene, seed=seed, assist=assist, max_attempts=max_attempts)
    rows = []
    try:
        iterator = entries
        if progress:
            from tqdm.auto import tqdm
            iterator = tqdm(entries, desc=f"world {world.name}", unit="object")
        for entry in iterator:
            k = int(np.argmin(np.linalg.norm(rec.centroids - entry["pick"], axis=1)))
            true_name = truth[k]
            right_box = group_box.get(groups.get(true_name))
            r = picker.pick_and_place(entry, boxes_by_arm[entry["arm_name"]], judge=true_name)
            r.label_correct = true_name == entry["object_name"]
            rows.append((r, true_name, right_box))
    finally:
        picker.close()
    # Judged once everything has come to rest: each object inside the box of its true group, once.
    rows, settled = judge_run(scene, rows)
    knocked = _knocked_off(scene)
    distractors = {p.name for p in world.objects if p.distractor}
    clusters = [{"label": label, "object": t, "confidence": round(float(c), 4),
                 "centroid": [round(float(v), 4) for v in xyz]}
                for label, t, c, xyz in zip(rec.labels, truth, rec.confidence, rec.centroids)]
    catalogue_objects = [p.name for p in world.objects if not p.distractor]
    return {"world": world.name, "test_scene_num": world.test_scene_num,
            "clusters": clusters, "looked_around": views is not None,
            "recognised": sorted({c["object"] for c in clusters if c["object"] == c["label"]} & set(catalogue_objects)),
            "distractors_labelled": sorted(c["object"] for c in clusters
                                           if c["object"] in distractors and c["label"] != UNKNOWN),
            "requests_file": None if out_file is None else str(out_file),
            "rows": rows, "not_found": requests["not_found"],
            "requested": len(rows), "placed_correctly": sum(r["placed"] for r in rows),
            "knocked_off": knocked, "on_tables": _on_tables(scene), "settle_steps": settled,
            "max_penetration_m": round(picker.monitor.penetration, 4),
            "assist": assist, "seconds": round(time.perf_counter() - t0, 2)}


def settle(scene, *, min_steps: int = SETTLE_STEPS, max_steps: int = SETTLE_MAX_STEPS, every: int = 24,
           speed: float = REST_SPEED, spin: float = REST_SPIN) -> int:
    """Step the physics until every object is at rest: at least `min_steps`
    time steps, then until, at `every`-step checks, no object moves faster
    than `speed` (m/s) or turns faster than `spin` (rad/s) at two checks in a
    row, or `max_steps` steps in all. Counts of simulated steps bound it,
    never the wall clock. Returns the steps taken."""
    scene.step_n(min_steps)
    steps, still = min_steps, 0
    while steps < max_steps and still < 2:
        moving = False
        for body in scene.bodies.values():
            v, w = pb.getBaseVelocity(body, physicsClientId=scene.client)
            if np.linalg.norm(v) > speed or np.linalg.norm(w) > spin:
                moving = True
                break
        still = 0 if moving else still + 1
        if still < 2:
            n = min(every, max_steps - steps)
            scene.step_n(n)
            steps += n
    return steps


def judge_run(scene, results) -> tuple:
    """Judge the requests of a run from the physics once everything has
    settled (see `settle`): `results` is a list of (PickResult, the true name
    of the object its request was matched to, the box of that object's true
    group). A row is placed when that object rests inside that box (see
    `_inside_box`); one physical object satisfies one request only: the
    request that named it rightly claims it first, then the others in order,
    and a later claim is reported, not counted. Returns (rows as dicts, the
    settle steps taken)."""
    steps = settle(scene)
    order = sorted(range(len(results)), key=lambda i: results[i][0].object != results[i][1])   # stable
    rows, claimed = [None] * len(results), set()
    for i in order:
        result, true_name, right_box = results[i]
        row = result.row()
        inside = bool(true_name in scene.bodies and right_box is not None
                      and _inside_box(scene.object_pose(true_name)[0], right_box))
        row["placed"] = inside and true_name not in claimed
        if row["placed"]:
            claimed.add(true_name)
            row["failure"] = None
        elif inside:
            row["failure"] = f"{true_name} counted for another request"
        elif row["failure"] is None:
            row["failure"] = "not in the box"
        rows[i] = row
    return rows, steps


def _contacts(scene, body, depth: float = CONTACT_DISTANCE) -> set:
    """Bodies touching `body` (contact distance at most `depth` m) after the last physics step."""
    return {c[2] for c in pb.getContactPoints(bodyA=body, physicsClientId=scene.client) if c[8] <= depth}


def _on_tables(scene) -> list:
    """Objects resting on a table (sorted names), from the physics' contacts
    after the last step: touching a table and not the floor, or resting on
    such an object (a pile is followed down to the table). Objects inside
    a box are not on a table."""
    tables = {b for name, b in scene.static.items() if name.startswith("table:")}
    floor = scene.static.get("floor")
    touching = {name: _contacts(scene, body) for name, body in scene.bodies.items()}
    body_name = {body: name for name, body in scene.bodies.items()}
    boxed = {name for name in scene.bodies
             if any(_inside_box(scene.object_pose(name)[0], b) for b in scene.world.boxes)}
    candidates = {name for name, t in touching.items() if floor not in t and name not in boxed}
    on = {name for name in candidates if touching[name] & tables}
    for _ in range(len(candidates)):                 # follow piles down: at most one object more per round
        more = {name for name in candidates - on if {body_name.get(b) for b in touching[name]} & on}
        if not more:
            break
        on |= more
    return sorted(on)


def _knocked_off(scene) -> list:
    """Objects (sorted names) neither inside a box nor resting on a table
    (see `_on_tables`): on the floor, against a table's leg or edge but not
    on its top, on a box's rim, or still in the hand. Judged from PyBullet's
    contacts, not from bounding boxes (a box lying on its side reaches
    below the table top while it lies on it)."""
    on = set(_on_tables(scene))
    return sorted(name for name in scene.bodies
                  if name not in on and not any(_inside_box(scene.object_pose(name)[0], b) for b in scene.world.boxes))


def snapshot(scene, width: int = 800, height: int = 600) -> np.ndarray:
    """(H, W, 3) uint8: the whole scene seen from above, in front of the robot and to its right."""
    from .camera import NO_NOISE, Camera, Intrinsics, look_at
    yaw = scene.robot.base_yaw() if scene.robot is not None else 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    eye = np.array([2.0 * c + 0.9 * s, 2.0 * s - 0.9 * c, 2.0])     # in front of the robot, to its right
    camera = Camera(scene.client, look_at(eye, [0.2 * c, 0.2 * s, 0.55]), Intrinsics(width, height, 1.1),
                    near=0.1, far=8.0)
    return camera.render(noise=NO_NOISE, seed=0).rgb


def run_world(world, *, catalogue=None, model=None, card=None, seed: int = 0, assist: bool = False,
              max_attempts: int = MAX_ATTEMPTS, out_dir="out", gui: bool = False, progress: bool = False) -> dict:
    """Build `world` (1, 2, 3, 'challenge', a path or a World), run the main
    job on it (see `run_scene`), write `out_dir/output_N.yaml` and a PNG
    snapshot of the scene afterwards; returns the report with "snapshot"."""
    from pathlib import Path

    from .plots import plot_images, save_figure
    from .scene import build_scene
    with build_scene(world, catalogue, gui=gui) as scene:
        report = run_scene(scene, model=model, card=card, seed=seed, assist=assist, max_attempts=max_attempts,
                           out_dir=out_dir, progress=progress)
        image = snapshot(scene)
    import matplotlib.pyplot as plt
    png = Path(out_dir) / f"run_{report['world']}.png"
    fig = plot_images([image], [f"{report['world']}: {report['placed_correctly']} of {report['requested']} placed"],
                      size=8.0)
    save_figure(fig, png)
    plt.close(fig)
    report["snapshot"] = str(png)
    return report


def _true_grasp_axes(spec, quaternion):
    """(narrow horizontal width (m), its direction (3,)) of an object in the
    pose `quaternion`: a mesh's from its own vertices (`footprint`, whatever
    its yaw); a primitive's from its catalogue size: of its three box axes,
    the one nearest vertical is its height."""
    if spec.shape == "mesh":
        shape = footprint(shape_vertices(spec), np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3))
        return shape.width, shape.width_axis
    # the shape's own frame: the object's, turned by the shape's yaw inside it (see workbook.catalogue)
    R = np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3) @ rpy_matrix(0.0, 0.0, spec.yaw)
    size = np.asarray(spec.size if spec.shape == "box" else (spec.size[0], spec.size[0], spec.height), float)
    up = int(np.argmax(np.abs(R[2])))
    i = min((i for i in range(3) if i != up), key=lambda i: size[i])
    axis = R[:, i].copy()
    axis[2] = 0.0
    return float(size[i]), axis / max(np.linalg.norm(axis), 1e-9)


def clutter_pick_scene(index: int, seed: int, catalogue_path=None, model_path=None, assist: bool = False) -> list:
    """Scene `index` of the clutter series `seed` (the same scenes as
    `workbook.clutter`), now with the PR2: objects on the robot's left go to
    the left (red) box, the others to the right (green). Returns one record
    per placed object: whether it was recognised, whether it can be picked
    (narrow enough for the open gripper as it lies, and a top grasp at its
    true place within the named arm's reach) and whether it was placed in
    the right box, judged from the physics."""
    from .catalogue import load_catalogue
    from .classifier import DEFAULT_MODEL, load_model
    from .clutter import fill_clutter
    from .scene import build_scene
    from .worlds import PickItem, PickList, load_world

    catalogue = load_catalogue(catalogue_path)
    model, card = load_model(model_path or DEFAULT_MODEL)
    world = load_world(1)
    world.objects, world.name = [], f"clutter{index}"
    with build_scene(world, catalogue, settle=0.0) as scene:
        placed, _ = fill_clutter(scene, catalogue, index, seed)
        groups = {b.arm: b.group for b in world.boxes}
        poses = {n: scene.object_pose(n) for n in placed}
        boxes = {n: pb.getAABB(scene.bodies[n], physicsClientId=scene.client) for n in placed}   # before the run
        items = [PickItem(n, groups["left" if poses[n][0][1] > 0 else "right"]) for n in placed]
        pick_list = PickList(world.test_scene_num, items, path=None)
        report = run_scene(scene, pick_list=pick_list, model=model, card=card, seed=seed * 1000 + index,
                           assist=assist)
        rows = {r["object"]: r for r in report["rows"] if r["label_correct"]}
        records = []
        for item in items:
            origin, quat = poses[item.name]
            side = "left" if item.group == groups["left"] else "right"
            width, closing = _true_grasp_axes(scene.specs[item.name], quat)
            lo, hi = boxes[item.name]
            # within reach: a top grasp at its true place has an IK solution, one way round or the other
            target = [origin[0], origin[1], max(hi[2] - GRASP_DEPTH, lo[2] + FINGER_CLEARANCE)]
            # (bounded by the IK's own counts; each call draws its random starts from a generator seeded 0)
            reach = any(scene.robot.ik(side, target, Grasp("top", None, _frame([0, 0, -1], sign * closing),
                                                           width).quaternion, rng=np.random.default_rng(0)) is not None
                        for sign in (1.0, -1.0))
            row = rows.get(item.name)
            records.append({"scene": index, "object": item.name, "recognised": row is not None,
                            "pickable": bool(reach and width <= MAX_OPENING), "placed": bool(row and row["placed"]),
                            "failure": row["failure"] if row else None})
    return records


def run_clutter_picks(scenes: int = 50, seed: int = 0, *, catalogue=None, model_path=None, assist: bool = False,
                      workers: int = -1, progress: bool = False, backend=None) -> dict:
    """Pick-and-place on `scenes` clutter scenes of the series `seed` (run
    on `backend`, a `scaleout.Backend`; default: `workers` joblib processes);
    returns the records and the figure: of the objects recognised and
    pickable, the fraction placed in the right box."""
    from .catalogue import Catalogue
    from .scaleout import Backend, worker_path
    if not (isinstance(scenes, int) and scenes >= 1):
        raise WorkbookError(f"expected a whole number of scenes >= 1, got {scenes!r}", field="scenes")
    backend = (backend or Backend(workers=workers)).validate()
    catalogue_path = worker_path(catalogue.path if isinstance(catalogue, Catalogue) else catalogue)
    tasks = [(i, seed, catalogue_path, worker_path(model_path), assist) for i in range(scenes)]
    with backend.session() as run:
        by_scene = dict(run(clutter_pick_scene, tasks, desc="clutter picks", unit="scene", progress=progress))
    records = [r for i in range(scenes) for r in by_scene[i]]
    eligible = [r for r in records if r["recognised"] and r["pickable"]]
    placed = sum(r["placed"] for r in eligible)
    return {"scenes": scenes, "seed": seed, "objects": len(records),
            "recognised": sum(r["recognised"] for r in records), "pickable": len(eligible), "placed": placed,
            "rate": placed / len(eligible) if eligible else 0.0, "assist": assist, "records": records}
