"""Organised clouds: neighbours from the image grid, no search needed.

A cloud straight from the camera is *organised*: every point came from one
pixel (`Cloud.pixels`), and the pixels around it in the image are, nearly
always, its neighbours on the surface. Looking them up is an array index; a
k-d tree has to search for them. PCL's organised filters and segmentation use the
same fact. The pipeline uses it for:

* `grid_outlier`: the statistical outlier filter with the 4 pixels beside a
  point (left, right, above, below) in place of its k nearest points. A
  speckle return lies far from every pixel beside it: a point goes if its
  distance to the nearest of them is more than `std_ratio` standard
  deviations above the cloud's mean; a point with no neighbour left goes too;
* `grid_pairs`, which the two use: every pair of points at neighbouring pixels
  and their distance; grid clustering (clustering.grid_clusters) joins the
  pairs closer than its tolerance;
* `grid_normals`: each point's surface normal from the points `step` pixels
  away along the image's rows and columns (the features' normals).

All need a cloud that has not been down-sampled (`is_organised`), of finite
points (perception drops the others first); a sub-cloud of an organised
cloud (a crop, the points off the table) still is one: its missing pixels
are simply no neighbours. The arithmetic runs a coordinate at a time on
contiguous arrays, with the cross product and the lengths written out per
axis: here that is several times faster than row-wise gathers, np.cross and
np.linalg.norm on (N, 3) arrays, and the pipeline runs it on every frame.
"""
from __future__ import annotations

import numpy as np

from .cloud import Cloud
from .errors import WorkbookError

RING = ((0, 1), (1, 0))  # right and down: each pair of 4-neighbours once (left and up are the same pairs reversed)


def is_organised(cloud: Cloud) -> bool:
    """True if every point of `cloud` came from its own pixel of an image (a
    camera cloud or a sub-cloud of one, not a voxel grid's or a fused one)."""
    return cloud.image_shape is not None and len(cloud) > 0 and int(cloud.pixels.min()) >= 0


class _Grid:
    """The points' pixels laid out in a padded window of the image: `index`
    holds the point at each pixel (-1: none); `at` the flat position of each
    point, so `index[at + offset]` is its neighbour at `offset`."""

    def __init__(self, cloud: Cloud, pad: int):
        if not is_organised(cloud):
            raise WorkbookError("expected an organised cloud (one point per image pixel, as the camera gives); "
                                "this one has been down-sampled or fused", field="cloud")
        row, col = np.divmod(cloud.pixels, cloud.image_shape[1])
        row0, col0 = row.min() - pad, col.min() - pad
        self.width = int(col.max() - col0 + pad + 1)
        height = int(row.max() - row0 + pad + 1)
        self.at = (row - row0) * self.width + (col - col0)
        self.index = np.full(height * self.width, -1, dtype=np.int64)
        self.index[self.at] = np.arange(len(cloud))

    def offset(self, drow: int, dcol: int) -> int:
        return drow * self.width + dcol

    def neighbour(self, offset: int) -> np.ndarray:
        """(N,) the point `offset` away in the image from each point (-1: none)."""
        return self.index[self.at + offset]


def grid_pairs(cloud: Cloud) -> tuple:
    """(i, j, d): every pair of points at neighbouring pixels (each pair once,
    i and j (M,) indices) and their distance d (M,) in metres. Kept with the
    cloud object, so the outlier filter and the clustering look the pairs up
    once: valid as long as its points are not changed in place (the
    pipeline never does; a new Cloud starts without them)."""
    cached = cloud.__dict__.get("_grid_pairs")
    if cached is not None:
        return cached
    grid = _Grid(cloud, 1)
    columns = [np.ascontiguousarray(cloud.points[:, a]) for a in range(3)]
    found_i, found_j, found_d = [], [], []
    for drow, dcol in RING:
        j = grid.neighbour(grid.offset(drow, dcol))
        i = np.flatnonzero(j >= 0)
        j = j[i]
        squared = np.zeros(len(i))
        for x in columns:
            step = x[j] - x[i]
            squared += step * step
        found_i.append(i)
        found_j.append(j)
        found_d.append(np.sqrt(squared))
    pairs = (np.concatenate(found_i), np.concatenate(found_j), np.concatenate(found_d))
    cloud.__dict__["_grid_pairs"] = pairs
    return pairs


def nearest_grid_distance(cloud: Cloud) -> np.ndarray:
    """(N,) metres from each point to the nearest of the points at the 4
    pixels beside it (inf if there is none)."""
    i, j, d = grid_pairs(cloud)
    nearest = np.full(len(cloud), np.inf)
    # Each pair is i's neighbour on one side and j's on the other; within one
    # pixel offset no index repeats, so each offset's block could be written
    # at once; fmin.at over all of them is as short and fast enough (fmin: a
    # NaN distance leaves the other side's minimum alone).
    np.fmin.at(nearest, i, d)
    np.fmin.at(nearest, j, d)
    return nearest


def grid_outlier(cloud: Cloud, std_ratio: float) -> Cloud:
    """Remove sparse outliers using image-grid neighbours (see the module doc).
    The kept cloud keeps the neighbour pairs among its points (grid_pairs)."""
    if not std_ratio > 0:
        raise WorkbookError(f"expected a positive standard-deviation ratio, got {std_ratio}", field="outlier_std")
    nearest = nearest_grid_distance(cloud)
    finite = np.isfinite(nearest)
    if finite.any():
        d = nearest[finite]
        finite &= nearest <= d.mean() + std_ratio * d.std()
    kept = cloud.select(finite)
    i, j, d = grid_pairs(cloud)
    both = finite[i] & finite[j]
    new_index = np.cumsum(finite) - 1
    kept.__dict__["_grid_pairs"] = (new_index[i[both]], new_index[j[both]], d[both])
    return kept


def grid_normals(cloud: Cloud, step: int = 2, radius: float = 0.02) -> np.ndarray:
    """(N, 3) unit surface normals of an organised cloud, facing its viewpoint.

    Each normal is the cross product of two tangents: across the image's
    columns (the points `step` pixels left and right) and across its rows
    (`step` pixels up and down); central differences, one-sided where one
    neighbour is missing or farther than `radius` metres (another surface).
    A point with no tangent one way or the other gets the direction to the
    camera. PCL's integral-image normals, too, take their neighbours from the image."""
    if not (isinstance(step, (int, np.integer)) and step >= 1):
        raise WorkbookError(f"expected a whole number of pixels >= 1, got {step!r}", field="normal_step")
    if not radius > 0:
        raise WorkbookError(f"expected a positive radius in metres, got {radius}", field="normal_radius")
    if cloud.viewpoint is None:
        raise WorkbookError("grid normals face the camera: the cloud needs its viewpoint", field="viewpoint")
    grid = _Grid(cloud, int(step))
    p = np.ascontiguousarray(cloud.points.T)              # (3, N): one row per axis is faster here
    r2 = float(radius) ** 2
    tangents, found = [], []
    for offset in (grid.offset(0, int(step)), grid.offset(int(step), 0)):
        total, any_side = None, None
        for sign in (1, -1):
            j = grid.neighbour(sign * offset)
            d = np.take(p, j, axis=1)                     # j = -1 reads the last point: masked out below
            d -= p
            ok = np.einsum("ij,ij->j", d, d) <= r2
            ok &= j >= 0
            d *= ok
            if total is None:
                total, any_side = d, ok
            else:
                total -= d                                # behind: p - q, so the two sides add up
                any_side |= ok
        tangents.append(total)
        found.append(any_side)
    u, v = tangents
    n = np.empty_like(p)
    np.multiply(u[1], v[2], out=n[0])
    n[0] -= u[2] * v[1]
    np.multiply(u[2], v[0], out=n[1])
    n[1] -= u[0] * v[2]
    np.multiply(u[0], v[1], out=n[2])
    n[2] -= u[1] * v[0]
    length = np.sqrt(np.einsum("ij,ij->j", n, n))
    good = found[0] & found[1] & (length > 1e-12)
    n /= np.where(good, length, 1.0)
    towards = np.asarray(cloud.viewpoint, dtype=float)[:, None] - p
    n *= np.where(np.einsum("ij,ij->j", n, towards) < 0, -1.0, 1.0)   # face the camera
    bad = np.flatnonzero(~good)
    if len(bad):
        n[:, bad] = towards[:, bad] / np.linalg.norm(towards[:, bad], axis=0)
    return n.T   # (N, 3), each column contiguous: the voxel grid averages them a column at a time
