"""The tabletop in PyBullet: floor, tables, drop boxes, the PR2 (see
`workbook.sim`) and the catalogue objects at their poses, settled by physics.

    with build_scene(3) as scene:          # DIRECT (no window) by default
        frame = Camera.from_scene(scene).render()   # workbook.sim

Object origins are the centre of each object's footprint (see
`workbook.world`); `Scene.object_pose(name)` gives that origin, not the
centre of mass PyBullet reports (`ObjectSpec.com` in the object's frame).
"""
from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from ..world import Catalogue, ObjectSpec, load_catalogue, camera_texture, primitive_assets, World, load_world
from ._collision import mesh_collision
from ..base import WorkbookError
from ._robot import Robot
from ..geometry import rpy_matrix

TIME_STEP = 1.0 / 240.0
SETTLE_SECONDS = 1.0
TABLE_COLOUR = (0.62, 0.47, 0.33, 1.0)
FLOOR_COLOUR = (0.55, 0.55, 0.57, 1.0)
TABLE_TOP_THICKNESS = 0.04
LEG_SIZE = 0.05
# Still, for Scene.step_until_still: under STILL_SPEED m/s and STILL_SPIN rad/s for STILL_STEPS steps in a row.
STILL_SPEED, STILL_SPIN, STILL_STEPS = 0.005, 0.05, 4


@dataclass
class Scene:
    """A built world in one PyBullet client.

    `bodies` maps each object name to its body id; `labels` lists the object
    names in the order of their ground-truth label (0, 1, ...); `static`
    maps furniture names ('floor', 'table:main', 'box:left', 'robot') to body
    ids. Close it (or use it as a context manager) to free the client.
    """

    client: int
    world: World
    catalogue: Catalogue
    specs: dict
    bodies: dict
    static: dict
    labels: list = field(default_factory=list)
    robot: Robot | None = None   # the PR2, or None if built without it
    hooks: list = field(default_factory=list)   # called after every physics step (e.g. a recorder)
    owns_client: bool = True   # False: built in a client lent to build_scene, which close() leaves connected

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self.owns_client and self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def adopt(self, bodies: dict, specs: dict):
        """Take `bodies` (name -> body id, made in this client) as the scene's
        objects, with their catalogue `specs`, in this label order."""
        self.bodies = dict(bodies)
        self.specs = {name: specs[name] for name in bodies}
        self.labels = list(bodies)

    def label_lookup(self) -> np.ndarray:
        """(max body id + 2,) int32: body id -> label index, -1 for furniture.
        Index with `seg + 1` so that PyBullet's -1 (nothing) maps to -1."""
        n = max(list(self.bodies.values()) + list(self.static.values())) + 2
        table = np.full(n, -1, dtype=np.int32)
        for i, name in enumerate(self.labels):
            table[self.bodies[name] + 1] = i
        return table

    def object_pose(self, name: str):
        """(position (3,), quaternion (x, y, z, w)) of the object's origin, world frame."""
        spec = self.specs[name]
        com, quat = pb.getBasePositionAndOrientation(self.bodies[name], physicsClientId=self.client)
        R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
        origin = np.array(com) - R @ spec.com
        return origin, np.array(quat)

    def object_positions(self) -> dict:
        """name -> (3,) origin position in metres, for every object."""
        return {name: self.object_pose(name)[0] for name in self.labels}

    def step(self, seconds: float):
        self.step_n(int(round(seconds / TIME_STEP)))

    def step_n(self, steps: int):
        """Advance the physics by `steps` time steps of TIME_STEP seconds,
        calling each of `hooks` after each step."""
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=self.client)
            for hook in self.hooks:
                hook()

    def step_until_still(self, seconds: float, bodies) -> int:
        """Advance the physics (as `step`) until each of `bodies` (ids) has
        been still for STILL_STEPS steps in a row (its speed and spin under
        STILL_SPEED and STILL_SPIN), or for `seconds` at most: a count of
        steps, never the clock. Returns the number of steps taken."""
        limit, still = int(round(seconds / TIME_STEP)), 0
        for taken in range(1, limit + 1):
            self.step_n(1)
            velocities = [pb.getBaseVelocity(b, physicsClientId=self.client) for b in bodies]
            moving = any(math.hypot(*v) >= STILL_SPEED or math.hypot(*w) >= STILL_SPIN for v, w in velocities)
            still = 0 if moving else still + 1
            if still >= STILL_STEPS:
                return taken
        return limit


_SPARE = threading.local()   # .client, .pid: this thread's spare client (a forked child connects its own)


def spare_client() -> int:
    """This thread's spare DIRECT client (one per thread, so that two tasks
    a Dask worker runs in two threads never share one), connected on first
    use, for `build_scene(client=...)` to build in again and again (the
    capture's chunks: emptying it costs a millisecond, connecting and
    disconnecting a new one about 25)."""
    client = getattr(_SPARE, "client", None)
    if client is None or _SPARE.pid != os.getpid() or not pb.isConnected(client):
        client = pb.connect(pb.DIRECT)
        if client < 0:
            raise WorkbookError("PyBullet could not connect")
        _SPARE.client, _SPARE.pid = client, os.getpid()
    return client


def close_spare_client() -> None:
    """Disconnect this thread's spare client, if it has one."""
    client = getattr(_SPARE, "client", None)
    if client is not None and _SPARE.pid == os.getpid() and pb.isConnected(client):
        pb.disconnect(client)
    _SPARE.client = None


def _quat(roll=0.0, pitch=0.0, yaw=0.0):
    return pb.getQuaternionFromEuler([roll, pitch, yaw])


def _box(client, half, colour, position=(0, 0, 0)):
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, collisionFramePosition=position,
                                  physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=colour,
                               visualFramePosition=position, physicsClientId=client)
    return col, vis


def _static_compound(client, parts, base_position, yaw=0.0, colour=TABLE_COLOUR, visible=True):
    """One static body made of boxes: `parts` is a list of (half extents, centre);
    not `visible`: its colour fully transparent, which the renderer skips (a body
    with no visual shape at all would be drawn from its collision shapes)."""
    halves = [list(h) for h, _ in parts]
    centres = [list(c) for _, c in parts]
    n = len(parts)
    col = pb.createCollisionShapeArray([pb.GEOM_BOX] * n, halfExtents=halves,
                                       collisionFramePositions=centres, physicsClientId=client)
    rgba = list(colour) if visible else [*colour[:3], 0.0]
    vis = pb.createVisualShapeArray([pb.GEOM_BOX] * n, halfExtents=halves, visualFramePositions=centres,
                                    rgbaColors=[rgba] * n, physicsClientId=client)
    return pb.createMultiBody(0, col, vis, basePosition=base_position, baseOrientation=_quat(yaw=yaw),
                              physicsClientId=client)


def table_body(client, table, visible: bool = True) -> int:
    """A static body for a `worlds.Table` (its top and four legs) in `client`;
    returns its id. Not `visible`: it collides but is never rendered."""
    sx, sy = table.size
    h, t = table.height, TABLE_TOP_THICKNESS
    parts = [((sx / 2, sy / 2, t / 2), (0, 0, h - t / 2))]
    leg_half = (LEG_SIZE / 2, LEG_SIZE / 2, (h - t) / 2)
    for dx in (-1, 1):
        for dy in (-1, 1):
            parts.append((leg_half, (dx * (sx / 2 - LEG_SIZE), dy * (sy / 2 - LEG_SIZE), (h - t) / 2)))
    return _static_compound(client, parts, (*table.centre, 0.0), table.yaw, visible=visible)


def drop_box_panels(box) -> dict:
    """The five panels of an open drop box: name -> (size (3,), centre (3,)),
    metres, the centre relative to the middle of the box's floor."""
    sx, sy, sz = box.size
    w = box.wall
    return {"bottom": ((sx, sy, w), (0, 0, w / 2)),
            "front": ((w, sy, sz), (sx / 2 - w / 2, 0, sz / 2)),
            "back": ((w, sy, sz), (-sx / 2 + w / 2, 0, sz / 2)),
            "left": ((sx, w, sz), (0, sy / 2 - w / 2, sz / 2)),
            "right": ((sx, w, sz), (0, -sy / 2 + w / 2, sz / 2))}


def drop_box_body(client, box) -> int:
    """A static body for an open `worlds.DropBox` (see `drop_box_panels`) in `client`; returns its id."""
    parts = [(tuple(v / 2 for v in size), centre) for size, centre in drop_box_panels(box).values()]
    x, y, z = box.position
    return _static_compound(client, parts, (x, y, z - box.size[2]), colour=(*box.colour, 1.0))


def aabb_corners(scene, body) -> np.ndarray:
    """(8, 3) corners of a body's axis-aligned bounding box, metres, world frame."""
    lo, hi = pb.getAABB(body, physicsClientId=scene.client)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def object_shapes(client, spec: ObjectSpec):
    """(collision shape, visual shape, texture or None) of a catalogue object
    in `client`. Shapes can be reused for many bodies (the capture does)."""
    h = spec.height
    shape_quat = _quat(yaw=spec.yaw)
    if spec.shape == "mesh":
        R_yaw = rpy_matrix(0, 0, spec.yaw)
        # PyBullet applies meshScale, then the frame; fold our rpy and yaw into it.
        frame_quat = Rotation.from_matrix(R_yaw @ rpy_matrix(*spec.rpy)).as_quat()
        frame_pos = R_yaw @ np.array(spec.mesh_offset)
        col = mesh_collision(client, spec, frame_pos, frame_quat)   # hull, box or cylinder
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(spec.mesh), meshScale=list(spec.scale),
                                   visualFramePosition=frame_pos, visualFrameOrientation=frame_quat,
                                   physicsClientId=client)
        image = spec.texture_image
    else:
        mesh_path, image = primitive_assets(spec)
        if spec.shape == "box":
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[s / 2 for s in spec.size],
                                          collisionFramePosition=[0, 0, h / 2],
                                          collisionFrameOrientation=shape_quat, physicsClientId=client)
        elif spec.shape == "sphere":
            col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=spec.size[0] / 2, collisionFramePosition=[0, 0, h / 2],
                                          physicsClientId=client)
        else:
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=spec.size[0] / 2, height=h,
                                          collisionFramePosition=[0, 0, h / 2],
                                          collisionFrameOrientation=shape_quat, physicsClientId=client)
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=str(mesh_path), meshScale=[1, 1, 1],
                                   visualFramePosition=[0, 0, h / 2], visualFrameOrientation=shape_quat,
                                   physicsClientId=client)
    if col < 0 or vis < 0:
        raise WorkbookError(f"PyBullet could not load the shape of {spec.name!r}", field=spec.name)
    texture = pb.loadTexture(str(camera_texture(image)), physicsClientId=client) if image is not None else None
    return col, vis, texture


def object_body(client, spec: ObjectSpec, placement, shapes=None):
    """A body for `spec` at `placement`'s pose (origin = footprint centre)."""
    x, y, z, yaw, roll, pitch = placement.pose
    col, vis, texture = shapes or object_shapes(client, spec)
    body = pb.createMultiBody(spec.mass, col, vis, basePosition=[x, y, z],
                              baseOrientation=_quat(roll, pitch, yaw),
                              baseInertialFramePosition=list(spec.com), physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=spec.friction, spinningFriction=0.001,
                      rollingFriction=0.0001, physicsClientId=client)
    if texture is not None:
        pb.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1], physicsClientId=client)
    return body


def build_scene(world=3, catalogue=None, *, gui: bool = False, settle: float = SETTLE_SECONDS,
                include_distractors: bool = True, robot: bool = True, floor: bool = True,
                tables_visible: bool = True, client: int | None = None) -> Scene:
    """Build a world in a new PyBullet client (or in `client`) and let it settle.

    `world` is 1, 2, 3, 'challenge', a path to a world YAML file, or a loaded
    `World`; `catalogue` a path or a loaded `Catalogue` (default: built-in).
    `gui=True` opens PyBullet's window (needs a display). `settle` is the
    simulated time in seconds the objects get to come to rest. `robot=False`
    leaves the PR2 out (the training capture does: its arms are out of view);
    `floor=False` the floor (the capture again: no point of it is kept, and
    the renderer would fill every pixel around the table with it);
    `tables_visible=False` tables that collide but are never drawn (the
    capture again: the pipeline takes away every point of the table).
    `client`: a connected DIRECT client to build in instead (spare_client),
    emptied first (`pb.resetSimulation`: no bodies, shapes or constraints
    are left; gravity and the time step are set again here, as in a new
    client; engine settings made by other code, and the numbering of
    textures, carry over); the scene's `close` leaves it connected.
    """
    if not isinstance(world, World):
        world = load_world(world)
    if not isinstance(catalogue, Catalogue):
        catalogue = load_catalogue(catalogue)
    distractors = load_catalogue(world.distractors) if world.distractors else None
    world.check_names(catalogue, distractors)
    owned = client is None
    if gui and not owned:
        raise WorkbookError("a GUI needs a new client of its own: leave client out", field="client")
    if owned:
        client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if client < 0:
            raise WorkbookError("PyBullet could not connect" + (" a GUI (is there a display?)" if gui else ""))
    else:
        pb.resetSimulation(physicsClientId=client)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setTimeStep(TIME_STEP, physicsClientId=client)
        static = {}
        if floor:
            floor_col = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
            floor_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[6, 6, 0.001], rgbaColor=FLOOR_COLOUR,
                                             visualFramePosition=[0, 0, -0.001], physicsClientId=client)
            static["floor"] = pb.createMultiBody(0, floor_col, floor_vis, physicsClientId=client)
        for name, table in world.tables.items():
            static[f"table:{name}"] = table_body(client, table, visible=tables_visible)
        for box in world.boxes:
            static[f"box:{box.name}"] = drop_box_body(client, box)
        robot_model = None
        if robot:
            robot_model = Robot.load(client, torso=world.robot.torso_lift)
            static["robot"] = robot_model.body
        specs, bodies = {}, {}
        for placement in world.objects:
            if placement.distractor and not include_distractors:
                continue
            spec = (distractors if placement.distractor else catalogue)[placement.object]
            specs[placement.name] = spec
            bodies[placement.name] = object_body(client, spec, placement)
        scene = Scene(client=client, world=world, catalogue=catalogue, specs=specs, bodies=bodies,
                      static=static, labels=list(bodies), robot=robot_model, owns_client=owned)
        scene.step(settle)
        return scene
    except BaseException:
        if owned:
            pb.disconnect(client)
        raise
