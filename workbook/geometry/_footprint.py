"""An object's footprint from its own shape: the narrowest and longest
horizontal extents of its points as it stands, and its height.

A grasp closes across the narrow side; an axis-aligned box of a turned
object is wider than the object (a 0.06 m wide box turned by 45 degrees
spans 0.11 m in x). `footprint` takes the smallest-area rectangle around the
points' horizontal convex hull, one of whose sides lies along a hull edge
(the rotating-calipers result), so it does not depend on the object's yaw.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError


@dataclass(frozen=True)
class Footprint:
    """`width` <= `length` (metres): the sides of the smallest rectangle
    around the object seen from above; `height` (m) its vertical extent;
    `width_axis`, `length_axis` (3,) horizontal unit vectors along those
    sides (world frame); `centre` (3,) the rectangle's centre at the
    object's lowest point."""

    width: float
    length: float
    height: float
    width_axis: np.ndarray
    length_axis: np.ndarray
    centre: np.ndarray


def footprint(vertices, rotation=None, position=None) -> Footprint:
    """The footprint of an object whose shape is `vertices` (N, 3), metres,
    in its own frame, turned by `rotation` (3, 3; default identity) and moved
    by `position` (3,; default zero) into the world frame."""
    points = np.asarray(vertices, float) @ (np.eye(3) if rotation is None else np.asarray(rotation, float)).T
    if position is not None:
        points = points + np.asarray(position, float)
    xy = points[:, :2]
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):   # fewer than 3 points, or all on a line
        hull = xy
    edges = np.roll(hull, -1, axis=0) - hull
    lengths = np.linalg.norm(edges, axis=1)
    keep = lengths > 1e-12
    directions = edges[keep] / lengths[keep, None] if keep.any() else np.array([[1.0, 0.0]])
    normals = directions @ np.array([[0.0, 1.0], [-1.0, 0.0]])          # each direction turned by +90 degrees
    along = hull @ directions.T                                          # (H, E) projections
    across = hull @ normals.T
    spans_a = along.max(axis=0) - along.min(axis=0)
    spans_b = across.max(axis=0) - across.min(axis=0)
    k = int(np.argmin(spans_a * spans_b))
    a, b = float(spans_a[k]), float(spans_b[k])
    centre_2d = directions[k] * (along[:, k].max() + along[:, k].min()) / 2 \
        + normals[k] * (across[:, k].max() + across[:, k].min()) / 2
    axis_a, axis_b = np.array([*directions[k], 0.0]), np.array([*normals[k], 0.0])
    (width, width_axis), (length, length_axis) = sorted([(a, axis_a), (b, axis_b)], key=lambda t: t[0])
    return Footprint(width=width, length=length, height=float(np.ptp(points[:, 2])), width_axis=width_axis,
                     length_axis=length_axis, centre=np.array([*centre_2d, points[:, 2].min()]))
