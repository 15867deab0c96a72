"""Connected components of a graph given as pairs of nodes, through SciPy's compiled routine.

`components(n, i, j)` is what `scipy.sparse.csgraph.connected_components`
gives for the undirected graph of n nodes and the edges (i[m], j[m]):
each node's component, numbered in the order of each component's lowest
node (int32, as SciPy returns it). The public function checks and converts
its sparse matrix three times over (and transposes it) before the compiled
search runs; on a frame's 17 000 points that cost more than the search.
Here the graph and its transpose are built directly in the compressed
form the search reads (two stable sorts by node), and the search is
csgraph's own `_connected_components_undirected`. That routine is private
to SciPy, so it is used only if this SciPy has it and it gives the public
function's labels on a test graph at import; otherwise the public function
runs (same labels, slower).
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

try:
    from scipy.sparse.csgraph._traversal import _connected_components_undirected as _search
except ImportError:    # another SciPy: the public function
    _search = None


def _compressed(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple:
    """(indices, indptr), int32: the edges (rows[m], cols[m]) sorted by row
    (stably), as a CSR matrix of n rows holds them."""
    order = np.argsort(rows, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return np.ascontiguousarray(cols[order], dtype=np.int32), indptr


def public_components(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(n,) int32 the same, from SciPy's public `connected_components` (the reference)."""
    graph = csr_matrix((np.ones(len(i)), (np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))),
                       shape=(n, n))
    return connected_components(graph, directed=False)[1]


def components(n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(n,) int32 the connected component of each of n nodes joined by the
    pairs (i, j) (any order, repeats allowed), numbered in the order of each
    component's lowest node."""
    i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
    if _search is None or n >= 2 ** 31 - 1:
        return public_components(n, i, j)
    labels = np.empty(n, dtype=np.int32)
    _search(*_compressed(n, i, j), *_compressed(n, j, i), labels)
    return labels


def line_components(n: int, i: np.ndarray, j: np.ndarray, joined: np.ndarray, lines) -> np.ndarray:
    """(n,) int32 what components(n, i[joined], j[joined]) gives, for pairs
    that come in runs (`lines`, slices of i and j) along each of which every
    node is some pair's i at most once and some pair's j at most once (an
    image grid's neighbours, organised.ImageNeighbours): each node then has
    one way out and one way in per run, so the compressed graph and its
    transpose are a slot per node and run (the node itself where its pair is
    not joined: a loop, which joins nothing), written without a sort or a
    compaction of the pairs."""
    if _search is None or len(lines) * n >= 2 ** 31 - 1:
        return components(n, i[joined], j[joined])
    k = len(lines)
    own = np.arange(n, dtype=np.int32)
    ahead, behind = np.empty((n, k), dtype=np.int32), np.empty((n, k), dtype=np.int32)
    ahead[:] = own[:, None]
    behind[:] = own[:, None]
    to, back = np.where(joined, j, i), np.where(joined, i, j)
    for c, line in enumerate(lines):
        ahead[i[line], c] = to[line]
        behind[j[line], c] = back[line]
    indptr = np.arange(0, k * n + 1, k, dtype=np.int32)
    labels = np.empty(n, dtype=np.int32)
    _search(ahead.ravel(), indptr, behind.ravel(), indptr, labels)
    return labels


def _trusted() -> bool:
    """True if the compiled search gives the public function's labels on a random test graph."""
    rng = np.random.default_rng(0)
    n = 200
    i, j = rng.integers(0, n, 150), rng.integers(0, n, 150)
    try:
        return bool(np.array_equal(components(n, i, j), public_components(n, i, j)))
    except Exception:   # a private routine with another signature: fall back to the public one
        return False


if _search is not None and not _trusted():
    _search = None
