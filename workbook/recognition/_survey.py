"""Looking around: turn the PR2 on its base, fuse the views into one map, and
find the objects on every table.

    views = look_around(scene)                  # turn left, right, back to centre
    fused = fuse([v.cloud for v in views])      # one cloud, world frame, voxel-merged
    found = perceive_tables(fused, scene.world, views)   # a PerceptionResult

The clouds are already in the world frame (each camera pose follows the base
joint), so fusing is concatenation followed by a voxel grid: where two views
see the same surface, their points fall into the same voxels and merge, so
each object appears once. Each table is then perceived on its own, with the
pass-through box over its top (tables have different heights), and each
cluster gets the position of the camera that saw it best as its viewpoint,
for turning its normals into the view frame (a new cloud: the views and the
fused map are left as they are).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pybullet as pb

from ..sim import Camera, frame_to_cloud, TIME_STEP
from ..geometry import Cloud
from ..base import WorkbookError
from ..perception import (FeatureConfig, voxel_grid, grid_normals, is_organised, PerceptionParams, PerceptionResult,
    perceive)
from ..world import BASE_JOINT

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


def turn_base(scene, yaw: float, *, tolerance: float = 0.002, max_seconds: float = 6.0) -> float:
    """Turn the robot's base joint to `yaw` (rad) under position control while
    the physics steps, within the joint's velocity limit; returns the yaw
    reached (rad). Bounded by `max_seconds` of simulated time: a count of
    physics steps (max_seconds / TIME_STEP), never the wall clock."""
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


def best_view(views, centre) -> "View":
    """The view of `views` whose camera looked most squarely at `centre` (3,) metres, world frame."""
    def facing(view):
        d = centre - view.camera_position
        return float(np.dot(d / np.linalg.norm(d), view.forward))
    return max(views, key=facing)


def perceive_tables(cloud: Cloud, world, views=(), params: PerceptionParams | None = None) -> PerceptionResult:
    """Perceive each object-carrying table of `world` in `cloud` (a fused map)
    with its own pass-through box (table_params). Returns one
    PerceptionResult of all the tables' clusters, table by table: `tables`
    names each cluster's table and `per_table` holds each table's own
    result. Each cluster is a new Cloud whose viewpoint is the camera of
    `views` that looked most squarely at it (without views, the cluster as
    perceived)."""
    per_table = {name: perceive(cloud, table_params(table, params)) for name, table in object_tables(world).items()}
    clusters, tables, centres = [], [], []
    for name, result in per_table.items():
        for cluster, centre in zip(result.clusters, result.centroids):
            clusters.append(replace(cluster, viewpoint=best_view(views, centre).camera_position) if views else cluster)
            tables.append(name)
            centres.append(centre)
    return PerceptionResult(clusters, np.stack(centres) if centres else np.zeros((0, 3)), tables,
                            params=params, per_table=per_table)
