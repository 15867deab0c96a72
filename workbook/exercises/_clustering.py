"""Notebook 04: Euclidean clustering with the library: the k-d tree's
neighbour pairs, SciPy's connected components, then the size filter."""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..perception import euclidean_clusters
from ._core import case_seed, ExerciseFailed, as_array, passed, refuse_reference, solutions_for

TOLERANCE, MIN_SIZE, MAX_SIZE = 0.01, 10, 500


def _blob(rng, corner, shape, spacing):
    """Points on a jittered grid of `shape` (i, j, k) cells `spacing` m apart."""
    idx = np.indices(shape).reshape(3, -1).T
    return np.asarray(corner) + idx * spacing + rng.uniform(-0.05, 0.05, idx.shape) * spacing


def _cluster_case(seed: int):
    """Grid blobs of known sizes (m, tolerance 1 cm): 384, 100 and 50 points
    (the 50 a gap of 1.5 tolerances from the 100), exactly MIN_SIZE (10) and
    exactly MAX_SIZE (500), 8 (too few), 648 (too many), a chain of 30 points
    0.8 tolerance apart, and 20 isolated points."""
    rng = np.random.default_rng(case_seed(seed))
    s = 0.6 * TOLERANCE
    parts = [
        _blob(rng, (0.0, 0.0, 0.0), (8, 8, 6), 0.4 * TOLERANCE),     # dense: holds together at tolerance / 2
        _blob(rng, (0.3, 0.0, 0.0), (5, 5, 4), s),
        _blob(rng, (0.3 + 4 * s + 1.5 * TOLERANCE, 0.0, 0.0), (5, 5, 2), s),
        _blob(rng, (0.0, 0.3, 0.0), (2, 5, 1), s),
        _blob(rng, (0.3, 0.3, 0.0), (10, 10, 5), s),
        _blob(rng, (0.0, 0.6, 0.0), (2, 2, 2), s),
        _blob(rng, (0.3, 0.6, 0.0), (9, 9, 8), s),
        np.column_stack([0.8 * TOLERANCE * np.arange(30), np.full(30, 0.9), np.zeros(30)]),
        rng.uniform(0, 1, (20, 3)) * [0.5, 0.2, 0.2] + [0.0, 1.2, 0.0] + np.arange(20)[:, None] * [0, 0, 0.05],
    ]
    points = np.concatenate(parts)
    return points[rng.permutation(len(points))]


def _components(points, tolerance):
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(points),) * 2)
    return connected_components(graph, directed=False)[1]


def _filtered(comp, keep_size):
    sizes = np.bincount(comp)
    keep = keep_size(sizes)
    new = np.full(len(sizes), -1)
    new[keep] = np.arange(int(keep.sum()))
    return new[comp]


def same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two (N,) labellings give the same clusters (any numbering) and
    the same points in none (-1)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or not np.array_equal(a < 0, b < 0):
        return False
    a, b = a[a >= 0], b[b >= 0]
    pairs = np.unique(np.column_stack([a, b]), axis=0) if len(a) else np.zeros((0, 2))
    return len(pairs) == len(np.unique(a)) == len(np.unique(b))


def _splits(got: np.ndarray, components: np.ndarray) -> bool:
    """Whether every cluster of `got` lies inside one cluster of the
    unfiltered components behind `expected`, and there are more of them: the
    objects fell apart."""
    kept = got >= 0
    if not kept.any():
        return False
    pairs = np.unique(np.column_stack([got[kept], components[kept]]), axis=0)
    return bool(len(pairs) == len(np.unique(got[kept])) and len(pairs) > len(np.unique(components[kept])))


def _mistakes(points, tol, lo, hi):
    comp = _components(points, tol)
    sizes_ok = lambda s: (s >= lo) & (s <= hi)
    zero_based = _filtered(comp, sizes_ok) + 1            # kept clusters 1..K, the rest 0
    return [
        ("no_size_filter", comp,
         "filter the clusters by size: those with fewer than min_size or more than max_size points get -1"),
        ("no_min_size", _filtered(comp, lambda s: s <= hi),
         "drop the clusters smaller than min_size too (label their points -1)"),
        ("no_max_size", _filtered(comp, lambda s: s >= lo),
         "drop the clusters larger than max_size too (label their points -1)"),
        ("exclusive_sizes", _filtered(comp, lambda s: (s > lo) & (s < hi)),
         "a cluster of exactly min_size or max_size points is kept: the bounds are inclusive"),
        ("tolerance_halved", _filtered(_components(points, tol / 2), sizes_ok),
         "tolerance is the largest distance between neighbours: query_pairs(tolerance), not tolerance / 2"),
        ("tolerance_doubled", _filtered(_components(points, 2 * tol), sizes_ok),
         "join points closer than tolerance, not 2 * tolerance"),
        ("squared_tolerance", _filtered(_components(points, tol ** 2), sizes_ok),
         "compare distances with tolerance, not with tolerance ** 2 (query_pairs takes a distance)"),
        ("no_noise_label", zero_based,
         "points in no kept cluster get -1, and the clusters are numbered from 0 (0 is a cluster)"),
    ]


def grade_cluster_labels(fn) -> bool:
    """Grade a learner's `fn(points, tolerance, min_size, max_size) -> (N,)`
    int labels of (N, 3) points (metres): the connected components of the
    graph joining points closer than `tolerance`, kept if they hold
    min_size..max_size points (inclusive), numbered 0, 1, ... in any order;
    -1 for the points of no kept cluster (see
    `workbook.perception.euclidean_clusters`)."""
    refuse_reference(fn, euclidean_clusters, *solutions_for("euclidean_clusters"))
    for seed in (0, 1):
        points = _cluster_case(seed)
        expected = euclidean_clusters(points, TOLERANCE, MIN_SIZE, MAX_SIZE)
        out = fn(points.copy(), TOLERANCE, MIN_SIZE, MAX_SIZE)
        if isinstance(out, (list, tuple)) and out and not np.isscalar(out[0]):
            raise ExerciseFailed("return one label per point ((N,) ints), not a list of clusters",
                                 "list_of_clusters")
        got = as_array(out, "(N,) int labels", dtype=None)
        if got.shape != (len(points),):
            raise ExerciseFailed(f"expected one label per point ({len(points)}), got shape {got.shape}",
                                 "wrong_length")
        if not np.issubdtype(got.dtype, np.integer):
            raise ExerciseFailed(f"labels are integers (-1, 0, 1, ...), got dtype {got.dtype}", "not_int")
        if same_partition(got, expected):
            continue
        for mistake, wrong, hint in _mistakes(points, TOLERANCE, MIN_SIZE, MAX_SIZE):
            if same_partition(got, wrong):
                raise ExerciseFailed(hint, mistake)
        if _splits(got, _components(points, TOLERANCE)):
            raise ExerciseFailed("your clusters split objects: grow each cluster, the neighbours of a neighbour "
                                 "belong to it too (connected components of the neighbour graph, not one ball "
                                 "around a seed)", "clusters_split")
        n_exp, n_got = int(expected.max()) + 1, len(np.unique(got[got >= 0]))
        raise ExerciseFailed(f"expected {n_exp} clusters and {int((expected < 0).sum())} unclustered points, "
                             f"got {n_got} clusters and {int((got < 0).sum())} unclustered", "other")
    return passed(fn, "blobs of known sizes, a chain, isolated points, two seeds")
