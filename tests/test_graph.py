"""perception's graph.components: csgraph's compiled search without its checks gives the public function's labels."""
from __future__ import annotations

import numpy as np
import pytest

from workbook.perception import _graph


def _reference(n, i, j):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


@pytest.mark.parametrize("n, m", [(1, 0), (5, 0), (50, 30), (500, 400), (3000, 6000)])
def test_components_are_csgraphs(n, m):
    rng = np.random.default_rng(n + m)
    i, j = rng.integers(0, n, m), rng.integers(0, n, m)
    i[: m // 10] = j[: m // 10]                 # self loops and repeated pairs
    got = _graph.components(n, np.r_[i, i[:5]], np.r_[j, j[:5]])
    want = _reference(n, i, j)
    assert got.dtype == want.dtype and np.array_equal(got, want)


def test_numbering_follows_each_components_lowest_node():
    # 0-3 and 1-2 joined, 4 alone: the components are numbered 0, 1, 1, 0, 2 (by their lowest nodes)
    assert _graph.components(5, np.array([3, 2]), np.array([0, 1])).tolist() == [0, 1, 1, 0, 2]


def test_without_the_compiled_search_the_public_function_runs(monkeypatch):
    rng = np.random.default_rng(7)
    i, j = rng.integers(0, 100, 80), rng.integers(0, 100, 80)
    fast = _graph.components(100, i, j)
    monkeypatch.setattr(_graph, "_search", None)
    assert np.array_equal(_graph.components(100, i, j), fast)
    assert np.array_equal(fast, _reference(100, i, j))


def test_the_compiled_search_is_in_use_on_this_scipy():
    # if SciPy moves its private routine the fallback keeps the answers, but the speed goes: say so here
    assert _graph._search is not None and _graph._trusted()


def test_the_rounds_one_way_out_graphs_chains_trees_and_cycles(rng=np.random.default_rng(3)):
    """The growing rounds give each small component one way out (comparator._merged): chains, trees and
    cycles (ties) must come out as csgraph's public function numbers them."""
    from workbook.perception._comparator import _merged
    for trial in range(300):
        n = int(rng.integers(1, 30 if trial % 2 else 600))
        a = rng.permutation(n)[:int(rng.integers(0, n + 1))]
        b = rng.integers(0, max(1, n // 5) if trial % 3 == 0 else n, len(a))   # few targets: many cycles
        a, b = a[a != b], b[a != b]
        got = _merged(n, a, b)
        assert got.dtype == np.int64 and np.array_equal(got, _reference(n, a, b))
    ring = np.arange(7)
    assert _merged(9, ring, np.roll(ring, -1)).tolist() == [0] * 7 + [1, 2]   # a cycle of 7, two alone
    assert len(_merged(0, ring[:0], ring[:0])) == 0
