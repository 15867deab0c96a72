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


def _organised(rng, h=40, w=50, holes=0.2):
    """A random organised cloud (a noisy plane seen from above) with `holes` of its pixels missing."""
    from workbook.geometry import Cloud
    pixels = np.flatnonzero(rng.random(h * w) > holes)
    row, col = np.divmod(pixels, w)
    points = np.stack([col * 0.003, row * 0.003, 1.0 + rng.normal(0, 0.001, len(pixels))], axis=1)
    return Cloud(points, rng.random((len(pixels), 3)), pixels=pixels, image_shape=(h, w), viewpoint=np.zeros(3))


@pytest.mark.parametrize("seed", range(6))
def test_line_components_are_the_joined_pairs_components(seed):
    from workbook.perception import ImageNeighbours
    rng = np.random.default_rng(seed)
    cloud = _organised(rng, holes=0.1 * seed)
    neighbours = ImageNeighbours(cloud, 2)
    if seed % 2:
        neighbours.drop(rng.random(len(cloud)) < 0.9)
    i, j, _ = neighbours.pairs
    joined = rng.random(len(i)) < (0.3 + 0.1 * seed)
    got = _graph.line_components(len(cloud), i, j, joined, neighbours.lines)
    want = _reference(len(cloud), i[joined], j[joined])
    assert got.dtype == want.dtype and np.array_equal(got, want)


def test_the_comparator_s_segments_are_the_same_with_and_without_the_lines():
    from workbook.perception import Comparator, ImageNeighbours
    rng = np.random.default_rng(11)
    cloud = _organised(rng, holes=0.15)
    neighbours = ImageNeighbours(cloud, 2)
    i, j, d = neighbours.pairs
    joined = rng.random(len(i)) < 0.6
    for t in (Comparator(), Comparator(seam_pairs=0), Comparator(min_points=5)):
        lab = rng.random((len(cloud), 3)) * [100, 60, 60]
        plain_joined, plain_comp = t.seams(len(cloud), i, j, joined, lab)
        lined_joined, lined_comp = t.seams(len(cloud), i, j, joined, lab, lines=neighbours.lines)
        assert np.array_equal(plain_joined, lined_joined)
        assert (plain_comp is None and lined_comp is None) or np.array_equal(plain_comp, lined_comp)
        plain = t.segments(len(cloud), i, j, d, plain_joined, comp=plain_comp)
        lined = t.segments(len(cloud), i, j, d, lined_joined, comp=lined_comp, lines=neighbours.lines)
        assert plain.dtype == lined.dtype and np.array_equal(plain, lined)
        assert np.array_equal(t.segments(len(cloud), i, j, d, joined), t.segments(len(cloud), i, j, d, joined,
                                                                                   lines=neighbours.lines))
