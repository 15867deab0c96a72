"""Collision shapes of mesh objects in PyBullet, as the catalogue's
`collision` field chooses them (see `workbook.world.CollisionSpec`).

A moving body in PyBullet collides as the convex hull of its OBJ ('hull');
a scan's rough underside makes that hull rock and tip. A 'box' or 'cylinder'
of the object's own size, as Gazebo models give in their SDF, stands.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from ..world import ObjectSpec
from ..geometry import footprint, rpy_matrix
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)


def mesh_collision(client: int, spec: ObjectSpec, frame_pos, frame_quat) -> int:
    """The PyBullet collision shape id of mesh entry `spec` in `client`.

    `frame_pos` (3,) metres and `frame_quat` (x, y, z, w) place the mesh in
    the body's frame (the object's origin, the footprint centre), with the
    object's yaw folded in; the hull uses them. A box or cylinder sits at its
    `collision.pose` (object frame, before yaw), turned by the object's yaw.
    """
    collision = spec.collision
    if collision.kind == "hull":
        return pb.createCollisionShape(pb.GEOM_MESH, fileName=str(spec.mesh), meshScale=list(spec.scale),
                                       collisionFramePosition=list(frame_pos),
                                       collisionFrameOrientation=list(frame_quat), physicsClientId=client)
    R_yaw = rpy_matrix(0.0, 0.0, spec.yaw)
    position = R_yaw @ np.asarray(collision.pose[:3])
    quat = Rotation.from_matrix(R_yaw @ rpy_matrix(*collision.pose[3:])).as_quat()
    size = np.asarray(collision.size)
    if collision.kind == "box":
        return pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(size / 2), collisionFramePosition=list(position),
                                       collisionFrameOrientation=list(quat), physicsClientId=client)
    return pb.createCollisionShape(pb.GEOM_CYLINDER, radius=float(size[0] / 2), height=float(size[2]),
                                   collisionFramePosition=list(position), collisionFrameOrientation=list(quat),
                                   physicsClientId=client)


@lru_cache(maxsize=256)
def shape_vertices(spec: ObjectSpec) -> np.ndarray:
    """(N, 3) points of `spec`'s shape in the object's frame (metres; origin
    the footprint centre on the surface, z up, the shape's `yaw` applied), for
    `workbook.geometry.footprint`: a mesh's own vertices (scaled, turned by
    `rpy`, offset as the catalogue places it), a box's 8 corners, 64 points
    around each rim of a cylinder, 256 points over a sphere. Read once per spec; read-only."""
    R_yaw = rpy_matrix(0.0, 0.0, spec.yaw)
    if spec.shape == "mesh":
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            mesh = o3d.io.read_triangle_mesh(str(spec.mesh))
        local = (np.asarray(mesh.vertices) * np.asarray(spec.scale)) @ rpy_matrix(*spec.rpy).T + spec.mesh_offset
    elif spec.shape == "box":
        corners = np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [0.0, 1.0], indexing="ij")).reshape(3, -1).T
        local = corners * np.asarray(spec.size)
    elif spec.shape == "sphere":
        k = np.arange(256) + 0.5                                   # a Fibonacci lattice: 256 points spread evenly
        z, angle = 1.0 - 2.0 * k / 256, np.pi * (1.0 + 5 ** 0.5) * k
        unit = np.column_stack([np.sqrt(1.0 - z ** 2) * np.cos(angle), np.sqrt(1.0 - z ** 2) * np.sin(angle), z])
        local = unit * spec.size[0] / 2 + [0.0, 0.0, spec.size[0] / 2]
    else:
        angles = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
        rim = np.column_stack([np.cos(angles), np.sin(angles)]) * spec.size[0] / 2
        local = np.vstack([np.column_stack([rim, np.zeros(64)]), np.column_stack([rim, np.full(64, spec.height)])])
    points = local @ R_yaw.T
    points.setflags(write=False)
    return points


def fitted_box(spec: ObjectSpec) -> dict:
    """A catalogue `collision` value for `spec`: the box fitted to its shape
    as it stands (the smallest-area rectangle around its vertices seen from
    above, `workbook.geometry`, from its lowest to its highest point), in
    the object's frame before `yaw`: {"box": {"size": [x, y, z] metres,
    "pose": [x, y, z, roll, pitch, yaw]}}, the box's centre and its turn."""
    points = shape_vertices(spec) @ rpy_matrix(0.0, 0.0, spec.yaw)    # undo the yaw shape_vertices applies
    fit = footprint(points)
    turn = float(np.arctan2(fit.length_axis[1], fit.length_axis[0]))
    turn = (turn + np.pi / 2) % np.pi - np.pi / 2                      # a box turned by pi is the same box
    centre = [*fit.centre[:2], fit.centre[2] + fit.height / 2]
    return {"box": {"size": [round(v, 6) for v in (fit.length, fit.width, fit.height)],
                    "pose": [round(float(v), 6) for v in (*centre, 0.0, 0.0, turn)]}}
