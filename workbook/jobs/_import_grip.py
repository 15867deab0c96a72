"""Whether an imported object fits between the PR2's open fingers, measured on the shape it collides as.

The fingers meet what the physics simulates, not what is drawn: a mesh
with a box or cylinder collision is that box or cylinder to the gripper,
one with a hull collision its convex hull, a catalogue primitive itself.
An object fits when the narrowest horizontal width of that shape (the
least distance between two parallel vertical planes holding it, by
rotating calipers on its outline seen from above) is at most the open
gripper's `workbook.manipulation.GraspParams.max_opening`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from ..geometry import rpy_matrix
from ..manipulation import GraspParams
from ..sim import shape_vertices


@dataclass(frozen=True)
class GripperFit:
    """`width` (m): the narrowest horizontal width of the object's collision shape (`collides_as` says which);
    `opening` (m): the widest the open gripper takes; `fits`: width <= opening."""

    width: float
    opening: float
    collides_as: str

    @property
    def fits(self) -> bool:
        return self.width <= self.opening

    def says(self) -> str:
        """One line for the import report."""
        w, o = 100 * self.width, 100 * self.opening
        if self.fits:
            return f"fits the gripper: {w:.1f} cm at its narrowest ({self.collides_as}) <= {o:.1f} cm"
        return (f"too wide for the gripper: {w:.1f} cm > {o:.1f} cm at its narrowest ({self.collides_as}); "
                "it imports and stands, but no grasp of the PR2 takes it")

    def as_dict(self) -> dict:
        return {"fits": self.fits, "narrowest_m": round(self.width, 4), "opening_m": self.opening,
                "collides_as": self.collides_as, "says": self.says()}


def narrowest_width(xy: np.ndarray) -> float:
    """The least width (m) of the (N, 2) points' convex outline over every direction: the narrowest lies
    across one of the outline's edges, so the spread of the outline along each edge's normal, least of all."""
    xy = np.asarray(xy, float)
    hull = xy[ConvexHull(xy).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1, keepdims=True)
    projected = hull @ normals.T                        # (points, edges): each point along each edge's normal
    return float((projected.max(axis=0) - projected.min(axis=0)).min())


def _collision_points(spec) -> tuple:
    """((N, 3) points of the shape `spec` collides as, object frame; what that shape is)."""
    c = spec.collision
    if spec.shape != "mesh":
        return shape_vertices(spec), f"its {spec.shape}"
    if c.kind == "hull":
        return shape_vertices(spec), "its mesh's convex hull"
    if c.kind == "box":
        unit = np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5], indexing="ij")).reshape(3, -1).T
    else:
        angles = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
        rim = np.column_stack([np.cos(angles) / 2, np.sin(angles) / 2])
        unit = np.vstack([np.column_stack([rim, np.full(64, -0.5)]), np.column_stack([rim, np.full(64, 0.5)])])
    local = (unit * np.asarray(c.size)) @ rpy_matrix(*c.pose[3:]).T + np.asarray(c.pose[:3])
    return local @ rpy_matrix(0.0, 0.0, spec.yaw).T, f"its {c.kind} collision"


def gripper_fit(spec, params: GraspParams = GraspParams()) -> GripperFit:
    """Whether the catalogue object `spec` fits the open gripper (`params.max_opening`), see the module docstring."""
    points, what = _collision_points(spec)
    return GripperFit(narrowest_width(points[:, :2]), params.max_opening, what)
