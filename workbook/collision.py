"""Collision shapes of mesh objects in PyBullet, as the catalogue's
`collision` field chooses them (see `workbook.catalogue.CollisionSpec`).

A moving body in PyBullet collides as the convex hull of its OBJ ('hull');
a scan's rough underside makes that hull rock and tip. A 'box' or 'cylinder'
of the object's own size, as Gazebo models give in their SDF, stands.
"""
from __future__ import annotations

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from .catalogue import ObjectSpec
from .transforms import rpy_matrix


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
