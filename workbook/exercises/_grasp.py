"""Notebook 08: the grasp's width and yaw from a cluster's upright box."""
from __future__ import annotations

import numpy as np

from ..manipulation import object_box
from ._core import case_seed, ExerciseFailed, passed, refuse_reference, solutions_for


def _box_surface(rng, size, yaw, centre, n=1500):
    """(n, 3) points on the faces of an upright box of `size` (m), turned
    `yaw` radians about z, with 1 mm noise."""
    size = np.asarray(size, float)
    faces = rng.integers(0, 6, n)
    local = rng.uniform(-0.5, 0.5, (n, 3)) * size
    axis, sign = faces // 2, np.where(faces % 2, 1.0, -1.0)
    local[np.arange(n), axis] = sign * size[axis] / 2
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return local @ R.T + centre + rng.normal(0, 0.001, (n, 3))


def _cases():
    rng = np.random.default_rng(case_seed(8))
    return [_box_surface(rng, (0.14, 0.05, 0.20), 0.6, (0.6, 0.1, 0.72)),
            _box_surface(rng, (0.10, 0.04, 0.06), -1.2, (0.5, -0.2, 0.65))]


def reference(points) -> tuple:
    """(width m, yaw rad in [0, pi)) from the package's object_box over all the points."""
    box = object_box(points, top_slice=np.inf)
    short = box.axes[1]
    return float(box.extents[1]), float(np.arctan2(short[1], short[0]) % np.pi)


def _yaw(v) -> float:
    return float(np.arctan2(v[1], v[0]) % np.pi)


def _mistakes(points):
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    vals, vecs = np.linalg.eigh(np.cov(xy.T))
    short, long = vecs[:, 0], vecs[:, 1]
    proj_s, proj_l = xy @ short, xy @ long
    width = np.ptp(proj_s)
    c3 = points - points.mean(axis=0)
    v3 = np.linalg.eigh(np.cov(c3.T))[1]
    second = v3[:, 1]
    ext = np.ptp(xy, axis=0)
    return [
        ("long_side", (np.ptp(proj_l), _yaw(long)),
         "close across the NARROW side: the width is the extent along the short principal axis "
         "(np.linalg.eigh sorts eigenvalues ascending, so that is the first eigenvector)"),
        ("yaw_of_long_axis", (width, _yaw(long)),
         "the yaw is the direction the fingers close along, the short axis, not the long one"),
        ("axis_aligned", (float(ext.min()), 0.0 if ext[0] <= ext[1] else np.pi / 2),
         "measure along the cluster's principal axes, not world x and y: the object is turned"),
        ("std_not_extent", (float(proj_s.std()), _yaw(short)),
         "the width is the full extent, max - min of the projections, not their standard deviation"),
        ("std_not_extent", (float(2 * proj_s.std()), _yaw(short)),
         "the width is the full extent, max - min of the projections, not twice their standard deviation"),
        ("half_width", (width / 2, _yaw(short)),
         "the width is the whole extent across the object, max - min, not half of it"),
        ("millimetres", (1000 * width, _yaw(short)),
         "the width is in metres, like the points"),
        ("pca_3d", (float(np.ptp(c3 @ second)), _yaw(second)),
         "take the principal axes of x and y only: the box is upright, and on a tall object the 3-D "
         "principal axes include z"),
    ]


def _same_yaw(a, b, tol=1e-6) -> bool:
    d = abs((a - b) % np.pi)
    return min(d, np.pi - d) < tol


def grade_grasp_width_yaw(fn) -> bool:
    """Grade a learner's `fn(points) -> (width, yaw)` for (N, 3) cluster
    points (metres, world frame): the principal axes of the points' x, y;
    `width` (m) the extent along the short one (max - min of the points'
    projections on it), `yaw` (rad) the short axis's angle about z from world x,
    any multiple of pi apart (see `workbook.manipulation.object_box`)."""
    refuse_reference(fn, object_box, *solutions_for("object_box"))
    for case, points in enumerate(_cases()):
        width, yaw = reference(points)
        out = fn(points.copy())
        try:
            got_w, got_yaw = (float(v) for v in out)
        except (TypeError, ValueError):
            raise ExerciseFailed(f"return two numbers, (width, yaw), got {type(out).__name__}", "not_a_pair") \
                from None
        if np.isclose(got_w, width, rtol=0, atol=1e-6) and _same_yaw(got_yaw, yaw):
            continue
        for mistake, (w, y), hint in _mistakes(points):
            if np.isclose(got_w, w, rtol=0, atol=1e-6) and _same_yaw(got_yaw, y, 1e-6):
                raise ExerciseFailed(hint, mistake)
        if np.isclose(got_w, width, rtol=0, atol=1e-6) and _same_yaw(np.radians(got_yaw), yaw):
            raise ExerciseFailed("give the yaw in radians (np.arctan2 gives radians; do not convert to degrees)",
                                 "degrees")
        if not np.isclose(got_w, width, rtol=0, atol=1e-6):
            raise ExerciseFailed(f"box {case + 1}: the width should be {width:.4f} m, got {got_w:.4f}", "width")
        raise ExerciseFailed(f"box {case + 1}: the yaw should be {yaw:.4f} rad (or that plus a multiple of pi), "
                             f"got {got_yaw:.4f}", "yaw")
    return passed(fn, "two turned boxes, one tall")
