"""Stage 4: split the objects' points into one cluster per object.

* `euclidean_clusters`: PCL's Euclidean cluster extraction. Two points are
  neighbours if they are closer than `tolerance` metres (a k-d tree finds the
  pairs: SciPy's cKDTree); clusters are the connected components of that
  neighbour graph (SciPy's csgraph), kept if their size is within
  [`min_size`, `max_size`] points.
* `grid_clusters`: the same, for an organised cloud (see organised.py), with
  the neighbours taken from the image grid instead of a k-d tree: two points
  at neighbouring pixels closer than `tolerance` metres are joined. The
  pipeline's default: it clusters the raw points before the voxel grid.
* `dbscan_clusters`: DBSCAN (Open3D): a point with at least `min_points`
  neighbours within `eps` is a core point; clusters grow from core points;
  the rest is noise (-1).

`euclidean_clusters` and `dbscan_clusters` return (N,) int labels: 0, 1, ...
for clusters, ordered by size (largest first), -1 for points in no cluster;
`grid_clusters` returns the components unfiltered, and `filter_sizes` makes
such labels of them (the pipeline filters after the voxel grid, where the
sizes are counted). `centroids` gives each cluster's mean.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..base import WorkbookError
from ._graph import components
from ._organised import ImageNeighbours
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)


def _relabel_by_size(labels: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Map component ids to 0..K-1 by decreasing size (ties: first point first);
    components not in `keep` become -1."""
    ids = np.flatnonzero(keep)
    sizes = np.bincount(labels)[ids]
    first = np.full(labels.max() + 1, len(labels))
    np.minimum.at(first, labels, np.arange(len(labels)))
    order = ids[np.lexsort((first[ids], -sizes))]
    new = np.full(labels.max() + 1, -1)
    new[order] = np.arange(len(order))
    return new[labels]


def euclidean_clusters(points: np.ndarray, tolerance: float, min_size: int = 1,
                       max_size: int | None = None) -> np.ndarray:
    """PCL-style Euclidean clustering of (N, 3) points (metres); see module doc."""
    if not tolerance > 0:
        raise WorkbookError(f"expected a positive tolerance in metres, got {tolerance}", field="cluster_tolerance")
    max_size = len(points) if max_size is None else max_size
    if min_size < 1:
        raise WorkbookError(f"expected a minimum cluster size >= 1, got {min_size}", field="cluster_min_size")
    if min_size > max_size:
        raise WorkbookError(f"the minimum cluster size ({min_size}) is above the maximum ({max_size})",
                            field="cluster_min_size")
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    # An unbalanced tree builds faster and queries as fast on clouds this size.
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(tolerance, output_type="ndarray")
    return filter_sizes(components(n, pairs[:, 0], pairs[:, 1]), min_size, max_size)


def grid_clusters(cloud, tolerance: float, neighbours=None) -> np.ndarray:
    """(N,) the connected component of each point of an organised `cloud`,
    neighbours being points at neighbouring pixels within `tolerance` metres
    (organised.ImageNeighbours; pass `neighbours` made from `cloud` to use
    them, points it dropped then being components of their own); components
    are numbered from 0, unfiltered."""
    if not tolerance > 0:
        raise WorkbookError(f"expected a positive tolerance in metres, got {tolerance}", field="cluster_tolerance")
    n = len(cloud)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    i, j, d = (neighbours.check(cloud) if neighbours is not None else ImageNeighbours(cloud)).pairs
    close = d <= tolerance
    return components(n, i[close], j[close])


def filter_sizes(components: np.ndarray, min_size: int, max_size: int) -> np.ndarray:
    """Relabel (N,) component ids 0.. as clusters ordered by size, largest
    first; components with fewer than `min_size` or more than `max_size`
    points become -1."""
    if len(components) == 0:
        return components
    sizes = np.bincount(components)
    return _relabel_by_size(components, (sizes >= min_size) & (sizes <= max_size))


def dbscan_clusters(points: np.ndarray, eps: float, min_points: int, min_size: int = 1,
                    max_size: int | None = None) -> np.ndarray:
    """DBSCAN (Open3D) of (N, 3) points, keeping clusters of `min_size` to
    `max_size` points; see module doc."""
    if not eps > 0:
        raise WorkbookError(f"expected a positive eps in metres, got {eps}", field="dbscan_eps")
    if min_points < 1:
        raise WorkbookError(f"expected min_points >= 1, got {min_points}", field="dbscan_min_points")
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=float)))
    labels = np.asarray(pcd.cluster_dbscan(float(eps), int(min_points)), dtype=np.int64)
    if (labels >= 0).any():
        clustered = labels >= 0
        sizes = np.bincount(labels[clustered])
        max_size = len(points) if max_size is None else max_size
        out = np.full(len(labels), -1)
        out[clustered] = _relabel_by_size(labels[clustered], (sizes >= min_size) & (sizes <= max_size))
        return out
    return labels


def centroids(points: np.ndarray, labels: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """(K, 3) mean point of each cluster 0..K-1 (labels -1 ignored), weighted
    by `weights` (N,) if given (see Cloud.weights)."""
    k = int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0
    mask = labels >= 0
    if not mask.all():
        kept = np.flatnonzero(mask)   # np.take: a boolean index of (N, 3) rows is several times slower
        labels, points = labels[kept], np.take(points, kept, axis=0)
        weights = None if weights is None else np.take(weights, kept)
    if weights is None:
        totals = np.bincount(labels, minlength=k).astype(float)
        sums = [np.bincount(labels, points[:, a], minlength=k) for a in range(3)]
    else:
        w = np.asarray(weights, dtype=float)
        totals = np.bincount(labels, w, minlength=k)
        sums = [np.bincount(labels, points[:, a] * w, minlength=k) for a in range(3)]
    return np.stack(sums, axis=1) / np.maximum(totals, 1e-12)[:, None]
