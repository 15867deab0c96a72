"""The planner's collision map: the perceived cloud as voxels, with the object being picked and its pieces told apart."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..learning import UNKNOWN
from ..recognition import JOINED, find_fragments

VOXEL = 0.02            # collision map voxel edge, metres
FINE_VOXEL = 0.01       # the voxel edge of the target's close neighbours, metres (see perception_map)
NEAR_TARGET = 0.05      # metres: a cluster this close to the target is a close neighbour


def voxelize(points: np.ndarray, size: float = VOXEL, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(M, 3) centres of the voxels of edge `size` (m) that hold at least one of
    the (N, 3) `points` (metres, world frame), on a grid with a corner at `origin`."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros((0, 3))
    origin = np.asarray(origin, float)
    return origin + (unique_cells(np.floor((points - origin) / size).astype(np.int64)) + 0.5) * size


def unique_cells(keys: np.ndarray) -> np.ndarray:
    """The distinct rows of (N, 3) int64 grid `keys`, sorted by x, then y, then z: what `np.unique(keys,
    axis=0)` gives, from one number per cell (its place in the keys' bounding block) sorted as a flat
    array, which is several times faster than sorting rows."""
    lo = keys.min(axis=0)
    span = keys.max(axis=0) - lo + 1
    code = np.unique(((keys[:, 0] - lo[0]) * span[1] + (keys[:, 1] - lo[1])) * span[2] + (keys[:, 2] - lo[2]))
    yz, z = np.divmod(code, span[2])
    x, y = np.divmod(yz, span[1])
    return np.column_stack([x + lo[0], y + lo[1], z + lo[2]])


def voxel_runs(centres: np.ndarray, size: float = VOXEL):
    """Merge voxels that follow each other along x into boxes: returns the
    boxes' (K, 3) centres and (K, 3) half extents (metres). Vectorised:
    sort by (z, y, x) and cut wherever the next voxel is not the x-neighbour."""
    centres = np.asarray(centres, float).reshape(-1, 3)
    if len(centres) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    origin = centres[0] - size / 2
    keys = np.round((centres - origin) / size - 0.5).astype(np.int64)
    keys = keys[np.lexsort((keys[:, 0], keys[:, 1], keys[:, 2]))]
    new_run = np.ones(len(keys), dtype=bool)
    new_run[1:] = ~((keys[1:, 1] == keys[:-1, 1]) & (keys[1:, 2] == keys[:-1, 2]) & (keys[1:, 0] == keys[:-1, 0] + 1))
    starts = np.flatnonzero(new_run)
    ends = np.r_[starts[1:], len(keys)] - 1
    lo, hi = origin + keys[starts] * size, origin + (keys[ends] + 1) * size
    return (lo + hi) / 2, (hi - lo) / 2


def perception_map(result, voxel: float = VOXEL, target: int | None = None, fine: float = FINE_VOXEL,
                   near: float = NEAR_TARGET):
    """The collision map's input from a perception.PerceptionResult: ({'table':
    its RANSAC inliers laid on the fitted plane, 'cluster:k': each cluster's
    points}, {'table': a grid corner on the plane}, {'cluster:k': a voxel edge
    of its own}) for `Planner.set_map`, so the table's voxels fill the layer
    just under its surface. With a `target` cluster (the one being picked),
    every cluster that comes within `near` m of it gets voxels of edge `fine`
    (m), so that a neighbour a centimetre away does not fill the gap the
    fingers go into; the others keep `voxel`. Points (N, 3) metres, world
    frame; `voxel` the map's voxel edge (m)."""
    clouds, origins, sizes = {}, {}, {}
    if result.table is not None and len(result.table.points):
        pts = result.table.points.copy()
        a, b, c, d = result.plane
        surface = -(a * pts[:, 0] + b * pts[:, 1] + d) / c       # the plane's height under each point
        pts[:, 2] = surface - voxel / 2
        clouds["table"] = pts
        origins["table"] = (0.0, 0.0, float(np.median(surface)) - voxel)
    tree = cKDTree(result.clusters[target].points) if target is not None else None
    for k, cluster in enumerate(result.clusters):
        clouds[f"cluster:{k}"] = cluster.points
        if tree is not None and k != target and np.isfinite(tree.query(cluster.points, distance_upper_bound=near)[0]).any():
            sizes[f"cluster:{k}"] = fine
    return clouds, origins, sizes


def target_pieces(clusters, target: int, label) -> tuple:
    """(the object's cluster, the fragments joined to it: cluster indices)
    for cluster `target` of `clusters`, as recognition joins them (see
    `workbook.recognition`): a small cluster beside a larger one is a piece of
    that object when it has its label or is unknown; a piece with another
    object's label is not joined and stays an obstacle (matter the hand must
    not touch). When `target` is itself a piece, its object is the target.
    Which clusters are pieces depends on their sizes and gaps alone, so
    `label` (clusters -> labels) is called only when the target has some."""
    root, fate = find_fragments(clusters, [UNKNOWN] * len(clusters), UNKNOWN)
    target = int(root[target])
    if not any(root[k] == target and fate[k] is not None for k in range(len(clusters))):
        return target, ()
    root, fate = find_fragments(clusters, label(clusters), UNKNOWN)
    return target, tuple(k for k in range(len(clusters)) if k != target and root[k] == target and fate[k] == JOINED)

