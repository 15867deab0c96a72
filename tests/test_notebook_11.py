"""Notebook 11 (designed features against learned ones): the grid featuriser
and the network it teaches, and the notebook's claims.

The claims are registered in tests/test_notebook_claims.py's CLAIMS table
(that file imports this one), so the notebook's one run per mode, there in
quick mode and in tests/test_notebook_execution.py in full mode, checks them
at the cell where the prose states them."""
import numpy as np
import pytest

from test_notebook_claims import CLAIMS, Claim
from workbook.learning import (grid_cells, grid_features, held_out_growth, make_learner, make_model,
                               occupancy_colour_grid)

STEM = "11_learned_features"
TABLE = 'print(f"{label:34s}" + "".join(f"{cell(results[name], contenders[name][0]):>17s}" for name in results))'
D, L = "results['designed + SVM']", "results['grid + network']"

CLAIMS[STEM] = [
    Claim('print("the same occupancy as the package\'s:", np.allclose(occupancy, package[0]))',
          'np.allclose(occupancy, package[0]) and np.isclose(occupancy.sum(), 1.0)',
          "the cell's occupancy grid is the package's"),
    Claim('print("the same occupancy as the package\'s:", np.allclose(occupancy, package[0]))',
          'learning.grid_features([soap], cells).shape[1] == 4 * cells ** 3 == 6 * designed.shape[1]',
          '4 x 216 = 864 numbers, six times as many as the designed features'),
    Claim(TABLE, f"{D}['cv'] >= {L}['cv'] + 0.3", 'the designed features win on the floating views by 30 points or more'),
    Claim(TABLE, f"{D}['gap'] >= {L}['gap'] + 0.3", 'and on the table views after training on floating ones'),
    Claim(TABLE, f"{L}['cv_table'] >= {L}['cv'] + 0.2",
          "the network does far better on table views, whose poses repeat, than on floating ones"),
    Claim(TABLE, f"{D}['cv'] - {D}['gap'] <= 0.05 and {L}['gap'] > {L}['cv']",
          "the SVM loses little going from floating views to the table, the network does better there"),
    Claim(TABLE, f"{D}['growth'][sizes[-1]] >= 0.95", 'the designed features need few views'),
    Claim(TABLE, f"all({D}['growth'][n] >= {L}['growth'][n] + 0.2 for n in sizes)",
          'the designed features lead at every number of training views'),
    Claim(TABLE, f"{L}['growth'][sizes[-1]] >= {L}['growth'][sizes[0]] + 0.2",
          'the network gains with more views', mode="full"),
    Claim(TABLE, f"learning.off_diagonal({D}['raw']) == learning.look_alike_errors({D}['raw'], names)",
          "every mistake of the designed features is a look-alike's"),
    Claim(TABLE, f"learning.look_alike_errors({L}['raw'], names) < learning.off_diagonal({L}['raw']) / 2",
          "most of the network's mistakes are not between look-alikes"),
    Claim(TABLE, f"all(np.count_nonzero(row) >= 3 for row in {L}['raw'])",
          "every row of the network's confusion matrix is spread over several columns", mode="full"),
]


def _box(n=500, extent=(0.1, 0.06, 0.03), seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, 1, (n, 3)) * extent + (0.6, 0.0, 0.7), rng.uniform(0, 1, (n, 3))


def test_the_occupancy_is_the_share_of_points_and_the_colour_their_mean_in_each_cell():
    points, colors = _box()
    grid = occupancy_colour_grid(points, colors, 4)
    assert grid.shape == (4, 4, 4, 4) and np.isclose(grid[0].sum(), 1.0)
    flat = grid_cells(points, 4)
    for cell in np.unique(flat):                         # one cell at a time, against a mask of its points
        mine = flat == cell
        i, j, k = np.unravel_index(cell, (4, 4, 4))
        assert np.isclose(grid[0, i, j, k], mine.mean())
        assert np.allclose(grid[1:, i, j, k], colors[mine].mean(axis=0))
    assert np.all(grid[1:][:, grid[0] == 0] == 0)        # empty cells hold no colour


def test_the_grid_fills_the_longest_side_and_keeps_the_proportions():
    points, colors = _box(extent=(0.2, 0.045, 0.045))
    occupied = occupancy_colour_grid(points, colors, 8)[0] > 0
    used = [np.flatnonzero(occupied.any(axis=tuple(a for a in range(3) if a != axis))) for axis in range(3)]
    assert used[0].tolist() == list(range(8))           # x, the longest side, spans every cell
    assert used[1].tolist() == used[2].tolist() == [3, 4]   # y and z: under a quarter of it, about the middle


def test_the_grid_ignores_where_the_cluster_is_and_its_size_but_not_how_it_is_turned():
    points, colors = _box()
    grid = occupancy_colour_grid(points, colors, 6)
    assert np.allclose(occupancy_colour_grid(points * 2.5 + (1.0, -3.0, 0.2), colors, 6), grid)
    turned = points[:, [1, 0, 2]] * (-1, 1, 1)          # a quarter turn about z
    assert not np.allclose(occupancy_colour_grid(turned, colors, 6), grid)


def test_one_point_lands_in_the_middle_cell_and_bad_input_is_refused():
    grid = occupancy_colour_grid(np.array([[0.5, 0.2, 0.7]]), np.array([[0.1, 0.2, 0.3]]), 3)
    assert grid[0, 1, 1, 1] == 1.0 and np.allclose(grid[1:, 1, 1, 1], (0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match="shape"):
        grid_cells(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="one RGB colour per point"):
        occupancy_colour_grid(np.zeros((5, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="at least one cell"):
        grid_cells(np.zeros((5, 3)), 0)


class _Cluster:
    def __init__(self, points, colors):
        self.points, self.colors = points, colors


def _two_shapes(views=12):
    """Views of a long red bar and a flat blue plate, each a little different."""
    clusters, labels = [], []
    for v in range(views):
        for label, extent, colour in ((0, (0.2, 0.03, 0.03), (0.8, 0.1, 0.1)), (1, (0.12, 0.12, 0.01), (0.1, 0.2, 0.8))):
            points, _ = _box(300, extent, seed=100 * v + label)
            colors = np.clip(np.asarray(colour) + np.random.default_rng(v).normal(0, 0.05, (300, 3)), 0, 1)
            clusters.append(_Cluster(points, colors))
            labels.append(label)
    return clusters, np.array(labels)


def test_the_network_learns_two_shapes_from_their_grids_the_same_way_every_time():
    clusters, y = _two_shapes()
    X = grid_features(clusters, 4)
    assert X.shape == (len(clusters), 4 * 4 ** 3)
    growth = held_out_growth(make_learner, X, y, (2, 8), held_out=4)
    assert growth[8] == 1.0
    again = make_learner(seed=0).fit(X[:16], y[:16]).predict_proba(X[16:])
    assert np.array_equal(make_learner(seed=0).fit(X[:16], y[:16]).predict_proba(X[16:]), again)


def test_held_out_growth_refuses_more_views_than_there_are():
    clusters, y = _two_shapes(views=6)
    with pytest.raises(ValueError, match="need 8"):
        held_out_growth(lambda: make_model("linear", 1.0), grid_features(clusters, 3), y, (4, 6), held_out=2)
