"""Notebook 01: back-projecting a depth image through the pinhole model."""
from __future__ import annotations

import numpy as np

from ..sim import depth_to_points
from ._core import case_seed, ExerciseFailed, as_array, passed, refuse_reference, solutions_for


def _test_depths(seed: int = 0):
    """Small depth images (metres) with holes, and intrinsics with fx != fy and
    an off-centre principal point, so that swapped terms show."""
    rng = np.random.default_rng(case_seed(seed))
    cases = []
    for (h, w) in ((4, 6), (30, 40)):
        depth = rng.uniform(0.5, 3.0, (h, w))
        depth[rng.random((h, w)) < 0.2] = np.nan
        K = np.array([[rng.uniform(300, 400), 0, w * 0.45], [0, rng.uniform(450, 550), h * 0.55], [0, 0, 1.0]])
        cases.append((depth, K))
    return cases


def _mistakes(depth, K):
    """(mistake, what the usual wrong answer returns, hint) for one image."""
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    z = depth[v, u]
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    right = np.column_stack([(u - cx) * z / fx, (v - cy) * z / fy, z])
    ray = np.column_stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(z)])
    h, w = depth.shape
    out = [
        ("swapped_xy", np.column_stack([(v - cx) * z / fx, (u - cy) * z / fy, z]),
         "x and y are swapped: u is the column index (goes with x, fx, cx), v is the row index"),
        ("no_principal_point", np.column_stack([u * z / fx, v * z / fy, z]),
         "the principal point is missing: subtract cx from u and cy from v before dividing"),
        ("not_scaled_by_depth", np.column_stack([(u - cx) / fx, (v - cy) / fy, z]),
         "x and y must be scaled by the depth: x = (u - cx) * z / fx"),
        ("focal_lengths_swapped", np.column_stack([(u - cx) * z / fy, (v - cy) * z / fx, z]),
         "fx and fy are swapped: fx = K[0, 0] goes with x, fy = K[1, 1] with y"),
        ("fx_for_y", np.column_stack([(u - cx) * z / fx, (v - cy) * z / fx, z]),
         "y uses fx: the rows have their own focal length, y = (v - cy) * z / fy with fy = K[1, 1]"),
        ("multiplies_by_focal_length", np.column_stack([(u - cx) * fx / z, (v - cy) * fy / z, z]),
         "the pinhole model divides by the focal length: x = (u - cx) * z / fx"),
        ("flipped_y", right * [1, -1, 1],
         "y points down the image in the camera frame: do not flip its sign"),
        ("columns_reordered", right[:, [1, 0, 2]],
         "the columns are in the wrong order: return (x, y, z), x from the column u, y from the row v"),
        ("one_based_pixels", np.column_stack([(u + 1 - cx) * z / fx, (v + 1 - cy) * z / fy, z]),
         "pixel indices start at 0 in NumPy (and in K's principal point): do not add 1 to u and v"),
        ("millimetres", right * 1000.0,
         "the points are 1000 times too large: the depth is in metres and so are the points"),
        ("depth_as_ray_length", ray / np.linalg.norm(ray, axis=1, keepdims=True) * z[:, None],
         "the depth image holds z, the distance along the optical axis, not the length of the ray to the "
         "point: z stays the depth, x = (u - cx) * z / fx"),
    ]
    for cx_, cy_ in (((w - 1) / 2, (h - 1) / 2), (w / 2, h / 2)):
        out.append(("image_centre", np.column_stack([(u - cx_) * z / fx, (v - cy_) * z / fy, z]),
                    "use the principal point from K (K[0, 2], K[1, 2]), not the centre of the image"))
    return out


def grade_depth_to_points(fn) -> bool:
    """Grade a learner's `fn(depth, K) -> (N, 3)` back-projection: `depth`
    (H, W) metres along the optical axis with NaN holes, `K` (3, 3); the
    points (metres, camera optical frame) of the valid pixels in row-major
    order (see `workbook.sim.depth_to_points` for the contract)."""
    refuse_reference(fn, depth_to_points, *solutions_for("depth_to_points"))
    for case, (depth, K) in enumerate(_test_depths()):
        expected = depth_to_points(depth, K)
        got = as_array(fn(depth.copy(), K.copy()), "the (N, 3) array of points")
        n_valid = len(expected)
        if got.ndim != 2 or got.shape[1] != 3:
            raise ExerciseFailed(f"expected an (N, 3) array, got shape {got.shape}", "wrong_shape")
        if len(got) == depth.size and n_valid != depth.size:
            raise ExerciseFailed(f"you returned a point for every pixel ({depth.size}); keep only the "
                                 f"{n_valid} pixels with a depth (drop NaN)", "keeps_nan_pixels")
        if len(got) != n_valid:
            raise ExerciseFailed(f"expected {n_valid} points (one per valid pixel), got {len(got)}", "wrong_count")
        if np.allclose(got, expected, rtol=0, atol=1e-9):
            continue
        for mistake, wrong, hint in _mistakes(depth, K):
            if np.allclose(got, wrong, rtol=0, atol=1e-9):
                raise ExerciseFailed(hint, mistake)
        order_e = np.lexsort(expected.T)
        order_g = np.lexsort(got.T)
        if np.allclose(got[order_g], expected[order_e], rtol=0, atol=1e-9):
            raise ExerciseFailed("the right points in the wrong order: go through the pixels row by row "
                                 "(np.nonzero does)", "wrong_order")
        i = int(np.argmax(np.abs(got - expected).max(axis=1)))
        off = 1000 * float(np.linalg.norm(got[i] - expected[i]))
        raise ExerciseFailed(f"point {i} (test {case + 1}) is {off:.3g} mm off: expected "
                             f"{np.round(expected[i], 6).tolist()}, got {np.round(got[i], 6).tolist()}", "other")
    return passed(fn, "two images with holes, fx != fy, off-centre principal point")
