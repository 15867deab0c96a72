"""Features learned rather than designed: each cluster as a fixed-size grid of occupancy and mean colour, and the small neural network of notebook 11 that learns from it.

A cluster's points are centred on the middle of their bounding box and
scaled by its longest side, so that the cluster fills a cube of `cells`
cells along that side (the other sides keep their proportions). Each cell
holds the fraction of the cluster's points that fall in it (the occupancy)
and their mean RGB colour (zeros for an empty cell). Nothing in the grid is
chosen for the objects at hand: which cells and colours matter is left to
the classifier, scikit-learn's `MLPClassifier` (one hidden layer, fixed
seed), which weighs all `4 * cells ** 3` numbers at once.
"""
from __future__ import annotations

import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

GRID_CELLS = 6          # cells along the cluster's longest side: 6 ** 3 = 216 cells, 864 numbers
HIDDEN = (64,)          # the network's one hidden layer
ALPHA = 1e-2            # its L2 penalty on the weights
MAX_ITER = 300          # Adam's passes over the training views


def grid_cells(points, cells: int = GRID_CELLS) -> np.ndarray:
    """(N,) the flat index (x * cells**2 + y * cells + z) of the cell each of
    the (N, 3) `points` falls in, once the cluster is centred on its box's
    middle and scaled by the box's longest side; the far faces belong to the
    last cells."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"expected (N, 3) points with N > 0, got an array of shape {points.shape}")
    if int(cells) < 1:
        raise ValueError(f"a grid needs at least one cell a side, got cells={cells}")
    lo, hi = points.min(axis=0), points.max(axis=0)
    longest = max(float((hi - lo).max()), 1e-12)       # one point: every point in the middle cell
    unit = (points - (lo + hi) / 2) / longest + 0.5    # in [0, 1] along the longest side
    index = np.clip(np.floor(unit * cells).astype(int), 0, cells - 1)
    return np.ravel_multi_index(index.T, (cells, cells, cells))


def occupancy_colour_grid(points, colors, cells: int = GRID_CELLS) -> np.ndarray:
    """(4, cells, cells, cells): the fraction of the cluster's points in each
    cell, then the mean red, green and blue of those points (0 where empty)."""
    colors = np.asarray(colors, dtype=float)
    flat = grid_cells(points, cells)
    if colors.shape != (len(flat), 3):
        raise ValueError(f"expected one RGB colour per point, (N, 3), got {colors.shape} for N = {len(flat)}")
    size = cells ** 3
    counts = np.bincount(flat, minlength=size).astype(float)
    sums = np.stack([np.bincount(flat, weights=colors[:, c], minlength=size) for c in range(3)])
    means = np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)
    return np.concatenate([counts[None] / len(flat), means]).reshape(4, cells, cells, cells)


def grid_features(clusters, cells: int = GRID_CELLS) -> np.ndarray:
    """(K, 4 * cells**3) the flattened occupancy-and-colour grid of each
    cluster (a Cloud with `points` and `colors`)."""
    return np.stack([occupancy_colour_grid(c.points, c.colors, cells).ravel() for c in clusters])


def make_learner(seed: int = 0, hidden=HIDDEN, alpha: float = ALPHA, max_iter: int = MAX_ITER):
    """A StandardScaler and an MLPClassifier (ReLU, Adam, `seed`), for the
    grid features: a scikit-learn Pipeline, like `make_model`'s SVM. Adam
    stopping at `max_iter` before its tolerance is met is expected here and
    not reported."""
    network = _QuietMLP(hidden_layer_sizes=tuple(hidden), alpha=alpha, max_iter=max_iter, random_state=seed)
    return Pipeline([("scale", StandardScaler()), ("mlp", network)])


def held_out_growth(make, X, y, sizes, held_out: int) -> dict:
    """{n: accuracy} for each n in `sizes`: a model from `make()` trained on
    the first n views of each class and scored on the last `held_out` views
    of each class (the same views for every n; n + held_out views of each
    class must exist)."""
    X, y = np.asarray(X), np.asarray(y)
    classes = np.unique(y)
    per_class = [np.flatnonzero(y == k) for k in classes]
    fewest = min(len(v) for v in per_class)
    if max(sizes) + held_out > fewest:
        raise ValueError(f"{max(sizes)} training and {held_out} held-out views of each class need "
                         f"{max(sizes) + held_out}, the data has {fewest} of one class")
    test = np.concatenate([v[-held_out:] for v in per_class])
    out = {}
    for n in sizes:
        train = np.concatenate([v[:n] for v in per_class])
        out[int(n)] = float(np.mean(make().fit(X[train], y[train]).predict(X[test]) == y[test]))
    return out


class _QuietMLP(MLPClassifier):
    """MLPClassifier whose fit does not warn when Adam stops at max_iter."""

    def fit(self, X, y):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            return super().fit(X, y)
