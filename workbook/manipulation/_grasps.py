"""Grasp geometry: pure functions of an object's cluster, never of the ground truth.

    box = object_box(cluster.points)                    # upright bounding box, world frame
    grasps = grasp_candidates(box, table_z, shoulder)   # best first: from above, then from the side
    more = clutter_candidates(box, table_z, shoulder)   # among neighbours: other turns, heights, sides
    free = [g for g in grasps + more if grasp_clear(g, neighbour_points, opening, pre_grasp)]

`GraspParams` holds the few lengths that shape the grasps (metres).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..base import WorkbookError
from ..world import FINGER_PAD, PALM_BOX, TOOL_OFFSET


def check_at_least(params, name: str, low: float, expected: str):
    """Refuse `params.name` unless it is a real number (not a bool, not NaN) >= `low`: a WorkbookError naming it."""
    value = getattr(params, name)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not value >= low:
        raise WorkbookError(f"expected {expected}, got {value!r}", field=name)


@dataclass(frozen=True)
class GraspParams:
    """The grasps' geometry, validated when made.

    depth: metres below the object's top where the pads' centre closes (top grasps).
    finger_clearance: metres the pads' centre stays above the table (from above,
        their lower edge then clears it by 1 cm).
    max_opening: metres: the widest object the open gripper takes (pads 0.1 apart).
    preshape: metres the hand opens wider than the object before a grasp.
    off_centre: share (0..1) of the way from the middle to where the pads reach
        the object's end at which the off-centre top grasps close.
    pad_half_length: metres kept between an off-middle grasp point and the object's end.
    top_slice: metres below a cluster's top whose points measure its footprint.
    yaw_step: degrees between the closing directions tried from above in clutter
        (`clutter_candidates`), each kept if the footprint's span across it fits.
    extra_depths: metres below the top of the further heights tried from above in clutter.
    clear_margin: metres the fingers and palm, swept from the pre-grasp in, keep
        from a neighbour's points (`grasp_clear`).
    """

    depth: float = 0.03
    finger_clearance: float = 0.035
    max_opening: float = 0.095
    preshape: float = 0.03
    off_centre: float = 0.6
    pad_half_length: float = 0.035
    top_slice: float = 0.015
    yaw_step: float = 15.0
    extra_depths: tuple = (0.015, 0.05)
    clear_margin: float = 0.004

    def __post_init__(self):
        for name in ("depth", "finger_clearance", "max_opening", "preshape", "pad_half_length", "top_slice",
                     "clear_margin"):
            check_at_least(self, name, 0.0, "a length >= 0 m")
        check_at_least(self, "yaw_step", 1.0, "an angle >= 1 degree")
        if not isinstance(self.extra_depths, tuple) or not all(
                isinstance(d, (int, float)) and not isinstance(d, bool) and d >= 0 for d in self.extra_depths):
            raise WorkbookError(f"expected a tuple of lengths >= 0 m, got {self.extra_depths!r}", field="extra_depths")
        check_at_least(self, "off_centre", 0.0, "a share from 0 to 1")
        if self.off_centre > 1:
            raise WorkbookError(f"expected a share from 0 to 1, got {self.off_centre!r}", field="off_centre")

    def opening(self, width: float) -> float:
        """How far apart (m) the pads open to grasp an object `width` m wide: its width and `preshape`."""
        return min(width + self.preshape, self.max_opening + 0.005)


@dataclass
class ObjectBox:
    """Upright oriented bounding box of a cluster: `centre` (3,) m, `axes`
    (2, 2) unit horizontal directions (long, short), `extents` (3,) m along
    (long, short, z); `top`/`bottom` z in metres."""

    centre: np.ndarray
    axes: np.ndarray
    extents: np.ndarray
    top: float
    bottom: float


def object_box(points: np.ndarray, top_slice: float = GraspParams.top_slice) -> ObjectBox:
    """The upright bounding box of (N, 3) cluster points (metres, world
    frame). Its horizontal axes are the principal directions of the points'
    x, y, and its footprint is measured on the points within `top_slice` of
    the top (when there are at least 10): the camera sees an object's top
    whole, while its sides, seen at a slant, smear the footprint wider."""
    points = np.asarray(points, float)
    if len(points) < 3:
        raise WorkbookError(f"a cluster of {len(points)} points is too small to grasp", field="points")
    top, bottom = float(points[:, 2].max()), float(points[:, 2].min())
    upper = points[points[:, 2] >= top - top_slice]
    xy = (upper if len(upper) >= 10 else points)[:, :2]
    mean = xy.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((xy - mean).T))
    axes = vecs[:, ::-1].T                      # rows: long, short
    local = (xy - mean) @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    centre_xy = mean + ((lo + hi) / 2) @ axes
    return ObjectBox(np.array([*centre_xy, (top + bottom) / 2]), axes,
                     np.array([*(hi - lo), top - bottom]), top, bottom)


@dataclass
class Grasp:
    """A tool pose for a grasp: `position` (3,) m, `rotation` (3, 3) whose
    columns are the tool's x (the approach), y (the closing direction) and z,
    world frame; `width` (m) the object's width between the pads."""

    kind: str
    position: np.ndarray
    rotation: np.ndarray
    width: float

    @property
    def quaternion(self) -> np.ndarray:
        """(4,) the rotation as a quaternion (x, y, z, w)."""
        return Rotation.from_matrix(self.rotation).as_quat()

    @property
    def approach(self) -> np.ndarray:
        """(3,) unit direction the tool moves in to grasp."""
        return self.rotation[:, 0]

    def moved(self, offset) -> "Grasp":
        """The same grasp with the tool moved by `offset` (3,) m."""
        return Grasp(self.kind, self.position + np.asarray(offset, float), self.rotation, self.width)


def tool_frame(approach, closing) -> np.ndarray:
    """(3, 3) tool rotation approaching along `approach` (3,) and closing
    along `closing` (3,) (made orthogonal to the approach)."""
    x = np.asarray(approach, float) / np.linalg.norm(approach)
    y = np.asarray(closing, float) - np.dot(closing, x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def grasp_candidates(box: ObjectBox, table_z: float, shoulder=None, params: GraspParams = GraspParams()) -> list:
    """Grasps of an object, best first, for its `box` on a table at height
    `table_z` (m), the arm's `shoulder` (3,) m (world frame). From above:
    closing across the short horizontal axis at the middle, then (for a long
    object) a little to either side of it, where a neighbour may leave the
    fingers more room, then across the long axis if the gripper spans it;
    each both ways round. Then from the side: approaching horizontally along
    the long axis, from the robot's side, closing across the short axis.
    Objects wider than the open gripper every way get none."""
    out = []
    long_axis, short_axis = (np.array([*a, 0.0]) for a in box.axes)
    length, width = box.extents[0], box.extents[1]
    z = max(box.top - params.depth, table_z + params.finger_clearance)
    centre = np.array([box.centre[0], box.centre[1], z])
    down = [0, 0, -1]
    if width <= params.max_opening:
        shift = params.off_centre * max(0.0, length / 2 - params.pad_half_length)
        for offset in ((0.0, shift, -shift) if shift > 0.01 else (0.0,)):
            for sign in (1.0, -1.0):
                out.append(Grasp("top", centre + offset * long_axis, tool_frame(down, sign * short_axis), width))
    if length <= params.max_opening:
        for sign in (1.0, -1.0):
            out.append(Grasp("top", centre, tool_frame(down, sign * long_axis), length))
    if width <= params.max_opening:
        out.append(side_grasp(box, table_z, shoulder, params))
    return out


def side_grasp(box: ObjectBox, table_z: float, shoulder=None, params: GraspParams = GraspParams()) -> Grasp:
    """The grasp from the side: approaching horizontally along the box's long
    axis, pointing away from the robot (`shoulder` (3,) m), the hand's back
    up, the tool point a pad's length in from the object's near end so the
    palm stays outside it."""
    long_axis, short_axis = (np.array([*a, 0.0]) for a in box.axes)
    toward = box.centre[:2] - (np.asarray(shoulder[:2]) if shoulder is not None else np.zeros(2))
    approach = long_axis if np.dot(long_axis[:2], toward) >= 0 else -long_axis
    z = max(box.bottom + min(box.extents[2] / 2, 0.05), table_z + params.finger_clearance)
    rot = tool_frame(approach, short_axis)
    if rot[2, 2] < 0:            # the hand's back up
        rot = tool_frame(approach, -short_axis)
    inset = max(0.0, box.extents[0] / 2 - FINGER_PAD[0] / 2)
    return Grasp("side", np.array([box.centre[0], box.centre[1], z]) - inset * approach, rot, box.extents[1])




def clutter_candidates(box: ObjectBox, table_z: float, shoulder=None, params: GraspParams = GraspParams()) -> list:
    """Further grasps for an object among close neighbours, after
    `grasp_candidates`'s: from above, closing across every direction
    `params.yaw_step` degrees apart whose span of the footprint (its long
    and short extents projected on it) fits the open gripper, narrowest
    first, at the usual depth and at each of `params.extra_depths`, both
    ways round; then from the side, approaching horizontally along either
    horizontal axis of the box and from either end, closing across the
    other, wherever that fits, except straight back towards the robot
    (`shoulder` (3,) m). Which of them is free is for `grasp_clear` and the
    planner to say."""
    long_axis, short_axis = (np.array([*a, 0.0]) for a in box.axes)
    length, width = box.extents[0], box.extents[1]
    yaws = np.radians(np.arange(0.0, 180.0, params.yaw_step))
    spans = length * np.abs(np.cos(yaws)) + width * np.abs(np.sin(yaws))
    out = []
    for depth in (params.depth, *params.extra_depths):
        z = max(box.top - depth, table_z + params.finger_clearance)
        centre = np.array([box.centre[0], box.centre[1], z])
        for k in np.argsort(spans, kind="stable"):
            if spans[k] > params.max_opening:
                continue
            closing = np.cos(yaws[k]) * long_axis + np.sin(yaws[k]) * short_axis
            out += [Grasp("top", centre, tool_frame([0, 0, -1], sign * closing), float(spans[k])) for sign in (1.0, -1.0)]
    toward = box.centre[:2] - (np.asarray(shoulder[:2]) if shoulder is not None else np.zeros(2))
    toward = toward / max(np.linalg.norm(toward), 1e-9)
    z = max(box.bottom + min(box.extents[2] / 2, 0.05), table_z + params.finger_clearance)
    for along, across, reach, span in ((long_axis, short_axis, length, width), (short_axis, long_axis, width, length)):
        if span > params.max_opening:
            continue
        for approach in (along, -along):
            if approach[:2] @ toward < -0.3:      # the hand would come back at the robot
                continue
            rot = tool_frame(approach, across)
            if rot[2, 2] < 0:                     # the hand's back up
                rot = tool_frame(approach, -across)
            inset = max(0.0, reach / 2 - FINGER_PAD[0] / 2)
            out.append(Grasp("side", np.array([box.centre[0], box.centre[1], z]) - inset * approach, rot, float(span)))
    return out


def grasp_clear(grasp: Grasp, points: np.ndarray, opening: float, pre_grasp: float,
                margin: float = GraspParams.clear_margin) -> bool:
    """Whether the two finger pads, open `opening` m apart (with the room
    between them), and the palm, swept along the approach from `pre_grasp` m
    back to the `grasp`, stay `margin` m clear of every one of `points`
    (N, 3) m, world frame (the neighbours' points, never the target's).
    Vectorised: the points in the tool frame against two boxes."""
    points = np.asarray(points, float).reshape(-1, 3)
    if len(points) == 0:
        return True
    local = (points - grasp.position) @ grasp.rotation        # (N, 3): along the approach, closing, up
    length, thick, height = FINGER_PAD
    x_lo, x_hi = -pre_grasp - length / 2 - margin, length / 2 + margin
    pad = (local[:, 0] >= x_lo) & (local[:, 0] <= x_hi) & (np.abs(local[:, 2]) <= height / 2 + margin) \
        & (np.abs(local[:, 1]) <= opening / 2 + thick + margin)      # the pads, and a neighbour caught between them
    palm_x = -TOOL_OFFSET
    palm = (local[:, 0] >= palm_x - PALM_BOX[0] / 2 - pre_grasp - margin) & (local[:, 0] <= palm_x + PALM_BOX[0] / 2 + margin) \
        & (np.abs(local[:, 1]) <= PALM_BOX[1] / 2 + margin) & (np.abs(local[:, 2]) <= PALM_BOX[2] / 2 + margin)
    return not bool(np.any(pad | palm))
