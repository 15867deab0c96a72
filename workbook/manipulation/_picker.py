"""The picker: one object picked and placed by the PR2, driven by what it sees.

    picker = Picker(scene, params=PickParams())
    result = picker.pick_and_place(request, box)   # a PickResult; result.failure a failures.Failure or None
    picker.close()

For each request the robot looks again, finds the cluster nearest the pick
pose, rebuilds the collision map from that view, plans a grasp (see
`workbook.manipulation`) and the motions around it, then grasps, lifts, carries
and releases into the box, retrying from a fresh view when something goes
wrong. Every search stops on counts, never on the clock.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from ..sim import Camera, frame_to_cloud, HOME, PenetrationMonitor
from ..base import WorkbookError
from ._failures import Failure, FailureKind
from ._grasps import (Grasp, GraspParams, ObjectBox, check_at_least, clutter_candidates, grasp_candidates,
    grasp_clear, object_box)
from ._motions import ArmMotions, GraspMotions
from ..perception import perceive
from ._collision_map import perception_map, target_pieces
from ._planning import RRT_ITERATIONS, Held, Planner
from ..recognition import default_classifier, place_slot, object_tables, table_params, turn_base
from ..geometry import make_transform

NEIGHBOUR_REACH = 0.3   # metres: clusters whose centroid is this near the target's are checked against each grasp
RISE_JUMP = 0.5         # rad: a rise (a few cm of straight tool line) moving a joint more than this in a step jumped


@dataclass(frozen=True)
class PickParams:
    """Every parameter of picking and judging, with its unit; validated when made.

    grasp: the grasps' geometry (see `grasps.GraspParams`).
    pre_grasp: metres back along the approach before the grasp.
    lift: metres straight up after closing.
    close_margin: metres of clearance demanded near the grasp (approach and lift).
    place_clearance: metres between the held object's bottom and the box's rim when released.
    max_attempts: tries per request, each from a fresh view, before it is reported (count).
    transit_z, transit_above_table: the tool travels between table and boxes at
        least transit_z metres high and transit_above_table metres above the
        table it picks from.
    plan_iterations: RRT-Connect samples of one search (count; see `Planner.plan`;
        the worlds' picks need at most about 250).
    ik_tries: IK solutions tried for each grasp's pre-grasp (count).
    max_grasps: grasps planned at most for one attempt, the free ones best first (count;
        see `Picker.candidates`).
    release_searches: carry paths planned in the search for a way into the box,
        over all places and turns (count; the worlds' picks need one).
    settle_steps, settle_max_steps: simulated steps (of scene.TIME_STEP) the
        physics runs before a run is judged: at least settle_steps (240: 1 s),
        then while any object still moves, up to settle_max_steps (2400: 10 s).
    rest_speed, rest_spin: an object moves while faster than rest_speed (m/s)
        or turning faster than rest_spin (rad/s).
    contact_distance: metres: bodies this close or closer touch, for the judge.
    """

    grasp: GraspParams = GraspParams()
    pre_grasp: float = 0.10
    lift: float = 0.12
    close_margin: float = 0.005
    place_clearance: float = 0.06
    max_attempts: int = 3
    transit_z: float = 0.95
    transit_above_table: float = 0.35
    plan_iterations: int = RRT_ITERATIONS
    ik_tries: int = 3
    release_searches: int = 4
    max_grasps: int = 16
    settle_steps: int = 240
    settle_max_steps: int = 2400
    rest_speed: float = 0.005
    rest_spin: float = 0.05
    contact_distance: float = 0.001

    def __post_init__(self):
        if not isinstance(self.grasp, GraspParams):
            raise WorkbookError(f"expected a GraspParams, got {type(self.grasp).__name__}", field="grasp")
        for name in ("pre_grasp", "lift", "close_margin", "place_clearance", "transit_z", "transit_above_table",
                     "rest_speed", "rest_spin", "contact_distance"):
            check_at_least(self, name, 0.0, "a number >= 0")
        for name in ("max_attempts", "plan_iterations", "ik_tries", "release_searches", "max_grasps", "settle_steps",
                     "settle_max_steps"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 1):
                raise WorkbookError(f"expected a whole number >= 1, got {value!r}", field=name)
        if self.settle_steps > self.settle_max_steps:
            raise WorkbookError(f"the least settle steps ({self.settle_steps}) are above the most "
                                f"({self.settle_max_steps})", field="settle_steps")


@dataclass(frozen=True)
class PickResult:
    """What the picker did for one request, made once its attempts are over:
    `placed` is read from the physics right after the last attempt (in the
    requested box; the main job judges again, against the true object's box,
    once everything has settled), `failure` (a `failures.Failure`, None when
    it went well) and `history` (the failure of each failed attempt) are data."""

    object: str
    arm: str
    placed: bool = False
    attempts: int = 0
    seconds: float = 0.0
    grasp: str | None = None
    failure: Failure | None = None
    assisted: bool = False
    history: tuple[Failure, ...] = ()


def inside_box(position, box) -> bool:
    """Whether a point (3,) m (world frame) lies within a drop box's walls, below its rim."""
    (x, y, z), (sx, sy, sz) = box.position, box.size
    p = np.asarray(position, float)
    return bool(abs(p[0] - x) < sx / 2 - box.wall and abs(p[1] - y) < sy / 2 - box.wall
                and z - sz - 0.01 <= p[2] <= z + 0.02)


@dataclass
class PickPlan:
    """What `Picker.plan_pick` found: the view's PerceptionResult, the target
    cluster's index, centroid (3,) and box, the chosen Grasp, the pick's
    configurations (`plan`, a GraspMotions), the `path` to above the object
    and the `transit` height (m) the tool keeps between table and box;
    `failure` (a Failure) says why not; `pieces` the target's fragments (see
    `target_pieces`)."""

    perception: object
    target: int | None = None
    pieces: tuple = ()
    centroid: np.ndarray | None = None
    box: ObjectBox | None = None
    grasp: Grasp | None = None
    plan: GraspMotions | None = None
    path: list | None = None
    transit: float | None = None
    failure: Failure | None = None

    mine = property(lambda self: tuple(f"cluster:{k}" for k in (self.target, *self.pieces)),
                    doc="The collision map's entries of the object picked (the fingers may touch them, nothing else).")


class Picker:
    """Executes pick-and-place requests in `scene` with its PR2: `params`
    (PickParams) shape the picks, `perception` (a PerceptionParams, default
    the pipeline's) the views, `seed` the planner's and IK's random draws;
    `assist` fixes a caught object to the hand (off: friction alone holds it);
    `classifier` (default recognition's) tells fragments (`target_pieces`)."""

    def __init__(self, scene, *, seed: int = 0, assist: bool = False, params: PickParams = PickParams(),
                 perception=None, classifier=None):
        if scene.robot is None:
            raise WorkbookError("the scene has no robot: build it with build_scene(..., robot=True)")
        if not isinstance(params, PickParams):
            raise WorkbookError(f"expected a PickParams, got {type(params).__name__}", field="params")
        self.scene, self.robot = scene, scene.robot
        self.seed, self.assist, self.params, self.perception = seed, assist, params, perception
        self.classifier = classifier
        self.planner = Planner(scene.world, base_yaw=self.robot.base_yaw(), seed=seed)
        self.rng = np.random.default_rng(seed)
        self.motions = ArmMotions(self.planner, self.rng, params)   # shares the picker's random generator
        self.monitor = PenetrationMonitor(scene)
        scene.hooks.append(self.monitor)   # it watches every physics step: motions, turns, the gripper
        self.frames = 0
        self.log: list = []     # every PickResult so far, in order
        self.tables = object_tables(scene.world)
        # With objects on more than one table (the challenge world) the robot turns to look at each.
        self.survey = len(self.tables) > 1

    def close(self):
        if self.monitor in self.scene.hooks:
            self.scene.hooks.remove(self.monitor)
        self.planner.close()

    # -- perception for the map -----------------------------------------------------------------
    def look(self, near=None):
        """Render the torso camera and perceive: (PerceptionResult, cloud).
        With objects on several tables, first turn the base to face the table
        nearest `near` (3,), perceive that table alone, and turn back."""
        params = self.perception
        if self.survey:
            table = self.table_near(near)
            turn_base(self.scene, float(np.arctan2(table.centre[1], table.centre[0])))
            params = table_params(table, self.perception)
        frame = Camera.from_scene(self.scene, base_yaw=self.robot.base_yaw()).render(seed=self.seed + 1000 + self.frames)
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

    def _move(self, side, waypoints):
        self.robot.execute(self.scene, side, waypoints)

    # -- one request ----------------------------------------------------------------------------
    def plan_pick(self, side: str, pick) -> PickPlan:
        """Look, find the cluster nearest `pick` (3,) m, rebuild the collision
        map from this view, and plan a grasp of it with arm `side` (the first
        candidate that works) and the path from where the arm is to above it.
        Nothing moves in the simulation."""
        try:
            perception, _ = self.look(near=pick)
        except WorkbookError as exc:      # e.g. no table plane in this view: report it, do not stop the run
            return PickPlan(None, failure=Failure(FailureKind.NOT_PERCEIVED, str(exc)))
        if not perception.clusters:
            return PickPlan(perception, failure=Failure(FailureKind.NO_CLUSTERS))
        d = np.linalg.norm(perception.centroids - np.asarray(pick, float), axis=1)
        target = int(np.argmin(d))
        if d[target] > 0.08:
            return PickPlan(perception, target, failure=Failure(FailureKind.MOVED))
        target, pieces = target_pieces(perception.clusters, target,
                                       lambda cs: (self.classifier or default_classifier()).label(cs)[0])
        box_obj = object_box(np.concatenate([perception.clusters[k].points for k in (target, *pieces)]),
                             self.params.grasp.top_slice)
        table_z = float(np.median(perception.table.points[:, 2])) if perception.table is not None else box_obj.bottom
        transit = max(self.params.transit_z, table_z + self.params.transit_above_table)
        self.planner.sync(self.robot)
        self.planner.set_map(*perception_map(perception, self.planner.voxel, target=target))
        self.planner.hold(None)
        shoulder = self.robot.link_pose(self.robot.links[f"{side}_shoulder_pan_link"])[0]
        out = PickPlan(perception, target, pieces, perception.centroids[target], box_obj, transit=transit)
        reasons = []
        grasps, made = self.candidates(perception, target, box_obj, table_z, shoulder, pieces)
        if made and not grasps:
            reasons.append("every grasp: fingers or palm against a neighbour")
        for grasp in grasps:
            self.planner.robot.set_fingers(side, self.params.grasp.opening(grasp.width))   # the hand pre-shaped
            plan, reason = self.motions.plan_grasp(side, grasp, transit, ignore=out.mine)
            if plan is not None:
                out.grasp, out.plan = grasp, plan
                break
            reasons.append(f"{grasp.kind}: {reason}")
        self.planner.robot.set_fingers(side, self.params.grasp.opening(out.grasp.width) if out.grasp else None)
        if out.plan is None:
            out.failure = (Failure(FailureKind.NO_GRASP, "; ".join(dict.fromkeys(reasons))) if reasons
                           else Failure(FailureKind.TOO_WIDE))
            return out
        out.path = self.planner.plan(side, self.robot.arm_configuration(side), out.plan.above,
                                     max_iterations=self.params.plan_iterations)
        if out.path is None:
            out.failure = Failure(FailureKind.NO_PATH_TO_OBJECT)
        return out

    def candidates(self, perception, target: int, box_obj: ObjectBox, table_z: float, shoulder, pieces=()) -> list:
        """The grasps worth planning for cluster `target`, best first, at most
        `params.max_grasps` (a count), and how many there were before the
        check: `grasp_candidates`, then `clutter_candidates`, each kept only
        if its fingers and palm, swept in from the pre-grasp, stay clear of
        the other clusters' points (`grasp_clear`) but for the target's
        `pieces` (cluster indices). Units: metres, world frame."""
        g = self.params.grasp
        centre = perception.centroids[target]
        others = [c.points for k, c in enumerate(perception.clusters) if k != target and k not in pieces
                  and np.linalg.norm(perception.centroids[k] - centre) < NEIGHBOUR_REACH]
        points = np.concatenate(others) if others else np.zeros((0, 3))
        all_grasps = grasp_candidates(box_obj, table_z, shoulder, g) + clutter_candidates(box_obj, table_z, shoulder, g)
        free = [grasp for grasp in all_grasps
                if grasp_clear(grasp, points, g.opening(grasp.width), self.params.pre_grasp, g.clear_margin)]
        return free[:self.params.max_grasps], len(all_grasps)

    def pick_and_place(self, request: dict, box, *, judge: str | None = None, attempts: int | None = None) -> PickResult:
        """Execute one request (as `recognition.load_requests` gives it): find
        its cluster near the pick pose, grasp, lift, carry, release into `box`
        (a worlds.DropBox). Tries up to `attempts` (default `params.max_attempts`) times, each from
        a fresh view; never raises for a failed grasp, reports it. The robot
        acts on what it sees and feels (the cloud, finger contacts, the
        gripper's opening); `judge`, the true object's name, is used only to
        score the result."""
        t0 = time.perf_counter()
        side, name = request["arm_name"], request["object_name"]
        pick = np.asarray(request["pick"], float)
        judged = judge if judge in self.scene.bodies else None
        grasp, failure, history = None, None, []
        for attempt in range(1, (attempts or self.params.max_attempts) + 1):
            planned = self.plan_pick(side, pick)
            if planned.failure is not None:
                failure = planned.failure
                if failure.kind.ends_request:
                    break
                history.append(failure)
                continue
            pick = planned.centroid
            grasp = planned.grasp.kind
            failure = self._execute(side, request, box, planned)
            if failure is None:
                break
            history.append(failure)
            # dropped or slipped: look again; if it fell back on the table, the next attempt finds it there
        placed = judged is not None and inside_box(self.scene.object_pose(judged)[0], box)
        if judged is not None and failure is None and not placed:
            failure = Failure(FailureKind.NOT_IN_BOX)
        result = PickResult(name, side, placed, attempt, round(time.perf_counter() - t0, 2), grasp, failure,
                            self.assist, tuple(history))
        self.log.append(result)
        return result

    def _execute(self, side, request: dict, box, planned: PickPlan) -> Failure | None:
        """Carry out a planned pick: grasp, lift, carry into `box`, release.
        Returns why it failed, or None."""
        grasp, plan, box_obj = planned.grasp, planned.plan, planned.box
        self.robot.open_gripper(self.scene, side, self.params.grasp.opening(grasp.width))
        self._move(side, planned.path)
        self._move(side, [plan.above] + plan.descend)
        self._move(side, [plan.descend[-1]] + plan.approach)
        touched = self.robot.close_gripper(self.scene, side)
        constraint = None
        if self.assist and touched:
            objects = sorted(touched - set(self.scene.static.values()))   # never the table or a box
            constraint = self.robot.attach(side, objects[0]) if objects else None
        self._move(side, [plan.approach[-1]] + plan.lift)
        if not touched or not self.robot.holding(side):
            self._let_go(side, constraint, planned.transit)
            return Failure(FailureKind.SLIPPED if touched else FailureKind.CLOSED_ON_NOTHING)
        T_tool = make_transform(grasp.rotation, grasp.position)
        T_obj = make_transform(np.column_stack([[*box_obj.axes[0], 0], [*box_obj.axes[1], 0], [0, 0, 1]]),
                               box_obj.centre)
        self.planner.hold(Held(tuple(np.maximum(box_obj.extents, 0.01)), np.linalg.inv(T_tool) @ T_obj))
        path = self._unjumped([plan.lift[-1]] + plan.rise)      # jumped: carry from the lift's top (object held)
        self._move(side, path)
        q_top, rise = path[-1], path[1:]
        carry, lower = self._release_path(side, request, box, planned, q_top)
        self.planner.hold(None)
        if carry is None:
            back = [q_top] + (rise[::-1] + [plan.lift[-1]])[1:] + plan.lift[::-1][1:] + [plan.approach[-1]]
            self._move(side, back)   # put it back down where it was
            self._let_go(side, constraint, planned.transit)
            return Failure(FailureKind.NO_PATH_TO_BOX)
        self._move(side, carry)
        self._move(side, [carry[-1]] + lower)
        dropped = not self.robot.holding(side)
        self._let_go(side, constraint, planned.transit)
        return Failure(FailureKind.DROPPED) if dropped else None

    def _release_path(self, side, request: dict, box, planned: PickPlan, q_top):
        """(carry path, lower line) into `box` from `q_top` (7,), or (None, None):
        the requested place first; if the arm cannot get there, the box's
        middle, then its other slots, with at most `params.release_searches`
        carry paths planned over all of them (a count, never a time)."""
        places = [np.asarray(request["place"], float), np.asarray(box.position, float)]
        places += [place_slot(box, k) for k in range(9)]
        places = list({tuple(np.round(p, 4)): p for p in places}.values())   # each place once, in order
        searches, carry, lower = 0, None, None
        for place in places:
            carry, lower, n = self.motions.plan_release(side, planned.grasp, planned.box, place, q_top,
                                                        planned.transit, ignore=planned.mine,
                                                        max_searches=self.params.release_searches - searches)
            searches += n
            if carry is not None or searches >= self.params.release_searches:
                break
        return carry, lower

    @staticmethod
    def _unjumped(path: list) -> list:
        """`path` (a short tool line by IK), or its start alone if a joint moves more than RISE_JUMP in a step: the IK
        jumped (a joint limit) and the arm would swing the held object round, through the neighbours."""
        jumped = max(np.abs(np.subtract(b, a)).max() for a, b in zip(path, path[1:] or path)) > RISE_JUMP
        return path[:1] if jumped else path

    def _let_go(self, side, constraint, transit: float):
        """Open the hand, rise straight up to the `transit` height (m), go home."""
        if constraint is not None:
            pb.removeConstraint(constraint, physicsClientId=self.scene.client)
        self.robot.open_gripper(self.scene, side)
        self.scene.step(0.3)
        self.planner.sync(self.robot)
        q = self.robot.arm_configuration(side)
        p, quat = self.robot.tool_pose(side)
        here = Grasp("", p, np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3), 0.0)
        up = here.moved([0, 0, max(0.0, transit - p[2])])
        line = (self.motions.line(side, here, up, q, steps=2) or []) if up.position[2] > p[2] + 1e-3 else []
        rise = self._unjumped([q] + line)
        start = rise[-1]
        if len(rise) > 1:
            self._move(side, rise)
        iterations = self.params.plan_iterations
        back = (self.planner.plan(side, start, HOME[side], max_iterations=iterations)
                or self.planner.plan(side, start, HOME[side], max_iterations=iterations,
                                     margin=self.params.close_margin))
        if back is not None:        # never an unchecked move: without a path the arm stays where it is
            self._move(side, back)
