"""Stage 2: filters that make a raw cloud smaller and cleaner.

Each filter takes a `Cloud` and returns a new `Cloud` (points, colours,
ground-truth labels and source pixels stay together):

* `pass_through`: keep the points whose coordinate on one axis lies in a range
  (a vectorised mask; metres, world frame);
* `voxel_grid`: one point per cube of side `leaf` metres (Open3D's cubes and
  points; the point is the centroid of the cube's points, its weight their number);
* `statistical_outlier`: drop points whose mean distance to their `k`
  neighbours is more than `std_ratio` standard deviations above the cloud's
  mean (Open3D).
"""
from __future__ import annotations

import numpy as np

from ..geometry import Cloud, all_finite
from ._clustering import centroids
from ..base import WorkbookError

AXES = {"x": 0, "y": 1, "z": 2}


def check_cloud(cloud: Cloud, stage: str) -> Cloud:
    """Refuse an empty or all-NaN cloud; drop the NaN points of a partly NaN one."""
    if len(cloud) == 0:
        raise WorkbookError(f"the cloud is empty: {stage} needs points", field="cloud")
    if all_finite(cloud.points):
        return cloud
    finite = np.isfinite(cloud.points).all(axis=1)
    if not finite.any():
        raise WorkbookError(f"every point of the cloud is NaN or infinite: {stage} needs real points",
                            field="cloud")
    return cloud.select(finite)


def pass_through(cloud: Cloud, axis: str, low: float, high: float) -> Cloud:
    """The points with `low` <= coordinate <= `high` on `axis` ('x', 'y' or 'z')."""
    if axis not in AXES:
        raise WorkbookError(f"expected axis x, y or z, got {axis!r}", field="axis")
    if not low <= high:
        raise WorkbookError(f"the range of the {axis} pass-through is empty: {low} > {high}",
                            field=f"pass_{axis}")
    c = cloud.points[:, AXES[axis]]
    return cloud.select((c >= low) & (c <= high))


def crop(cloud: Cloud, box) -> Cloud:
    """Pass-through on the three axes at once: `box` = ((x0, x1), (y0, y1), (z0, z1))."""
    return cloud.select(crop_index(cloud, box))


def crop_index(cloud, box) -> np.ndarray:
    """(M,) the indices of the points of `cloud` inside `box` (see crop). Only
    `cloud.points` (N, 3) is read (a Cloud, or the pipeline's
    neighbourhood.Neighbourhood). The z range goes first, since on a
    tabletop it rejects the most points."""
    for (low, high), axis in zip(box, AXES):
        if not low <= high:
            raise WorkbookError(f"the range of the {axis} pass-through is empty: {low} > {high}",
                                field=f"pass_{axis}")
    (x0, x1), (y0, y1), (z0, z1) = box
    z = cloud.points[:, 2].copy()   # one pass over the (N, 3) array; the comparisons then run on a contiguous column
    inside = z >= z0
    inside &= z <= z1
    keep = np.flatnonzero(inside)
    sub = np.take(cloud.points, keep, axis=0)
    x, y = sub[:, 0].copy(), sub[:, 1].copy()
    inside = x >= x0
    inside &= x <= x1
    inside &= y >= y0
    inside &= y <= y1
    return keep[inside]


def voxel_grid(cloud: Cloud, leaf: float, groups: np.ndarray | None = None):
    """Down-sample to one point per `leaf`-metre cube: Open3D's voxel grid.

    Each new point is the centroid of its cube's points, with their mean
    colour. It keeps the ground-truth label, the pixel and (if the cloud has
    normals) the normal of the cube's first point, and its weight is the sum
    of theirs, so weighted centroids stay those of the raw cloud. The result
    is no longer organised (`image_shape` None). (Perception makes the
    features' normals after the voxel grid, at each cube's first point, which
    gives the same normals for a quarter of the work; see features.GridNormals.)

    With `groups` (N,) ints (cluster labels, say), points of different
    groups never share a cube, and the result is (Cloud, (M,) group of each
    new point).

    The cubes are those of Open3D's `voxel_down_sample` (they start half a
    leaf below the cloud's minimum), and the points are its points (a test
    compares them). The labels, pixels, weights and groups need the points
    sorted by cube (Open3D's `voxel_down_sample_and_trace` gives each cube's
    points as a list of vectors, slow to turn back into arrays, and knows no
    groups); one NumPy sort gives the cubes and each cube's first point, and
    the sums are then weighted counts (np.bincount) by each point's cube, a
    column at a time.
    """
    if not leaf > 0:
        raise WorkbookError(f"expected a positive leaf size in metres, got {leaf}", field="leaf")
    if len(cloud) == 0:
        return cloud if groups is None else (cloud, np.zeros(0, dtype=np.int64))
    if not all_finite(cloud.points):
        raise WorkbookError("the cloud has NaN or infinite points: a voxel grid needs finite ones "
                            "(filters.check_cloud drops them)", field="cloud")
    low, high = column_bounds(cloud.points)
    origin = low - leaf / 2
    keys = _voxel_keys(cloud.points, origin, high, leaf, groups)
    n = len(keys)
    if int(keys.max()) < (2 ** 62) // n:
        # Made unique by each point's index, the keys sort the same with any algorithm (the fast
        # unstable one included), each cube's points in their order.
        order = np.argsort(keys * n + np.arange(n))
    else:
        order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    new_cube = np.empty(n, dtype=bool)
    new_cube[0] = True
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=new_cube[1:])
    starts = np.flatnonzero(new_cube)
    cube = np.empty(n, dtype=np.int64)      # each point's new point
    cube[order] = np.cumsum(new_cube) - 1
    first = order[starts]
    # Each cube's mean: clustering.centroids with the cubes for clusters (bincount a column at a time).
    down = Cloud(centroids(cloud.points, cube), centroids(cloud.colors, cube), cloud.labels[first],
                 cloud.pixels[first], list(cloud.names), None, np.bincount(cube, cloud.weights, minlength=len(first)),
                 cloud.viewpoint, None if cloud.normals is None else np.take(cloud.normals, first, axis=0))
    return down if groups is None else (down, np.asarray(groups)[first])


def column_bounds(points: np.ndarray) -> tuple:
    """((3,), (3,)) the smallest and largest x, y and z of (N, 3) points. Taken
    a column at a time: NumPy's min(axis=0) on an (N, 3) array runs its
    inner loop over the 3 columns, about ten times slower here."""
    return (np.array([points[:, a].min() for a in range(3)]), np.array([points[:, a].max() for a in range(3)]))


def _voxel_keys(points, origin, high, leaf, groups=None) -> np.ndarray:
    """One int64 per point naming its voxel (and its group, first): the
    cube's index counted across the cloud's bounding box (`high` (3,): its
    largest coordinates)."""
    extent = np.floor((high - origin) / leaf) + 1
    groups = None if groups is None else np.asarray(groups, dtype=np.int64)
    low = int(groups.min()) if groups is not None else 0
    n_groups = int(groups.max()) - low + 1 if groups is not None else 1
    cubes = int(extent[0]) * int(extent[1]) * int(extent[2])
    if n_groups * cubes >= 2 ** 62:
        raise WorkbookError(f"the cloud spans too many voxels of {leaf} m to number them "
                            f"({extent.astype(int).tolist()})", field="leaf")
    # Cube indices a column at a time (>= 0, so the cast floors).
    i, j, k = (((points[:, a] - origin[a]) / leaf).astype(np.int64) for a in range(3))
    keys = i * int(extent[1])
    keys += j
    keys *= int(extent[2])
    keys += k
    if groups is not None:
        keys += (groups - low) * cubes
    return keys


def statistical_outlier(cloud: Cloud, k: int, std_ratio: float) -> Cloud:
    """Remove sparse outliers: a point goes if its mean distance to its `k`
    nearest neighbours exceeds mean + `std_ratio` * std over the cloud."""
    if not (isinstance(k, (int, np.integer)) and k >= 1):
        raise WorkbookError(f"expected a whole number of neighbours >= 1, got {k}", field="outlier_k")
    if not std_ratio > 0:
        raise WorkbookError(f"expected a positive standard-deviation ratio, got {std_ratio}",
                            field="outlier_std")
    if len(cloud) <= k:
        return cloud
    _, kept = cloud.to_open3d().remove_statistical_outlier(int(k), float(std_ratio))
    return cloud.select(np.asarray(kept, dtype=np.int64))
