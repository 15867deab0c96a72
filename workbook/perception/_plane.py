"""Stage 3: find the table's plane with RANSAC and take it away.

`ransac_plane` is the pipeline's RANSAC: every iteration at once, in NumPy,
deterministic for a seed (see its note on Open3D's `segment_plane`, which
`open3d_plane` wraps for comparison). `fit_plane_ransac` is the same
algorithm written as a loop, the reference solution of notebook 03's
exercise, which the grader compares the learner's version with.

A plane is (a, b, c, d) with a x + b y + c z + d = 0 and (a, b, c) a unit
normal, pointing up (c >= 0) by our convention.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..geometry import Cloud
from ..base import WorkbookError
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)


@dataclass
class PlaneResult:
    """`model` (4,) = (a, b, c, d), metres; `mask` (N,) marks the plane's
    points in `cloud` (a Cloud, or in the pipeline a
    neighbourhood.Neighbourhood whose crop is not copied yet: anything with
    `points` (N, 3) and `select`). `inliers` (the plane, e.g. the table) and
    `outliers` (the rest, e.g. the objects) are Clouds made on first use."""

    cloud: object
    mask: np.ndarray
    model: np.ndarray

    @functools.cached_property
    def inliers(self) -> Cloud:
        return self.cloud.select(self.mask)

    @functools.cached_property
    def outliers(self) -> Cloud:
        return self.cloud.select(~self.mask)


def orient_up(model) -> np.ndarray:
    model = np.asarray(model, dtype=float)
    return -model if model[2] < 0 else model


def point_plane_distance(points: np.ndarray, model) -> np.ndarray:
    """(N,) distances in metres of (N, 3) points from the plane `model`."""
    a, b, c, d = model
    return np.abs(points @ np.array([a, b, c]) + d) / np.linalg.norm([a, b, c])


def _near_plane(points: np.ndarray, model: np.ndarray, distance: float) -> np.ndarray:
    """(N,) True for the points within `distance` metres of the plane `model`,
    whose normal (a, b, c) is a unit vector (as every plane ransac_plane makes)."""
    x, y, z = (np.ascontiguousarray(points[:, k]) for k in range(3))
    # A coordinate at a time, not a matrix product: BLAS runs that on every core, and on a busy
    # machine its threads waited tens of milliseconds on a large frame.
    residual = x * model[0]
    residual += y * model[1]
    residual += z * model[2]
    residual += model[3]
    return np.abs(residual, out=residual) <= distance


def ransac_plane(cloud, distance: float, iterations: int = 100, min_inliers: float = 0.05,
                 seed: int = 0, max_points: int | None = 2000) -> PlaneResult:
    """Fit the dominant plane of `cloud` (a Cloud, or anything with `points`
    (N, 3) metres and `select`, see PlaneResult) with RANSAC, vectorised
    over the iterations.

    `distance` (m): how far a point may be from the plane and still belong to
    it. `iterations`: samples of three points tried. `min_inliers`: the least
    fraction of the cloud the plane must hold, else there is no plane and
    WorkbookError says so. `seed` fixes the sampling. With more than
    `max_points` points, the plane is fitted to a random subset of that many
    (a dominant plane shows as well in it); then the best plane is refitted
    by least squares to its inliers, and every point within `distance` of it
    is an inlier.

    Why not Open3D's `segment_plane`: with its threads it is not
    deterministic (the same seed gave three different planes in twenty runs
    here), and every result of the workbook must follow from its seed.
    Notebook 03 compares the two.
    """
    if not distance > 0:
        raise WorkbookError(f"expected a positive distance in metres, got {distance}", field="ransac_distance")
    if not (isinstance(iterations, (int, np.integer)) and iterations >= 1):
        raise WorkbookError(f"expected a whole number of iterations >= 1, got {iterations}",
                            field="ransac_iterations")
    if len(cloud) < 3:
        raise WorkbookError(f"a plane needs at least 3 points, the cloud has {len(cloud)}", field="cloud")
    rng = np.random.default_rng(seed)
    points = cloud.points
    if max_points is not None and len(points) > max_points:
        # Drawn with replacement: a repeat or two does not matter to RANSAC, and
        # it avoids shuffling the whole cloud.
        points = np.take(points, rng.integers(0, len(points), max_points), axis=0)
    samples = points[rng.integers(0, len(points), (int(iterations), 3))]          # (I, 3, 3)
    normals = np.cross(samples[:, 1] - samples[:, 0], samples[:, 2] - samples[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    usable = lengths > 1e-12
    normals = normals / np.where(usable, lengths, 1.0)[:, None]
    offsets = -np.einsum("ij,ij->i", normals, samples[:, 0])
    residual = normals @ np.ascontiguousarray(points.T)                          # (I, N): one row per sample
    residual += offsets[:, None]
    counts = np.count_nonzero(np.abs(residual, out=residual) <= distance, axis=1)  # inliers of each sample
    if not usable.any():
        raise WorkbookError(f"no plane found: every sample of three points of the {len(cloud)} was in a line",
                            field="cloud")
    counts[~usable] = -1
    best = int(np.argmax(counts))
    model = orient_up(np.append(normals[best], offsets[best]))
    near = points[_near_plane(points, model, distance)]
    if len(near) >= 3:
        centre = near.mean(axis=0)
        normal = np.linalg.svd(near - centre, full_matrices=False)[2][-1]
        model = orient_up(np.append(normal, -normal @ centre))
    mask = _near_plane(cloud.points, model, distance)
    if mask.sum() < max(3, min_inliers * len(cloud)):
        raise WorkbookError(f"no plane found: only {mask.sum()} of {len(cloud)} points lie within "
                            f"{distance} m of the best plane (needs {min_inliers:.0%})", field="ransac_distance")
    return PlaneResult(cloud, mask, model)


def open3d_plane(cloud: Cloud, distance: float, iterations: int = 100, seed: int = 0):
    """Open3D's `segment_plane` on the cloud, for comparison: (model (4,), inlier mask)."""
    o3d.utility.random.seed(seed)
    model, inliers = cloud.to_open3d().segment_plane(float(distance), 3, int(iterations))
    mask = np.zeros(len(cloud), dtype=bool)
    mask[np.asarray(inliers, dtype=np.int64)] = True
    return orient_up(model), mask


def plane_from_points(p: np.ndarray) -> np.ndarray | None:
    """The plane (a, b, c, d) through three (3, 3) points, or None if they are in a line."""
    normal = np.cross(p[1] - p[0], p[2] - p[0])
    norm = np.linalg.norm(normal)
    if norm < 1e-12:
        return None
    normal /= norm
    return orient_up(np.append(normal, -normal @ p[0]))


def fit_plane_ransac(points: np.ndarray, distance: float, iterations: int = 200, seed: int = 0):
    """RANSAC in NumPy: the notebook-03 reference. Returns (model (4,), inlier mask (N,)).

    Repeat: pick 3 random points, make the plane through them, count the
    points within `distance`; keep the plane with the most. Finally refit it
    to all its inliers by least squares (SVD) and recount.
    """
    points = np.asarray(points, dtype=float)
    rng = np.random.default_rng(seed)
    best_model, best_count = None, -1
    for _ in range(iterations):
        model = plane_from_points(points[rng.choice(len(points), 3, replace=False)])
        if model is None:
            continue
        count = int((point_plane_distance(points, model) < distance).sum())
        if count > best_count:
            best_model, best_count = model, count
    if best_model is None:
        raise WorkbookError("no plane: every sample of three points was in a line", field="points")
    inliers = point_plane_distance(points, best_model) < distance
    centre = points[inliers].mean(axis=0)
    normal = np.linalg.svd(points[inliers] - centre, full_matrices=False)[2][-1]
    model = orient_up(np.append(normal, -normal @ centre))
    return model, point_plane_distance(points, model) < distance
