"""Motion planning for the PR2: collision checks of arm configurations against the collision map, and RRT-Connect in joint space.

The planner keeps its own PyBullet client (DIRECT) holding a copy of the
robot, the known furniture (tables and drop boxes, from the world file) and
the **collision map**: voxels occupied by the perceived cloud (table and
objects), the object being picked left out. Configurations are checked by
setting the copy's joints and asking PyBullet for the closest points within
a safety margin; the simulation itself is never touched.

    planner = Planner(world)
    planner.set_map({"table": table_points, "soap": soap_points})
    path = planner.plan("left", q_start, q_goal, ignore=("soap",))   # list of (7,) or None

Every search is bounded by counts (RRT-Connect samples, shortcut tries), never
by the wall clock, so the same seed plans the same path on any machine.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from ..sim import Robot, drop_box_body, table_body
from ..world import ARMS
from ..geometry import make_transform
from ._collision_map import VOXEL, voxel_runs, voxelize

COMPOUND_LIMIT = 16     # boxes per PyBullet compound shape (it keeps no more)
MARGIN = 0.015          # clearance demanded from obstacles, metres
CHECK_STEP = 0.02       # largest joint change between checked configurations on a path, rad (about 2 cm at the fingers)
RRT_ITERATIONS = 1000   # default bound of one RRT-Connect search: random samples drawn
SHORTCUT_TRIES = 30     # random shortcuts tried on a path RRT-Connect found
SLOW_SEARCH = 5.0       # seconds after which a search is logged as slow (logged only: it never changes a result)
log = logging.getLogger(__name__)
# The shoulder links turn in place inside the torso: they are not checked against the robot's body.
_SHOULDER_LINKS = ("shoulder_pan", "shoulder_lift")
_BODY_LINKS = ("base_link", "torso_column", "torso_lift_link", "head_tilt_link")


@dataclass
class Held:
    """An object in the hand, for collision checks: a box of `size` (3,) m at
    `tool_from_object` (4, 4) from the tool frame."""

    size: tuple
    tool_from_object: np.ndarray


class Planner:
    """Collision checking and planning for one world (see the module docstring)."""

    def __init__(self, world, *, base_yaw: float = 0.0, voxel: float = VOXEL, margin: float = MARGIN,
                 seed: int = 0):
        self.client = pb.connect(pb.DIRECT)
        self.voxel, self.margin = voxel, margin
        self.rng = np.random.default_rng(seed)
        self.robot = Robot.load(self.client, base_yaw=base_yaw, torso=world.robot.torso_lift, kinematic=True)
        self.furniture = {f"table:{name}": table_body(self.client, t) for name, t in world.tables.items()}
        self.furniture.update({f"box:{b.name}": drop_box_body(self.client, b) for b in world.boxes})
        self.map_bodies: dict = {}      # name -> list of body ids
        self.map_voxels: dict = {}      # name -> (M, 3) voxel centres, metres
        self._aabbs: dict = {}          # static body id -> (lo (3,), hi (3,)), found on first use
        self._obstacle_table = None     # _obstacles(), made again after each set_map
        self.arm_pairs = {side: self._arm_links(side) for side in ARMS}   # side -> (arm links, self-collision pairs)
        self.self_pairs_index = {side: self._pair_index(side) for side in ARMS}
        self._still: dict = {}          # side -> (the robot's moves it was boxed at, (S, 2, 3) boxes of its still links)
        self.held: Held | None = None
        self._held_body = None
        self.checks = 0
        self.searches: list = []        # one (samples drawn, found) per RRT-Connect search, in order

    def close(self):
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- the collision map ----------------------------------------------------------------------
    def set_map(self, clouds: dict, origins: dict | None = None, sizes: dict | None = None):
        """Replace the collision map: `clouds` maps a name (an object, or
        'table') to its (N, 3) points (metres, world frame); `origins` may
        give a name its own grid corner (3,) (the table's, so that its voxels
        end at its surface, not up to a voxel above it), `sizes` a voxel edge
        (m) of its own (default the planner's `voxel`). Each becomes
        static bodies of occupied voxels, merged into boxes along x (see
        `voxel_runs`) and packed 16 to a body, the most a PyBullet compound
        shape holds (`createCollisionShapeArray` silently keeps only 16)."""
        for bodies in self.map_bodies.values():
            for body in bodies:
                pb.removeBody(body, physicsClientId=self.client)
                self._aabbs.pop(body, None)
        self.map_bodies, self.map_voxels = {}, {}
        self._obstacle_table = None
        for name, points in clouds.items():
            size = (sizes or {}).get(name, self.voxel)
            centres = voxelize(points, size, (origins or {}).get(name, (0.0, 0.0, 0.0)))
            self.map_voxels[name] = centres
            boxes_c, boxes_h = voxel_runs(centres, size)
            bodies = []
            for i in range(0, len(boxes_c), COMPOUND_LIMIT):
                c, h = boxes_c[i:i + COMPOUND_LIMIT], boxes_h[i:i + COMPOUND_LIMIT]
                col = pb.createCollisionShapeArray([pb.GEOM_BOX] * len(c), halfExtents=h.tolist(),
                                                   collisionFramePositions=c.tolist(), physicsClientId=self.client)
                bodies.append(pb.createMultiBody(0, col, physicsClientId=self.client))
            self.map_bodies[name] = bodies

    def hold(self, held: Held | None):
        """Carry `held` in the hand for the checks that follow (None: nothing)."""
        if self._held_body is not None:
            pb.removeBody(self._held_body, physicsClientId=self.client)
            self._held_body = None
        self.held = held
        if held is not None:
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[s / 2 for s in held.size],
                                          physicsClientId=self.client)
            self._held_body = pb.createMultiBody(0, col, physicsClientId=self.client)

    def sync(self, robot):
        """Copy the base turn, torso, both arms and the fingers of the simulated `robot`."""
        self.robot.reset(base_yaw=robot.base_yaw(), torso=robot.torso(),
                         arms={side: robot.arm_configuration(side) for side in ARMS})
        for side in ARMS:
            self.robot.set_fingers(side, robot.gripper_opening(side))

    # -- checks ---------------------------------------------------------------------------------
    def _arm_links(self, side):
        """(the links of arm `side`, the (arm link, body link) pairs checked for self-collision)."""
        r = self.robot
        arm = r.arm_links(side)
        free = [r.links[f"{side}_{name}_link"] for name in _SHOULDER_LINKS]
        other = "right" if side == "left" else "left"
        # the moving arm against the robot's body and against the whole other arm (which waits where it is)
        body = [r.links[name] for name in _BODY_LINKS] + r.arm_links(other)
        return arm, [(a, b) for a in arm if a not in free for b in body]

    def collisions(self, side: str, q, ignore=(), margin: float | None = None) -> list:
        """Names of what the robot (and the held object) would touch, within
        `margin` (m; default the planner's), with arm `side` at `q` (7,) rad:
        furniture, map entries, 'self'. `ignore` lists map or furniture names
        to leave out."""
        margin = self.margin if margin is None else margin
        r = self.robot
        r.set_arm(side, q)
        self.checks += 1
        arm, self_pairs = self.arm_pairs[side]
        hits = []
        if self._held_body is not None:
            p, quat = r.tool_pose(side)
            T = make_transform(np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3), p) @ self.held.tool_from_object
            pb.resetBasePositionAndOrientation(self._held_body, T[:3, 3].tolist(),
                                               Rotation.from_matrix(T[:3, :3]).as_quat().tolist(),
                                               physicsClientId=self.client)
        arm_set = set(arm)
        # broad phase: only obstacles whose bounding box comes within the margin of the arm's (and the held
        # object's), all of them tested at once
        links, pair_index = self.self_pairs_index[side]
        arm_boxes = np.array([pb.getAABB(r.body, link, physicsClientId=self.client) for link in links[:len(arm)]])
        link_boxes = np.concatenate([arm_boxes, self._still_boxes(side, links[len(arm):])])   # (L, 2, 3): arm first
        lo, hi = arm_boxes[:, 0].min(axis=0), arm_boxes[:, 1].max(axis=0)
        if self._held_body is not None:
            held_lo, held_hi = pb.getAABB(self._held_body, physicsClientId=self.client)
            lo, hi = np.minimum(lo, held_lo), np.maximum(hi, held_hi)
        lo, hi = lo - margin, hi + margin
        names, bodies, b_lo, b_hi = self._obstacles()
        for k in np.flatnonzero(~((b_lo > hi).any(axis=1) | (b_hi < lo).any(axis=1))).tolist():
            name, body = names[k], bodies[k]
            if name in ignore or name in hits:
                continue
            hit = any(c[3] in arm_set for c in pb.getClosestPoints(r.body, body, margin,
                                                                   physicsClientId=self.client))
            if not hit and self._held_body is not None:
                hit = bool(pb.getClosestPoints(self._held_body, body, margin / 2, physicsClientId=self.client))
            if hit:
                hits.append(name)
        if self._held_body is not None:
            # the object in the hand against the robot itself, but for the hand holding it
            hand = set(self._hand_links(side))
            if any(c[4] not in hand for c in pb.getClosestPoints(self._held_body, r.body, margin / 2,
                                                                 physicsClientId=self.client)):
                hits.append("self")
        if "self" not in hits and self._self_touch(self_pairs, link_boxes, pair_index):
            hits.append("self")
        return hits

    def _self_touch(self, pairs, link_boxes: np.ndarray, pair_index: np.ndarray) -> bool:
        """True if some (arm link, body link) of `pairs` touch (closest points within 0 m), asked only of the
        pairs whose PyBullet boxes (each link's shape and margin) overlap: links with boxes apart cannot touch.
        `link_boxes` (L, 2, 3): each link's (lo, hi); `pair_index` (P, 2): the rows of each pair's links."""
        a, b = link_boxes[pair_index[:, 0]], link_boxes[pair_index[:, 1]]
        apart = ((a[:, 0] > b[:, 1]) | (b[:, 0] > a[:, 1])).any(axis=1)
        return any(pb.getClosestPoints(self.robot.body, self.robot.body, 0.0, linkIndexA=pairs[k][0],
                                       linkIndexB=pairs[k][1], physicsClientId=self.client)
                   for k in np.flatnonzero(~apart).tolist())

    def _still_boxes(self, side, links) -> np.ndarray:
        """(S, 2, 3) the bounding boxes of `links`, the body's and the other arm's, which a check of arm `side`
        does not move: asked of PyBullet again only once the robot's body or that other arm was set since."""
        r = self.robot
        moves = (r.moves["body"], *(r.moves[s] for s in ARMS if s != side))
        kept = self._still.get(side)
        if kept is None or kept[0] != moves:
            kept = self._still[side] = (moves, np.array([pb.getAABB(r.body, link, physicsClientId=self.client)
                                                         for link in links]).reshape(-1, 2, 3))
        return kept[1]

    def _pair_index(self, side) -> tuple:
        """(arm `side`'s links, then its self-collision pairs' other links; (P, 2) each pair's rows in them)."""
        arm, pairs = self.arm_pairs[side]
        links = list(arm) + sorted({b for _, b in pairs} - set(arm))
        row = {link: k for k, link in enumerate(links)}
        return links, np.array([[row[a], row[b]] for a, b in pairs], dtype=np.intp).reshape(-1, 2)

    def _obstacles(self) -> tuple:
        """(names, bodies, lo (K, 3), hi (K, 3)): furniture and map bodies in checking order, boxed (once a map)."""
        if self._obstacle_table is None:
            pairs = [*self.furniture.items(), *((n, b) for n, bodies in self.map_bodies.items() for b in bodies)]
            boxes = np.array([self._aabb(body) for _, body in pairs]).reshape(-1, 2, 3)
            self._obstacle_table = ([n for n, _ in pairs], [b for _, b in pairs], boxes[:, 0], boxes[:, 1])
        return self._obstacle_table

    def _hand_links(self, side):
        r = self.robot
        return [r.links[f"{side}_{name}_link"] for name in ("wrist_flex", "wrist_roll", "gripper", "left_finger",
                                                             "right_finger", "tool")]

    def _aabb(self, body):
        """(lo (3,), hi (3,)) of a static body, cached."""
        if body not in self._aabbs:
            lo, hi = pb.getAABB(body, physicsClientId=self.client)
            self._aabbs[body] = (np.array(lo), np.array(hi))
        return self._aabbs[body]

    def free(self, side: str, q, ignore=(), margin: float | None = None) -> bool:
        return not self.collisions(side, q, ignore, margin)

    def segment_free(self, side: str, a, b, ignore=(), margin: float | None = None) -> bool:
        """True if every configuration on the straight joint path from `a` to
        `b`, checked every CHECK_STEP rad, is collision-free."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / CHECK_STEP)))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            if not self.free(side, a + s * (b - a), ignore, margin):
                return False
        return True

    # -- planning -------------------------------------------------------------------------------
    def plan(self, side: str, start, goal, *, ignore=(), max_iterations: int = RRT_ITERATIONS,
             margin: float | None = None) -> list | None:
        """Waypoints [(7,), ...] from `start` to `goal` avoiding collisions
        (within `margin`, default the planner's), or None. The straight joint
        path if it is free; otherwise RRT-Connect in joint space, bounded by
        `max_iterations` random samples (each grows one tree a step and the
        other towards it), its path shortened by SHORTCUT_TRIES random
        shortcuts. Counts, not time, bound it: the planner's seeded `rng`
        gives the same path on any machine. `start` itself is not checked
        (the robot is where it is); a colliding goal fails at once."""
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        if not self.free(side, goal, ignore, margin):
            return None
        if self.segment_free(side, start, goal, ignore, margin):
            return [start, goal]
        t0 = time.perf_counter()     # for the log only
        path, samples = self._rrt_connect(side, start, goal, ignore, max_iterations, margin)
        self.searches.append((samples, path is not None))
        seconds = time.perf_counter() - t0
        if seconds > SLOW_SEARCH:
            log.info("slow RRT-Connect search: %d samples in %.1f s (%s)", samples, seconds,
                     "found" if path is not None else "no path")
        return None if path is None else self._shortcut(side, path, ignore, margin)

    def _rrt_connect(self, side, start, goal, ignore, max_iterations, margin=None):
        """(path, samples drawn): a list of (7,) from `start` to `goal`, or None
        after `max_iterations` samples."""
        lo, hi = self.robot.lower[side], self.robot.upper[side]
        step = 0.25
        trees = [([start], [-1]), ([goal], [-1])]

        def extend(tree, target):
            nodes, parents = tree
            i = int(np.abs(np.asarray(nodes) - target).max(axis=1).argmin())   # nearest, in the max norm
            near = nodes[i]
            d = target - near
            dist = np.max(np.abs(d))
            new = target if dist <= step else near + d * (step / dist)
            if not self.segment_free(side, near, new, ignore, margin):
                return None
            nodes.append(new)
            parents.append(i)
            return len(nodes) - 1

        def trace(tree, i):
            nodes, parents = tree
            out = []
            while i != -1:
                out.append(nodes[i])
                i = parents[i]
            return out

        for it in range(max_iterations):
            sample = self.rng.uniform(lo, hi)
            a, b = trees[it % 2], trees[(it + 1) % 2]
            ia = extend(a, sample)
            if ia is None:
                continue
            # connect: grow the other tree towards the new node until it arrives or is blocked
            target = a[0][ia]
            while True:
                ib = extend(b, target)
                if ib is None:
                    break
                if np.max(np.abs(b[0][ib] - target)) < 1e-9:
                    pa, pb_ = trace(a, ia), trace(b, ib)
                    path = pa[::-1] + pb_[1:]
                    return (path if it % 2 == 0 else path[::-1]), it + 1
        return None, max_iterations

    def _shortcut(self, side, path, ignore, margin=None, tries: int = SHORTCUT_TRIES):
        path = list(path)
        for _ in range(tries):
            if len(path) <= 2:
                break
            i, j = sorted(self.rng.choice(len(path), size=2, replace=False))
            if j - i > 1 and self.segment_free(side, path[i], path[j], ignore, margin):
                path = path[:i + 1] + path[j:]
        return path
