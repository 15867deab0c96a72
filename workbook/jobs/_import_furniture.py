"""Tables and open containers recognised from a static model's mesh, as `_gazebo_folder` recognises them from
SDF boxes: a saved Gazebo world often draws and collides its furniture with one mesh each.

Both read the mesh's horizontal faces (a face whose normal is within FLAT of vertical), in the model frame:
a table's top is the highest level of them, at least FLAT_TOP_AREA large; an open container has a floor
(horizontal faces low down covering most of its footprint), a thin rim at its top reaching all four sides
of its outline, and is large enough to drop an object into (MIN_OPENING across, MIN_DEPTH deep).
"""
from __future__ import annotations

import numpy as np

FLAT = 0.99            # |normal z| above which a face is horizontal
LEVEL = 0.005          # metres: horizontal faces within this of one height are one level
FLAT_TOP_AREA = 0.04   # m^2: a table's top is at least this large seen from above (its SDF box or cylinder, or its mesh)
MIN_OPENING = 0.1      # metres: a container at least this wide each way
MIN_DEPTH = 0.05       # metres: and this deep
RIM_SHARE = 0.3        # an open top: its rim covers at most this share of the footprint
FLOOR_SHARE = 0.5      # the floor covers at least this share of the footprint


def _horizontal_faces(mesh, T: np.ndarray) -> tuple:
    """((F, 3, 3) corners, (F,) areas m^2, (F,) mean heights m) of the mesh's horizontal faces, `T` (4, 4)
    taking the mesh's frame to the model's."""
    vertices = mesh.vertices @ T[:3, :3].T + T[:3, 3]
    corners = vertices[mesh.faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    flat = norm > 0
    flat[flat] = np.abs(cross[flat, 2]) / norm[flat] > FLAT
    return corners[flat], norm[flat] / 2, corners[flat][:, :, 2].mean(axis=1)


def mesh_table_top(mesh, T: np.ndarray):
    """(top height m, (x, y) size m, (x, y) centre m) in the model frame of the mesh's highest horizontal
    level, if it is at least FLAT_TOP_AREA large; None otherwise."""
    corners, area, z = _horizontal_faces(mesh, T)
    if not len(z):
        return None
    top = z >= z.max() - LEVEL
    if area[top].sum() < FLAT_TOP_AREA:
        return None
    xy = corners[top][:, :, :2].reshape(-1, 2)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return float(z.max()), tuple(float(v) for v in hi - lo), tuple(float(v) for v in (lo + hi) / 2)


def mesh_open_container(mesh, T: np.ndarray):
    """((x, y) centre, top height, (3,) size) in the model frame of a mesh that is an open box, as the module
    docstring says; None otherwise."""
    vertices = mesh.vertices @ T[:3, :3].T + T[:3, 3]
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    size = hi - lo
    if min(size[:2]) < MIN_OPENING or size[2] < MIN_DEPTH:
        return None
    footprint = float(size[0] * size[1])
    corners, area, z = _horizontal_faces(mesh, T)
    floor = area[z < lo[2] + 0.3 * size[2]].sum() >= FLOOR_SHARE * footprint
    rim = z >= hi[2] - LEVEL
    if not floor or not rim.any() or area[rim].sum() > RIM_SHARE * footprint:
        return None
    xy = corners[rim][:, :, :2].reshape(-1, 2)
    if np.any(xy.min(axis=0) > lo[:2] + 0.02) or np.any(xy.max(axis=0) < hi[:2] - 0.02):
        return None   # the rim does not run round the whole outline: not walls all round
    return tuple(float(v) for v in (lo[:2] + hi[:2]) / 2), float(hi[2]), tuple(float(v) for v in size)
