"""Notebook 02: the radius outlier filter (PCL's RadiusOutlierRemoval,
Open3D's remove_radius_outlier): keep a point if at least `min_points`
other points lie within `radius` of it."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ._core import case_seed, ExerciseFailed, as_array, passed, refuse_reference, solutions_for
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)


def _radius_case(seed: int):
    """A 20 x 20 cm patch of 1500 surface points with 1 mm noise, and 80
    speckle points scattered around it: (N, 3) metres."""
    rng = np.random.default_rng(case_seed(seed))
    patch = np.column_stack([rng.uniform(0, 0.2, (1500, 2)), rng.normal(0, 0.001, 1500)])
    speckle = rng.uniform([-0.05, -0.05, -0.05], [0.25, 0.25, 0.05], (80, 3))
    points = np.concatenate([patch, speckle])
    return points[rng.permutation(len(points))]


def _others_within(points, radius) -> np.ndarray:
    """(N,) how many OTHER points lie within `radius` of each point."""
    return cKDTree(points).query_ball_point(points, radius, return_length=True) - 1


def expected_keep(points, radius, min_points) -> np.ndarray:
    """Open3D's remove_radius_outlier, as a keep mask."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    _, kept = pcd.remove_radius_outlier(int(min_points), float(radius))
    mask = np.zeros(len(points), bool)
    mask[np.asarray(kept, dtype=np.int64)] = True
    return mask


def _mistakes(points, radius, min_points):
    others = _others_within(points, radius)
    return [
        ("counts_itself", others + 1 >= min_points,
         "query_ball_point counts the point itself: a point needs min_points OTHER points within radius "
         "(subtract 1 from the count, or compare with min_points + 1)"),
        ("strictly_more", others > min_points,
         "keep a point with exactly min_points neighbours: at least min_points (>=), not more than"),
        ("radius_as_diameter", _others_within(points, radius / 2) >= min_points,
         "radius is the radius of the ball, not its diameter: search within radius, not radius / 2"),
        ("radius_doubled", _others_within(points, 2 * radius) >= min_points,
         "search within radius itself, not twice it"),
        ("squared_radius", _others_within(points, np.sqrt(radius)) >= min_points,
         "you compared squared distances with the radius: compare distances with radius "
         "(or squared distances with radius ** 2)"),
        ("squared_radius", _others_within(points, radius ** 2) >= min_points,
         "you compared distances with radius ** 2: compare distances with radius"),
    ]


def grade_radius_outlier(fn) -> bool:
    """Grade a learner's `fn(points, radius, min_points) -> (N,) bool`: True
    for each of the (N, 3) points (metres) to KEEP, those with at least
    `min_points` other points within `radius` metres."""
    refuse_reference(fn, *solutions_for("radius_outlier"))
    for seed, radius, min_points in ((0, 0.01, 6), (1, 0.008, 3)):
        points = _radius_case(seed)
        expected = expected_keep(points, radius, min_points)
        got = as_array(fn(points.copy(), radius, min_points), "an (N,) boolean mask", dtype=None)
        if got.ndim == 2 and got.shape[1:] == (3,):
            raise ExerciseFailed("return the mask (one True/False per point), not the kept points: "
                                 "the caller selects with points[mask]", "returned_points")
        if got.dtype != bool:
            if got.ndim == 1 and np.issubdtype(got.dtype, np.integer) and set(got.tolist()) <= set(range(len(points))):
                raise ExerciseFailed("return a boolean mask with one entry per point, not the indices of the "
                                     "kept points", "returned_indices")
            raise ExerciseFailed(f"return a boolean mask (dtype bool), got dtype {got.dtype}", "not_bool")
        if got.shape != (len(points),):
            raise ExerciseFailed(f"expected one entry per point ({len(points)}), got shape {got.shape}", "wrong_length")
        if np.array_equal(got, expected):
            continue
        if np.array_equal(got, ~expected):
            raise ExerciseFailed("the mask is inverted: True means KEEP (the points with enough neighbours)",
                                 "inverted_mask")
        for mistake, wrong, hint in _mistakes(points, radius, min_points):
            if np.array_equal(got, wrong):
                raise ExerciseFailed(hint, mistake)
        if got.all():
            raise ExerciseFailed("you keep every point: the speckle points have few neighbours and must go",
                                 "keeps_all")
        raise ExerciseFailed(f"{int((got != expected).sum())} of {len(points)} points differ: keep exactly the "
                             f"points with at least min_points = {min_points} other points within "
                             f"radius = {radius} m", "other")
    return passed(fn, "a noisy surface patch with speckle, two radii")
