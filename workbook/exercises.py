"""Graders for the notebooks' exercises.

Each grader calls the learner's function on test inputs, compares it with the
package's own (tested) function, and on a mismatch raises `ExerciseFailed`
with one sentence saying what is wrong, recognising the usual mistakes.
A grader that passes prints what it checked and returns True.
"""
from __future__ import annotations

import numpy as np

from .camera import depth_to_points


class ExerciseFailed(AssertionError):
    """The learner's answer is not right yet; the message says why."""


def _test_depths(seed: int = 0):
    """Small depth images with holes, and intrinsics with fx != fy and an
    off-centre principal point, so that swapped terms show."""
    rng = np.random.default_rng(seed)
    cases = []
    for (h, w) in ((4, 6), (30, 40)):
        depth = rng.uniform(0.5, 3.0, (h, w))
        depth[rng.random((h, w)) < 0.2] = np.nan
        K = np.array([[rng.uniform(300, 400), 0, w * 0.45], [0, rng.uniform(450, 550), h * 0.55], [0, 0, 1.0]])
        cases.append((depth, K))
    return cases


def _mistakes(depth, K):
    """What the usual wrong answers would return, with the hint for each."""
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    right = np.column_stack([(u - cx) * z / fx, (v - cy) * z / fy, z])
    return [
        (np.column_stack([(v - cx) * z / fx, (u - cy) * z / fy, z]),
         "x and y are swapped: u is the column index (goes with x, fx, cx), v is the row index"),
        (np.column_stack([u * z / fx, v * z / fy, z]),
         "the principal point is missing: subtract cx from u and cy from v before dividing"),
        (np.column_stack([(u - cx) / fx, (v - cy) / fy, z]),
         "x and y must be scaled by the depth: x = (u - cx) * z / fx"),
        (np.column_stack([(u - cx) * z / fy, (v - cy) * z / fx, z]),
         "fx and fy are swapped: fx = K[0, 0] goes with x, fy = K[1, 1] with y"),
        (np.column_stack([(u - cx) * fx / z, (v - cy) * fy / z, z]),
         "the pinhole model divides by the focal length: x = (u - cx) * z / fx"),
        (right[:, [0, 1, 2]] * [1, -1, 1],
         "y points down the image in the camera frame: do not flip its sign"),
        (right[:, [1, 0, 2]],
         "the columns are in the wrong order: return (x, y, z), x from the column u, y from the row v"),
    ] + [
        (np.column_stack([(u - cx_) * z / fx, (v - cy_) * z / fy, z]),
         "use the principal point from K (K[0, 2], K[1, 2]), not the centre of the image")
        for cx_, cy_ in (((depth.shape[1] - 1) / 2, (depth.shape[0] - 1) / 2), (depth.shape[1] / 2, depth.shape[0] / 2))
    ]


def grade_depth_to_points(fn) -> bool:
    """Grade a learner's `fn(depth, K) -> (N, 3)` back-projection (see
    `workbook.camera.depth_to_points` for the contract)."""
    for case, (depth, K) in enumerate(_test_depths()):
        expected = depth_to_points(depth, K)
        got = fn(depth.copy(), K.copy())
        if got is None:
            raise ExerciseFailed("your function returned None: return the (N, 3) array of points")
        got = np.asarray(got, dtype=float)
        n_valid = len(expected)
        if got.ndim != 2 or got.shape[1] != 3:
            raise ExerciseFailed(f"expected an (N, 3) array, got shape {got.shape}")
        if len(got) == depth.size and n_valid != depth.size:
            raise ExerciseFailed(f"you returned a point for every pixel ({depth.size}); keep only the "
                                 f"{n_valid} pixels with a depth (drop NaN)")
        if len(got) != n_valid:
            raise ExerciseFailed(f"expected {n_valid} points (one per valid pixel), got {len(got)}")
        if np.allclose(got, expected, atol=1e-9):
            continue
        for wrong, hint in _mistakes(depth, K):
            if np.allclose(got, wrong, atol=1e-9):
                raise ExerciseFailed(hint)
        order_e = np.lexsort(expected.T)
        order_g = np.lexsort(got.T)
        if np.allclose(got[order_g], expected[order_e], atol=1e-9):
            raise ExerciseFailed("the right points in the wrong order: go through the pixels row by row "
                                 "(np.nonzero does)")
        i = int(np.argmax(np.abs(got - expected).max(axis=1)))
        raise ExerciseFailed(f"point {i} (test {case + 1}): expected {np.round(expected[i], 4).tolist()}, "
                             f"got {np.round(got[i], 4).tolist()}")
    name = getattr(fn, "__name__", "your function")
    print(f"{name}: all checks passed (two images with holes, fx != fy, off-centre principal point)")
    return True


def _plane_case(seed: int):
    """A tilted table of 1500 points with 2 mm noise, and as many outliers above it."""
    from .transforms import rpy_matrix
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.4, 0.4, (1500, 2))
    plane = np.column_stack([xy, rng.normal(0, 0.002, 1500)])
    outliers = rng.uniform([-0.4, -0.4, 0.03], [0.4, 0.4, 0.4], (1500, 3))
    R = rpy_matrix(0.2, -0.1, 0.5)
    offset = np.array([0.6, 0.0, 0.61])
    points = np.concatenate([plane, outliers]) @ R.T + offset
    normal = R[:, 2]
    truth = np.append(normal, -normal @ offset)
    is_plane = np.r_[np.ones(1500, bool), np.zeros(1500, bool)]
    order = rng.permutation(len(points))
    return points[order], truth, is_plane[order]


def grade_plane_fit(fn) -> bool:
    """Grade a learner's `fn(points, distance, iterations, seed) -> (model, inliers)`
    RANSAC plane fit: `model` (4,) = (a, b, c, d) with a unit normal, `inliers`
    an (N,) boolean mask (see `workbook.segmentation.fit_plane_ransac`)."""
    from .segmentation import point_plane_distance
    distance = 0.01
    for seed in (0, 1):
        points, truth, is_plane = _plane_case(seed)
        out = fn(points.copy(), distance, 200, seed)
        if not (isinstance(out, tuple) and len(out) == 2):
            raise ExerciseFailed("return a pair: (model, inliers)")
        model, inliers = np.asarray(out[0], dtype=float).ravel(), np.asarray(out[1])
        if model.shape != (4,):
            raise ExerciseFailed(f"the model is (a, b, c, d): expected 4 numbers, got shape {model.shape}")
        normal_length = np.linalg.norm(model[:3])
        if not np.isclose(normal_length, 1.0, atol=1e-6):
            raise ExerciseFailed(f"normalise the plane: (a, b, c) should have length 1, it has {normal_length:.4g}")
        if inliers.shape != (len(points),) or inliers.dtype != bool:
            raise ExerciseFailed(f"inliers must be a boolean mask with one entry per point ({len(points)}), "
                                 f"got shape {inliers.shape} and dtype {inliers.dtype}")
        angle = np.degrees(np.arccos(min(1.0, abs(model[:3] @ truth[:3]))))
        if angle > 2.0:
            if inliers.sum() < 0.2 * len(points):
                raise ExerciseFailed(f"the plane is {angle:.0f} degrees off and holds few points: keep the "
                                     "sample with the MOST inliers, not the last one")
            raise ExerciseFailed(f"the plane is {angle:.1f} degrees off the table's: check how you make the "
                                 "normal (the cross product of two edges of the sampled triangle)")
        dist = point_plane_distance(points, model)
        if not np.array_equal(inliers, dist < distance) and not np.array_equal(inliers, dist <= distance):
            if np.array_equal(inliers, dist > distance) or np.array_equal(inliers, dist >= distance):
                raise ExerciseFailed("the mask is inverted: inliers are the points NEAR the plane")
            raise ExerciseFailed("the inliers should be exactly the points within `distance` of your plane: "
                                 "|a x + b y + c z + d| < distance")
        found = inliers[is_plane].mean()
        wrong = inliers[~is_plane].mean()
        if found < 0.98:
            raise ExerciseFailed(f"only {found:.0%} of the table's points are inliers: is your plane offset? "
                                 "(d = -normal . point)")
        if wrong > 0.1:
            raise ExerciseFailed(f"{wrong:.0%} of the points above the table count as inliers")
    print(f"{getattr(fn, '__name__', 'your function')}: all checks passed (a tilted, noisy table with 50% "
          "outliers, two seeds)")
    return True


def grade_normal_histogram(fn) -> bool:
    """Grade a learner's `fn(normals, bins) -> (3 * bins,)`: the histograms of
    the x, y and z components of (N, 3) unit normals over [-1, 1], each
    normalised to sum to 1, concatenated (see `workbook.features.normal_histogram`)."""
    from .features import normal_histogram
    rng = np.random.default_rng(0)
    for n, bins in ((500, 8), (1234, 5)):
        v = rng.normal(size=(n, 3)) * [1.0, 0.3, 2.0]
        normals = v / np.linalg.norm(v, axis=1, keepdims=True)
        expected = normal_histogram(normals, bins)
        got = fn(normals.copy(), bins)
        if got is None:
            raise ExerciseFailed("your function returned None: return the concatenated histograms")
        got = np.asarray(got, dtype=float).ravel()
        if got.shape == (bins,):
            raise ExerciseFailed("one histogram per component: x, y and z each get `bins` bins (3 * bins in all)")
        if got.shape != expected.shape:
            raise ExerciseFailed(f"expected {3 * bins} numbers (3 components x {bins} bins), got {got.size}")
        if np.allclose(got, expected, atol=1e-9):
            continue
        per = got.reshape(3, bins)
        if np.allclose(per.sum(axis=1), n):
            raise ExerciseFailed("normalise: divide each component's counts by the number of normals")
        if np.isclose(got.sum(), 1.0) and not np.allclose(per.sum(axis=1), 1.0):
            raise ExerciseFailed("normalise each component's histogram on its own (each sums to 1), not all three together")
        if np.allclose(per.max(axis=1), 1.0):
            raise ExerciseFailed("normalise by the sum, not by the largest bin")
        ranged = np.concatenate([np.histogram(normals[:, i], bins=bins, range=(0, 1))[0] for i in range(3)]) / n
        if np.allclose(got, ranged, atol=1e-9):
            raise ExerciseFailed("normal components run from -1 to 1: use range=(-1, 1)")
        raise ExerciseFailed(f"bin values differ: expected {np.round(expected[:bins], 3).tolist()} for x, "
                             f"got {np.round(got[:bins], 3).tolist()}")
    print(f"{getattr(fn, '__name__', 'your function')}: all checks passed (random unit normals, two bin counts)")
    return True
