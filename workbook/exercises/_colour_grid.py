"""Notebook 11: the mean colour of each cell of a cluster's occupancy grid."""
from __future__ import annotations

import numpy as np

from ..learning import occupancy_colour_grid
from ._core import ExerciseFailed, as_array, case_seed, passed, refuse_reference, solutions_for


def colour_grid(points, colors, cells) -> np.ndarray:
    """The package's answer: (3, cells, cells, cells) mean RGB per cell, 0 where empty."""
    return occupancy_colour_grid(points, colors, int(cells))[1:]


def _cases() -> list:
    """(points, colors, cells), never 3 cells a side (its grid's shape would not tell where the channels are):
    a flat box, a long bar, a sparse cloud with empty cells, a lopsided one, and random ones."""
    rng = np.random.default_rng(case_seed(11))

    def cloud(n, extent, cells, shift=(0.6, -0.1, 0.7)):
        points = rng.uniform(0, 1, (n, 3)) * extent + np.asarray(shift)
        return points, rng.uniform(0, 1, (n, 3)), cells

    lopsided = np.concatenate([rng.normal(0, 0.005, (300, 3)), rng.uniform(-0.1, 0.1, (20, 3))]) + (0.5, 0, 0.7)
    cases = [cloud(400, (0.12, 0.08, 0.02), 4), cloud(300, (0.02, 0.2, 0.05), 5), cloud(25, (0.1, 0.1, 0.1), 6),
             (lopsided, rng.uniform(0, 1, (len(lopsided), 3)), 5)]
    for _ in range(6):
        cases.append(cloud(int(rng.integers(50, 600)), rng.uniform(0.02, 0.25, 3), int(rng.choice([2, 4, 5, 6]))))
    return cases


def _means(flat, colors, size, divide_by=None):
    counts = np.bincount(flat, minlength=size).astype(float)
    sums = np.stack([np.bincount(flat, weights=colors[:, c], minlength=size) for c in range(3)])
    by = counts if divide_by is None else np.full(size, float(divide_by))
    return np.divide(sums, by, out=np.zeros_like(sums), where=by > 0), sums


def _cells(points, cells, centre="box", scale="longest", clip=True, order="xyz"):
    lo, hi = points.min(axis=0), points.max(axis=0)
    middle = (lo + hi) / 2 if centre == "box" else points.mean(axis=0)
    extent = (hi - lo).max() if scale == "longest" else (hi - lo)
    index = np.floor(((points - middle) / extent + 0.5) * cells).astype(int)
    keep = np.all((index >= 0) & (index < cells), axis=1)
    index = np.clip(index, 0, cells - 1) if clip else index
    if order == "zyx":
        index = index[:, ::-1]
    return np.ravel_multi_index(index[keep | clip].T, (cells,) * 3), keep | clip


def _mistakes(points, colors, cells) -> list:
    """(mistake, the grid it gives, its hint) for one case."""
    size, shape = cells ** 3, (3, cells, cells, cells)
    flat, _ = _cells(points, cells)
    means, sums = _means(flat, colors, size)
    last = np.zeros((3, size))
    last[:, flat] = colors.T                                    # what grid[:, flat] = colors.T leaves behind
    dropped, keep = _cells(points, cells, clip=False)
    return [
        ("sums", sums.reshape(shape), "divide each cell's colour sums by the number of points in that cell: "
         "the grid holds mean colours, not sums"),
        ("divided_by_all", _means(flat, colors, size, divide_by=len(points))[0].reshape(shape),
         "divide by the points in each cell (np.bincount(flat)), not by all the cluster's points"),
        ("last_point_wins", last.reshape(shape),
         "grid[:, flat] = colors.T keeps only the last point of each cell: sum every point's colour with "
         "np.bincount(flat, weights=colors[:, c], minlength=cells ** 3), then divide by the counts"),
        ("per_axis_scale", _means(_cells(points, cells, scale="axes")[0], colors, size)[0].reshape(shape),
         "divide every axis by the box's LONGEST side, (hi - lo).max(), so the cluster keeps its proportions"),
        ("centroid", _means(_cells(points, cells, centre="mean")[0], colors, size)[0].reshape(shape),
         "centre on the middle of the bounding box, (lo + hi) / 2, not on the mean of the points"),
        ("axes_reversed", _means(_cells(points, cells, order="zyx")[0], colors, size)[0].reshape(shape),
         "the flat index is x * cells**2 + y * cells + z (np.ravel_multi_index(index.T, (cells,) * 3)): "
         "your grid has x and z swapped"),
        ("far_face_dropped", _means(dropped, colors[keep], size)[0].reshape(shape),
         "the points on the far faces land at index `cells`: clip the index to cells - 1 so they count in the last cells"),
    ]


def grade_colour_grid(fn) -> bool:
    """Grade a learner's `fn(points, colors, cells) -> (3, cells, cells, cells)`:
    the mean colour of the points in each cell of the occupancy grid, 0 in
    empty cells. A wrong answer is named by the mistake that explains it on
    every case it gets wrong."""
    refuse_reference(fn, colour_grid, occupancy_colour_grid, *solutions_for("colour_grid"))
    wrong = []
    for points, colors, cells in _cases():
        shape = (3, cells, cells, cells)
        got = as_array(fn(points.copy(), colors.copy(), cells), f"a {shape} array of mean colours")
        if got.shape != shape and got.shape == (cells, cells, cells, 3):
            raise ExerciseFailed(f"the colour channel comes first: return shape {shape} (np.moveaxis), "
                                 f"not {got.shape}", "channels_last")
        if got.shape != shape:
            raise ExerciseFailed(f"return an array of shape (3, cells, cells, cells) = {shape}, "
                                 f"got one of shape {got.shape}", "wrong_shape")
        right = colour_grid(points, colors, cells)
        if np.isnan(got).any() and np.allclose(np.nan_to_num(got), right, atol=1e-9):
            raise ExerciseFailed("an empty cell holds 0, not NaN (0 / 0): divide only where a cell has points, "
                                 "e.g. np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)", "nan_empty")
        if not np.allclose(got, right, atol=1e-9, equal_nan=False):
            wrong.append((points, colors, cells, got))
    if not wrong:
        return passed(fn, "a flat box, a long bar, a sparse cloud, a lopsided one and 6 random clusters")
    mistakes = [_mistakes(p, c, n) for p, c, n, _ in wrong]
    for k, (mistake, _, hint) in enumerate(mistakes[0]):
        if all(np.allclose(w[3], m[k][1], atol=1e-9) for w, m in zip(wrong, mistakes)):
            raise ExerciseFailed(hint, mistake)
    points, colors, cells, got = wrong[0]
    cell = np.unravel_index(np.argmax(np.abs(got - colour_grid(points, colors, cells)).max(axis=0)), (cells,) * 3)
    raise ExerciseFailed(f"for a cluster of {len(points)} points and {cells} cells a side, cell {tuple(map(int, cell))} "
                         f"should hold {np.round(colour_grid(points, colors, cells)[(slice(None), *cell)], 3).tolist()}, "
                         f"yours holds {np.round(got[(slice(None), *cell)], 3).tolist()}", "other")
