"""Notebook 03: RANSAC for the table plane."""
from __future__ import annotations

import numpy as np

from ..perception import fit_plane_ransac, point_plane_distance
from ..geometry import rpy_matrix
from ._core import case_seed, ExerciseFailed, passed, refuse_reference, solutions_for


def _plane_case(seed: int, noise: float = 0.002):
    """A tilted table of 1500 points with `noise` m of Gaussian noise, and as
    many outliers 3 to 40 cm above it: (points (3000, 3) m, true plane (4,),
    (3000,) True for the table's points)."""
    rng = np.random.default_rng(case_seed(seed))
    xy = rng.uniform(-0.4, 0.4, (1500, 2))
    plane = np.column_stack([xy, rng.normal(0, noise, 1500)])
    outliers = rng.uniform([-0.4, -0.4, 0.03], [0.4, 0.4, 0.4], (1500, 3))
    R = rpy_matrix(0.2, -0.1, 0.5)
    offset = np.array([0.6, 0.0, 0.61])
    points = np.concatenate([plane, outliers]) @ R.T + offset
    normal = R[:, 2]
    truth = np.append(normal, -normal @ offset)
    is_plane = np.r_[np.ones(1500, bool), np.zeros(1500, bool)]
    order = rng.permutation(len(points))
    return points[order], truth, is_plane[order]


def _check_output(out, n):
    if out is None:
        raise ExerciseFailed("your function returned None: end it with `return model, inliers`", "returned_none")
    if isinstance(out, list) and len(out) == 2:
        raise ExerciseFailed("you returned a list [model, inliers]: return the pair as a tuple, "
                             "`return model, inliers`, as fit_plane_ransac does", "list_not_tuple")
    if not (isinstance(out, tuple) and len(out) == 2):
        got = f"a tuple of {len(out)}" if isinstance(out, tuple) else f"one {type(out).__name__}"
        raise ExerciseFailed(f"return a pair, (model, inliers), not {got}", "not_a_pair")
    try:
        model, inliers = np.asarray(out[0], dtype=float).ravel(), np.asarray(out[1])
    except (TypeError, ValueError):
        raise ExerciseFailed("the model is 4 numbers (a, b, c, d) and the inliers a boolean mask", "not_an_array") \
            from None
    if model.shape != (4,):
        raise ExerciseFailed(f"the model is (a, b, c, d): expected 4 numbers, got shape {model.shape}", "model_shape")
    normal_length = np.linalg.norm(model[:3])
    if not np.isclose(normal_length, 1.0, atol=1e-6):
        raise ExerciseFailed(f"normalise the plane: (a, b, c) should have length 1, it has {normal_length:.4g}",
                             "unnormalised")
    if inliers.shape != (n,) or inliers.dtype != bool:
        raise ExerciseFailed(f"inliers must be a boolean mask with one entry per point ({n}), "
                             f"got shape {inliers.shape} and dtype {inliers.dtype}", "not_a_mask")
    return model, inliers


def _check_mask(points, model, inliers, distance):
    """The mask must be the points within `distance` of the returned plane."""
    dist = point_plane_distance(points, model)
    if np.array_equal(inliers, dist < distance) or np.array_equal(inliers, dist <= distance):
        return
    if np.array_equal(inliers, dist > distance) or np.array_equal(inliers, dist >= distance):
        raise ExerciseFailed("the mask is inverted: inliers are the points NEAR the plane", "inverted_mask")
    if inliers.any():
        t_in = dist[inliers].max()
        t_out = dist[~inliers].min() if (~inliers).any() else np.inf
        if t_in < t_out and not (t_in <= distance <= t_out):
            raise ExerciseFailed(f"your inliers are the points within {t_in:.3g} m of your plane, but distance is "
                                 f"{distance} m: use `distance` as given (metres, not cm or mm)", "wrong_threshold")
    differs = inliers != (dist < distance)
    differ = int(differs.sum())
    if differ <= 0.1 * len(points) and np.abs(dist[differs] - distance).max() < 0.5 * distance:
        raise ExerciseFailed(f"{differ} points of your mask are not what your plane says: the inliers must be "
                             "the points within `distance` of the plane you return (after refitting, count "
                             "them again from the refitted plane)", "stale_inliers")
    raise ExerciseFailed("the inliers should be exactly the points within `distance` of your plane: "
                         "|a x + b y + c z + d| < distance", "mask_not_distance")


def _least_squares(points):
    centre = points.mean(axis=0)
    normal = np.linalg.svd(points - centre)[2][-1]
    return np.append(normal, -normal @ centre)


def _same_plane(a, b, atol=1e-6) -> bool:
    return bool(np.allclose(a, b, atol=atol) or np.allclose(a, -b, atol=atol))


def grade_plane_fit(fn) -> bool:
    """Grade a learner's `fn(points, distance, iterations, seed) -> (model, inliers)`
    RANSAC plane fit of (N, 3) points (metres): `model` (4,) = (a, b, c, d)
    with a unit normal, `inliers` an (N,) boolean mask of the points within
    `distance` metres of it (see `workbook.perception.fit_plane_ransac`)."""
    refuse_reference(fn, fit_plane_ransac, *solutions_for("fit_plane_ransac"))
    distance = 0.01
    for seed, noise in ((0, 0.002), (1, 0.002), (2, 0.006)):
        points, truth, is_plane = _plane_case(seed, noise)
        model, inliers = _check_output(fn(points.copy(), distance, 200, seed), len(points))
        n, d = model[:3], model[3]
        if _same_plane(model, _least_squares(points)):
            raise ExerciseFailed("this is the least-squares plane through ALL the points: the outliers pull it "
                                 "off the table; RANSAC fits planes to 3 random points and keeps the one with the "
                                 "most inliers", "least_squares_all")
        through = int((np.abs(points @ n + d) < 1e-9).sum())
        flipped = int((np.abs(points @ n - d) < 1e-9).sum())
        if flipped >= 3 and through < 3:
            raise ExerciseFailed("d has the wrong sign: your plane misses the three points it was made from; "
                                 "n . p + d = 0 on the plane, so d = -n . p0", "d_sign")
        _check_mask(points, model, inliers, distance)
        angle = np.degrees(np.arccos(min(1.0, abs(n @ truth[:3]))))
        if angle > 2.0:
            if through >= 3:        # a plane made right from a sample, but not the best sample
                raise ExerciseFailed(f"the plane is {angle:.0f} degrees off and holds few points: keep the "
                                     "sample with the MOST inliers, not the last one", "not_the_best_sample")
            raise ExerciseFailed(f"the plane is {angle:.1f} degrees off the table's: check how you make the "
                                 "normal (the cross product of two edges of the sampled triangle)", "bad_normal")
        if noise > 0.002:       # the noisy table only checks that the mask is the returned plane's
            continue
        # (With the mask checked against the plane and the plane within 2 degrees of the table, the points
        # 3 cm and more above it cannot be inliers: only an offset is left to find.)
        found = inliers[is_plane].mean()
        if found < 0.98:
            raise ExerciseFailed(f"only {found:.0%} of the table's points are inliers: your plane is parallel to "
                                 "the table but offset from it (d = -n . p0 for a point p0 of the sample)",
                                 "offset_plane")
    return passed(fn, "a tilted table with 50% outliers, two seeds, and a noisier table")

