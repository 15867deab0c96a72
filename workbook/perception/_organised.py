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
* grid clustering (clustering.grid_clusters), which joins the points at
  neighbouring pixels closer than its tolerance;
* `grid_normals`: each point's surface normal from the points `step` pixels
  away along the image's rows and columns (the features' normals).

`ImageNeighbours` finds a cloud's neighbours in the image once (every pair
of points at neighbouring pixels and their distance) for all three: the
pipeline makes one for the points off the table, and after the outlier
filter it `drop`s the points that filter removed instead of looking again.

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

from ..geometry import Cloud
from ..base import WorkbookError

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
        self.pad = pad
        self.image_width = cloud.image_shape[1]
        row, col = np.divmod(cloud.pixels, self.image_width)
        row0, col0 = row.min() - pad, col.min() - pad
        self.row0, self.col0 = row0, col0
        self.width = int(col.max() - col0 + pad + 1)
        height = int(row.max() - row0 + pad + 1)
        self.at = (row - row0) * self.width + (col - col0)
        self.index = np.full(height * self.width, -1, dtype=np.int64)
        self.index[self.at] = np.arange(len(cloud))

    def offset(self, drow: int, dcol: int) -> int:
        return drow * self.width + dcol

    def points_at(self, pixels: np.ndarray) -> np.ndarray:
        """(M,) the point at each of (M,) pixels, flat indices into the image (-1: no point there)."""
        row, col = np.divmod(np.asarray(pixels), self.image_width)
        row, col = row - self.row0, col - self.col0
        inside = (row >= 0) & (row < len(self.index) // self.width) & (col >= 0) & (col < self.width)
        return np.where(inside, self.index[np.where(inside, row * self.width + col, 0)], -1)

    def neighbour(self, offset: int) -> np.ndarray:
        """(N,) the point `offset` away in the image from each point (-1: none)."""
        return self.index[self.at + offset]


class ImageNeighbours:
    """The neighbours of each point of an organised `cloud` in its image,
    found once. `pairs` = (i, j, d): every pair of points at neighbouring
    pixels (right and down, so each pair once; i, j (M,) indices into the
    cloud) and their distance d (M,) in metres, found on first use; those
    along each direction of RING come together, `pairs[.][lines[k]]`. `pad`:
    how many pixels away neighbours may be looked up (grid_normals needs its
    `step`).

    `drop(keep)` forgets the points outside `keep` (the outlier filter's
    rejects): they are nobody's neighbour afterwards, so the clustering and
    the normals of the others come out as they would on `cloud.select(keep)`,
    still numbered as in `cloud`."""

    def __init__(self, cloud: Cloud, pad: int = 1):
        self.cloud = cloud
        self.grid = _Grid(cloud, max(1, int(pad)))
        self.columns = np.ascontiguousarray(cloud.points.T)   # (3, N) metres
        self.kept = None                                       # (N,) bool after drop, else None (all)
        self._pairs = None
        self._steps = None                                     # (3, M) with the pairs
        self._bounds = None                                    # where each direction's pairs begin and end

    @property
    def pairs(self) -> tuple:
        if self._pairs is None:
            self._find_pairs()
        return self._pairs

    @property
    def steps(self) -> np.ndarray:
        """(3, M) metres: x, y and z of points[j] - points[i] for each pair of
        `pairs` (rows contiguous), found with the pairs' distances, so that the
        comparator's tests read them instead of gathering the points again."""
        if self._pairs is None:
            self._find_pairs()
        return self._steps

    def _find_pairs(self):
        """Every pair at neighbouring pixels along RING, its steps and distance, each coordinate once."""
        found = []
        for drow, dcol in RING:
            j = self.grid.neighbour(self.grid.offset(drow, dcol))
            i = np.flatnonzero(j >= 0)
            found.append((i, j[i]))
        self._bounds = np.cumsum([0] + [len(i) for i, _ in found])
        steps = np.empty((3, int(self._bounds[-1])))
        squared = np.zeros(steps.shape[1])
        for (i, j), a, b in zip(found, self._bounds[:-1], self._bounds[1:]):
            for x, step in zip(self.columns, steps[:, a:b]):
                np.subtract(x[j], x[i], out=step)
        for step in steps:
            squared += step * step
        self._steps = steps
        self._pairs = (np.concatenate([i for i, _ in found]), np.concatenate([j for _, j in found]),
                       np.sqrt(squared))

    @property
    def lines(self) -> tuple:
        """One slice of `pairs` per direction of RING: the pairs along it (each direction's come together)."""
        self.pairs                                             # found first, with their bounds
        return tuple(slice(int(a), int(b)) for a, b in zip(self._bounds[:-1], self._bounds[1:]))

    def __len__(self) -> int:
        return len(self.cloud)

    def check(self, cloud: Cloud, pad: int = 1) -> "ImageNeighbours":
        """These neighbours, if they are `cloud`'s and look `pad` pixels away; else WorkbookError."""
        if self.cloud is not cloud:
            raise WorkbookError("these image neighbours were made for another cloud", field="neighbours")
        if self.grid.pad < pad:
            raise WorkbookError(f"these image neighbours look {self.grid.pad} pixels away, not {pad}: make them "
                                f"with ImageNeighbours(cloud, pad={pad})", field="neighbours")
        return self

    def reaching(self, pad: int) -> "ImageNeighbours":
        """These neighbours if they look `pad` pixels away; else the same ones
        (the same dropped points) on a grid laid out with room for `pad`."""
        if self.grid.pad >= pad:
            return self
        wider = ImageNeighbours(self.cloud, pad)
        wider._pairs, wider._steps, wider._bounds = self._pairs, self._steps, self._bounds
        if self.kept is not None:
            wider.grid.index[wider.grid.at[~self.kept]] = -1
            wider.kept = self.kept
        return wider

    def nearest(self) -> np.ndarray:
        """(N,) metres from each point to the nearest of the points at the 4
        pixels beside it (inf if there is none)."""
        i, j, d = self.pairs
        nearest = np.full(len(self), np.inf)
        # Each pair is i's neighbour on one side and j's on the other; along one direction a point is
        # some pair's i at most once and some pair's j at most once, so a gather and a scatter per
        # side do what np.fmin.at does, several times faster. fmin: a NaN distance leaves the other
        # side's minimum alone.
        for line in self.lines:
            for end in (i[line], j[line]):
                nearest[end] = np.fmin(nearest[end], d[line])
        return nearest

    def drop(self, keep: np.ndarray) -> "ImageNeighbours":
        """Forget the points where (N,) bool `keep` is False (see the class doc)."""
        keep = np.asarray(keep)
        if keep.dtype != bool or keep.shape != (len(self),):
            raise WorkbookError(f"expected a boolean mask of {len(self)} points, got {keep.dtype} {keep.shape}",
                                field="keep")
        self.grid.index[self.grid.at[~keep]] = -1
        i, j, d = self.pairs
        both = keep[i] & keep[j]
        self._pairs = (i[both], j[both], d[both])
        self._steps = np.compress(both, self._steps, axis=1)   # rows stay contiguous (self._steps[:, both] would not)
        self._bounds = np.array([np.count_nonzero(both[:end]) for end in self._bounds])   # kept pairs before each
        self.kept = keep if self.kept is None else self.kept & keep
        return self


def outlier_mask(neighbours: ImageNeighbours, std_ratio: float) -> np.ndarray:
    """(N,) True for the points the grid outlier filter keeps (see the module doc)."""
    if not std_ratio > 0:
        raise WorkbookError(f"expected a positive standard-deviation ratio, got {std_ratio}", field="outlier_std")
    nearest = neighbours.nearest()
    keep = np.isfinite(nearest)
    if keep.any():
        d = nearest[keep]
        keep &= nearest <= d.mean() + std_ratio * d.std()
    return keep


def grid_outlier(cloud: Cloud, std_ratio: float) -> Cloud:
    """Remove sparse outliers using image-grid neighbours (see the module doc)."""
    return cloud.select(outlier_mask(ImageNeighbours(cloud), std_ratio))


def grid_normals(cloud: Cloud, step: int = 2, radius: float = 0.02,
                 neighbours: ImageNeighbours | None = None, which: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) unit surface normals of an organised cloud, facing its viewpoint.

    Each normal is the cross product of two tangents: across the image's
    columns (the points `step` pixels left and right) and across its rows
    (`step` pixels up and down); central differences, one-sided where one
    neighbour is missing or farther than `radius` metres (another surface).
    A point with no tangent one way or the other gets the direction to the
    camera. PCL's integral-image normals, too, take their neighbours from the image.

    Returns (N, 3) for every point of `cloud`; with `neighbours` (made from
    `cloud` with pad >= step) that have dropped points, (M, 3) for the M
    kept points only, in order; with `which` (M,) indices into `cloud`, (M,
    3) for those points (their neighbours still the kept points only), and
    with `which` slice(None), (N, 3) for every point."""
    if not (isinstance(step, (int, np.integer)) and step >= 1):
        raise WorkbookError(f"expected a whole number of pixels >= 1, got {step!r}", field="normal_step")
    if not radius > 0:
        raise WorkbookError(f"expected a positive radius in metres, got {radius}", field="normal_radius")
    if cloud.viewpoint is None:
        raise WorkbookError("grid normals face the camera: the cloud needs its viewpoint", field="viewpoint")
    if neighbours is None:
        neighbours = ImageNeighbours(cloud, int(step))
    neighbours.check(cloud, int(step))
    grid, p = neighbours.grid, neighbours.columns
    at = grid.at
    if isinstance(which, slice) and which == slice(None):
        which = None                                      # every point, read in place (no copy)
    elif which is None and neighbours.kept is not None:
        which = np.flatnonzero(neighbours.kept)
    if which is not None:
        which = np.asarray(which, dtype=np.int64)
        if len(which) and not (which.min() >= 0 and which.max() < len(cloud)):
            raise WorkbookError(f"expected indices of the cloud's {len(cloud)} points, got some from "
                                f"{which.min()} to {which.max()}", field="which")
        at, p = at[which], np.take(p, which, axis=1)
    r2 = float(radius) ** 2
    tangents, found = [], []
    for offset in (grid.offset(0, int(step)), grid.offset(int(step), 0)):
        total, any_side = None, None
        for sign in (1, -1):
            j = grid.index[at + sign * offset]
            d = np.take(neighbours.columns, j, axis=1)    # j = -1 reads the last point: masked out below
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
    return n.T   # (N, 3) without a copy: each column contiguous
