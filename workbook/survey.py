"""Looking around: turn the PR2 on its base, fuse the views into one map, and
find the objects on every table.

    views = look_around(scene)                  # turn left, right, back to centre
    fused = fuse([v.cloud for v in views])      # one cloud, world frame, voxel-merged
    found = perceive_tables(fused, scene.world, views)

The clouds are already in the world frame (each camera pose follows the base
joint), so fusing is concatenation followed by a voxel grid: where two views
see the same surface, their points fall into the same voxels and merge, so
each object appears once. Each table is then perceived on its own, with the
pass-through box over its top (tables have different heights), and each
cluster keeps the position of the camera that saw it best, for orienting its
normals.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from .cloud import Cloud
from .errors import WorkbookError
from .features import FeatureConfig
from .perception import PerceptionParams, perceive

LOOK_YAWS = (np.pi / 2, -np.pi / 2, 0.0)   # left, right, back to centre (rad)
ABOVE_TABLE = 0.45                          # metres above a table top that its pass-through keeps


@dataclass
class View:
    """One look: the base `yaw` (rad) it was taken at, the frame and its cloud."""

    yaw: float
    frame: object
    cloud: Cloud

    @property
    def camera_position(self) -> np.ndarray:
        return self.frame.world_from_camera[:3, 3]

    @property
    def forward(self) -> np.ndarray:
        return self.frame.world_from_camera[:3, 2]


@dataclass
class TableFind:
    """The objects found on the tables: `clusters` (list of Cloud),
    `centroids` (K, 3) metres, `tables` (K,) the name of the table each
    stands on, `results` table name -> PerceptionResult."""

    clusters: list = field(default_factory=list)
    centroids: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tables: list = field(default_factory=list)
    results: dict = field(default_factory=dict)


def turn_base(scene, yaw: float, *, tolerance: float = 0.002, max_seconds: float = 6.0) -> float:
    """Turn the robot's base joint to `yaw` (rad) under position control while
    the physics steps, within the joint's velocity limit; returns the yaw
    reached (rad). Bounded by `max_seconds` of simulated time: a count of
    physics steps (max_seconds / TIME_STEP), never the wall clock."""
    from .robot_model import BASE_JOINT
    from .scene import TIME_STEP
    robot = scene.robot
    joint = robot.joints[BASE_JOINT]
    limit = pb.getJointInfo(robot.body, joint, physicsClientId=scene.client)[11]
    pb.setJointMotorControl2(robot.body, joint, pb.POSITION_CONTROL, targetPosition=float(yaw), force=500.0,
                             maxVelocity=limit, positionGain=0.3, physicsClientId=scene.client)
    for _ in range(int(max_seconds / TIME_STEP) // 8):
        scene.step_n(8)
        q, v = pb.getJointState(robot.body, joint, physicsClientId=scene.client)[:2]
        if abs(q - yaw) < tolerance and abs(v) < 0.01:
            break
    return robot.base_yaw()


def look_around(scene, yaws=LOOK_YAWS, seed: int = 0) -> list:
    """Turn the base to each of `yaws` in turn and take a frame there; returns
    one View per yaw (noise seeds seed, seed + 1, ...)."""
    from .camera import Camera, frame_to_cloud
    if scene.robot is None:
        raise WorkbookError("looking around needs the robot: build the scene with robot=True")
    views = []
    for i, yaw in enumerate(yaws):
        reached = turn_base(scene, yaw)
        frame = Camera.from_scene(scene, base_yaw=reached).render(seed=seed + i)
        views.append(View(reached, frame, frame_to_cloud(frame)))
    return views


def fuse(clouds, leaf: float = 0.005, features: FeatureConfig | None = None) -> Cloud:
    """One cloud from several (all in the world frame): their points together,
    merged by a voxel grid of `leaf` metres (see filters.voxel_grid). The
    fused map is no longer organised, so each camera cloud gets its grid
    normals first (organised.grid_normals, as `features` asks for them), and
    each voxel keeps its first point's, as in perception."""
    from .filters import voxel_grid
    from .organised import grid_normals, is_organised
    features = features or FeatureConfig()
    clouds = [c for c in clouds if len(c)]
    if not clouds:
        raise WorkbookError("no points to fuse")
    names = clouds[0].names
    if any(c.names != names for c in clouds):
        raise WorkbookError("the clouds come from different scenes (their object names differ)")
    normals = None
    if features.normal_method == "grid" and all(
            c.normals is not None or (is_organised(c) and c.viewpoint is not None) for c in clouds):
        normals = np.concatenate([c.normals if c.normals is not None else
                                  grid_normals(c, features.normal_step, features.normal_radius) for c in clouds])
    merged = Cloud(np.concatenate([c.points for c in clouds]), np.concatenate([c.colors for c in clouds]),
                   np.concatenate([c.labels for c in clouds]), np.concatenate([c.pixels for c in clouds]),
                   list(names), None, np.concatenate([c.weights for c in clouds]), None, normals)
    return voxel_grid(merged, leaf)


def table_params(table, params: PerceptionParams | None = None) -> PerceptionParams:
    """`params` with the pass-through box over `table`'s top: its footprint
    (turned by its yaw), from 1 cm below the top to ABOVE_TABLE above it."""
    params = params or PerceptionParams()
    c, s = np.cos(table.yaw), np.sin(table.yaw)
    hx, hy = table.size[0] / 2, table.size[1] / 2
    ex, ey = abs(c) * hx + abs(s) * hy, abs(s) * hx + abs(c) * hy
    x, y = table.centre
    return params.with_(pass_x=(x - ex, x + ex), pass_y=(y - ey, y + ey),
                        pass_z=(table.height - 0.01, table.height + ABOVE_TABLE))


def object_tables(world) -> dict:
    """The world's tables that carry objects rather than the drop boxes."""
    return {name: t for name, t in world.tables.items()
            if not any(t.contains_xy(b.position[:2]) for b in world.boxes)}


def perceive_tables(cloud: Cloud, world, views=(), params: PerceptionParams | None = None) -> TableFind:
    """Perceive each object-carrying table of `world` in `cloud` (a fused map)
    with its own pass-through box. Each cluster gets as viewpoint the camera
    of `views` that looked most squarely at it."""
    found, centroids = TableFind(), []
    for name, table in object_tables(world).items():
        result = perceive(cloud, table_params(table, params))
        found.results[name] = result
        for cluster, centroid in zip(result.clusters, result.centroids):
            if views:
                def facing(v):
                    d = centroid - v.camera_position
                    return float(np.dot(d / np.linalg.norm(d), v.forward))
                cluster.viewpoint = max(views, key=facing).camera_position
            found.clusters.append(cluster)
            found.tables.append(name)
            centroids.append(centroid)
    if centroids:
        found.centroids = np.stack(centroids)
    return found
