"""Stage 2: filters that make a raw cloud smaller and cleaner.

Each filter takes a `Cloud` and returns a new `Cloud` (points, colours,
ground-truth labels and source pixels stay together):

* `pass_through`: keep the points whose coordinate on one axis lies in a range
  (a vectorised mask; metres, world frame);
* `voxel_grid`: one point per cube of side `leaf` metres (Open3D; the point is
  the centroid of the cube's points, its weight their number);
* `statistical_outlier`: drop points whose mean distance to their `k`
  neighbours is more than `std_ratio` standard deviations above the cloud's
  mean (Open3D).
"""
from __future__ import annotations

import numpy as np

from .cloud import Cloud
from .errors import WorkbookError

AXES = {"x": 0, "y": 1, "z": 2}


def check_cloud(cloud: Cloud, stage: str) -> Cloud:
    """Refuse an empty or all-NaN cloud; drop the NaN points of a partly NaN one."""
    if len(cloud) == 0:
        raise WorkbookError(f"the cloud is empty: {stage} needs points", field="cloud")
    if np.isfinite(cloud.points).all():  # the usual case, and a fast contiguous check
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
    """Pass-through on the three axes at once: `box` = ((x0, x1), (y0, y1), (z0, z1)).
    The z range goes first, since on a tabletop it rejects the most points."""
    for (low, high), axis in zip(box, AXES):
        if not low <= high:
            raise WorkbookError(f"the range of the {axis} pass-through is empty: {low} > {high}",
                                field=f"pass_{axis}")
    (x0, x1), (y0, y1), (z0, z1) = box
    z = cloud.points[:, 2]
    keep = np.flatnonzero((z >= z0) & (z <= z1))
    sub = np.take(cloud.points, keep, axis=0)
    keep = keep[(sub[:, 0] >= x0) & (sub[:, 0] <= x1) & (sub[:, 1] >= y0) & (sub[:, 1] <= y1)]
    return cloud.select(keep)


def voxel_grid(cloud: Cloud, leaf: float) -> Cloud:
    """Down-sample to one point per `leaf`-metre cube (Open3D's voxel grid).

    Each new point is the centroid of its cube's points. It keeps the
    ground-truth label and pixel of the cube's first point, and its weight
    is the sum of theirs, so weighted centroids stay those of the raw cloud.
    """
    if not leaf > 0:
        raise WorkbookError(f"expected a positive leaf size in metres, got {leaf}", field="leaf")
    if len(cloud) == 0:
        return cloud
    down = cloud.to_open3d().voxel_down_sample(float(leaf))
    points = np.asarray(down.points)
    # Open3D's voxels start half a leaf below the cloud's minimum; a voxel's
    # centroid lies inside it, so the integer key of the centroid names it.
    origin = cloud.points.min(axis=0) - leaf / 2
    keys_in = _voxel_keys(cloud.points, origin, leaf)
    order = np.argsort(keys_in)
    sorted_keys = keys_in[order]
    starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])
    unique_keys = sorted_keys[starts]
    weights = np.add.reduceat(cloud.weights[order], starts)
    pos = np.searchsorted(unique_keys, _voxel_keys(points, origin, leaf))
    pos = np.minimum(pos, len(unique_keys) - 1)
    first = order[starts[pos]]
    return Cloud(points, np.asarray(down.colors), cloud.labels[first], cloud.pixels[first], list(cloud.names),
                 cloud.image_shape, weights[pos], cloud.viewpoint)


def _voxel_keys(points, origin, leaf) -> np.ndarray:
    """One int64 per point naming its voxel (21 bits per axis)."""
    ijk = np.floor((points - origin) / leaf).astype(np.int64)
    ijk = np.clip(ijk, 0, (1 << 21) - 1)
    return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]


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
