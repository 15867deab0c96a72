"""The pipeline's stages, as `perception.perceive` runs them.

Each stage receives the `Neighbourhood` the one before returned and returns
a new one (neighbourhood.py says what they pass on), and each calls the
function the notebook that teaches it teaches:

* `start`: the input, checked (filters.check_cloud);
* `crop_box`: the pass-through (notebook 02; filters.crop_index);
* `remove_table`: RANSAC's plane taken away (notebook 03; segmentation.ransac_plane);
* `drop_outliers`: the statistical outlier filter (notebook 02), with each
  point's neighbours from the image grid (organised.outlier_mask) or its
  nearest points (filters.statistical_outlier);
* `join_neighbours`: the segments of the raw points (notebook 04;
  comparator.organised_segments, or clustering.grid_clusters), found before
  the voxel grid;
* `downsample`: the voxel grid (notebook 02; filters.voxel_grid), which keeps
  the components apart.

The clusters are finished, and sized, after the voxel grid (perception), and
the features' normals are the features' own stage (features.GridNormals).
All points are metres in the world frame.
"""
from __future__ import annotations

import warnings

import numpy as np

from ..geometry import Cloud
from ._clustering import grid_clusters
from ._comparator import Comparator, organised_segments
from ..base import WorkbookError
from ._filters import check_cloud, crop_index, statistical_outlier, voxel_grid
from ._neighbourhood import GRID_PAD, Neighbourhood
from ._organised import ImageNeighbours, outlier_mask
from ._plane import ransac_plane

OUTLIER_METHODS = ("pixels", "kdtree")


def outlier_method_name(method: str) -> str:
    """`method` as today's name: the outlier method 'grid' is 'pixels' since
    the clustering method of that name is another thing; the old name is
    taken, with a FutureWarning, for one release."""
    if method == "grid":
        warnings.warn("outlier_method 'grid' is now called 'pixels' (the old name goes in the next release)",
                      FutureWarning, stacklevel=3)
        return "pixels"
    return method


def start(cloud: Cloud, box=None) -> Neighbourhood:
    """The pipeline's input: an empty cloud is refused and NaN or infinite
    points are dropped (filters.check_cloud), unless a finite pass-through
    `box` ((x0, x1), (y0, y1), (z0, z1)) comes first: it drops them itself (a
    comparison with NaN is false), and `crop_box` checks the cloud only if
    it leaves fewer than 3 points."""
    if len(cloud) == 0 or box is None or not bool(np.isfinite(box).all()):
        return Neighbourhood(check_cloud(cloud, "perception"))
    return Neighbourhood(cloud, checked=False)


def crop_box(work: Neighbourhood, box) -> Neighbourhood:
    """The pass-through: the points inside `box` ((x0, x1), (y0, y1), (z0,
    z1)) stay in play; only their positions are copied (see Neighbourhood)."""
    kept = work.take(crop_index(work, box))
    if not work.checked and len(kept) < 3:
        check_cloud(work.source, "perception")   # an all-NaN cloud says so (else the next stage says what is wrong)
    return kept.but(checked=True)


def remove_table(work: Neighbourhood, distance: float, iterations: int, seed: int) -> Neighbourhood:
    """RANSAC's plane (`distance` metres, `iterations` samples, `seed`) is
    the table (kept as `table`); the points off it stay in play."""
    if len(work) < 3:
        raise WorkbookError(f"only {len(work)} points are left before RANSAC: no table to find "
                            "(check pass_x, pass_y, pass_z)", field="pass_z")
    found = ransac_plane(work, distance, iterations, seed=seed)
    return work.with_cloud(found.outliers, table=found)


def drop_outliers(work: Neighbourhood, method: str, k: int, std_ratio: float) -> Neighbourhood:
    """The statistical outlier filter: with `method` 'pixels' on an organised
    cloud, the 4 pixels beside each point are its neighbours, found here
    (the first stage to need them) and passed on with the rejects dropped;
    else ('kdtree', or a cloud off the image grid) its `k` nearest points
    (Open3D). A point goes if its distance is more than `std_ratio` standard
    deviations above the mean."""
    method = outlier_method_name(method)
    if method not in OUTLIER_METHODS:
        raise WorkbookError(f"expected pixels or kdtree, got {method!r}", field="outlier_method")
    if method == "pixels" and work.on_grid():
        neighbours = ImageNeighbours(work.cloud, GRID_PAD)   # new: drop() forgets the rejects in place
        keep = outlier_mask(neighbours, std_ratio)
        return work.with_cloud(work.cloud.select(keep), neighbours=neighbours.drop(keep))
    return work.with_cloud(statistical_outlier(work.cloud, k, std_ratio))


def join_neighbours(work: Neighbourhood, method: str, tolerance: float,
                    comparator: Comparator | None = None) -> Neighbourhood:
    """Grid clustering's first half on an organised cloud: each point's
    component, with `method` 'segment' the comparator's segments
    (comparator.organised_segments: neighbouring pixels joined only if
    distance, surface and colour agree; a cloud without its viewpoint, whose
    normals cannot face the camera, gets 'grid'), with 'grid' joining the
    points at neighbouring pixels within `tolerance` metres (the neighbours
    found already, or found here). Otherwise nothing: the k-d tree methods
    cluster after the voxel grid."""
    if method not in ("grid", "segment") or not work.on_grid():
        return work
    neighbours = work.image_neighbours()
    if method == "segment" and neighbours.cloud.viewpoint is not None:
        components = organised_segments(neighbours.cloud, comparator or Comparator(tolerance), neighbours)
    else:
        components = grid_clusters(neighbours.cloud, tolerance, neighbours)
    if neighbours.kept is not None:   # numbered as the cloud the neighbours were found on
        components = components[neighbours.kept]
    return work.but(neighbours=neighbours, components=components)


def downsample(work: Neighbourhood, leaf: float) -> Neighbourhood:
    """The voxel grid of `leaf` metres, keeping grid clustering's components
    apart; the raw points (`fine`) and their neighbours are kept for the
    features' normals."""
    fine = work.cloud
    if work.components is None:
        return work.with_cloud(voxel_grid(fine, leaf), fine=fine, neighbours=work.neighbours)
    down, components = voxel_grid(fine, leaf, work.components)
    return work.with_cloud(down, fine=fine, neighbours=work.neighbours, components=components)
