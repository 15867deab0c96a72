"""Notebook 05: the normal histogram."""
from __future__ import annotations

import numpy as np

from ..perception import normal_histogram
from ._core import case_seed, ExerciseFailed, as_array, passed, refuse_reference, solutions_for


def _hist(normals, bins, value_range=(-1, 1), density=False):
    return np.concatenate([np.histogram(normals[:, i], bins=bins, range=value_range, density=density)[0]
                           for i in range(3)]).astype(float)


def _mistakes(normals, bins):
    """(mistake, wrong answer, hint) for the usual slips."""
    n = len(normals)
    rows = np.concatenate([np.histogram(normals[i], bins=bins, range=(-1, 1))[0] for i in range(3)]) / 3
    no_range = np.concatenate([np.histogram(normals[:, i], bins=bins)[0] for i in range(3)]) / n
    return [
        ("range_0_1", _hist(normals, bins, (0, 1)) / n,
         "normal components run from -1 to 1: use range=(-1, 1)"),
        ("no_range", no_range,
         "give np.histogram range=(-1, 1): without it the bins span each component's own min and max, "
         "so the same bin means a different direction from one cluster to the next"),
        ("density", _hist(normals, bins, density=True),
         "density=True divides by the bin width too (each histogram then integrates to 1, its bins do not "
         "sum to 1): count, then divide by the number of normals"),
        ("rows_not_columns", rows,
         "the components are the columns: normals[:, 0] is every normal's x (normals[0] is the first normal)"),
        ("abs_components", _hist(np.abs(normals), bins) / n,
         "do not take abs: the sign tells which way a surface faces (up and down are different faces)"),
        ("abs_components", _hist(np.abs(normals), bins, (0, 1)) / n,
         "do not take abs: the sign tells which way a surface faces (up and down are different faces)"),
    ]


def _same_shape(got: np.ndarray, wrong: np.ndarray) -> bool:
    """Whether each component's histogram in `got` (3, bins) is that of
    `wrong` (3, bins) times some positive factor: the bins of a known slip,
    whatever it was divided by."""
    gs, ws = got.sum(axis=1, keepdims=True), wrong.sum(axis=1, keepdims=True)
    if np.any(gs <= 0) or np.any(ws <= 0):
        return False
    return bool(np.allclose(got / gs, wrong / ws, rtol=0, atol=1e-9))


def grade_normal_histogram(fn) -> bool:
    """Grade a learner's `fn(normals, bins) -> (3 * bins,)`: the histograms of
    the x, y and z components of (N, 3) unit normals over [-1, 1], each
    normalised to sum to 1, concatenated into one flat array (see
    `workbook.perception.normal_histogram`)."""
    refuse_reference(fn, normal_histogram, *solutions_for("normal_histogram"))
    rng = np.random.default_rng(case_seed(0))
    for n, bins in ((500, 8), (1234, 5)):
        v = rng.normal(size=(n, 3)) * [1.0, 0.3, 2.0]
        normals = v / np.linalg.norm(v, axis=1, keepdims=True)
        expected = normal_histogram(normals, bins)
        got = as_array(fn(normals.copy(), bins), "the concatenated histograms")
        if got.ndim != 1:
            raise ExerciseFailed(f"return one flat array of 3 * bins numbers (x's bins, then y's, then z's), "
                                 f"not shape {got.shape}: np.concatenate the three histograms", "not_flat")
        if got.shape == (bins,):
            raise ExerciseFailed("one histogram per component: x, y and z each get `bins` bins (3 * bins in all)",
                                 "one_histogram")
        if got.size == n * bins:
            raise ExerciseFailed(f"you made one histogram per normal ({n} of them): the components are the columns, "
                                 "normals[:, 0] is every normal's x; `for row in normals` walks the rows",
                                 "histogram_per_row")
        if got.shape != expected.shape:
            raise ExerciseFailed(f"expected {3 * bins} numbers (3 components x {bins} bins), got {got.size}",
                                 "wrong_length")
        if np.allclose(got, expected, rtol=0, atol=1e-9):
            continue
        per = got.reshape(3, bins)
        if np.allclose(per.sum(axis=1), n):
            raise ExerciseFailed("normalise: divide each component's counts by the number of normals",
                                 "not_normalised")
        if np.isclose(got.sum(), 1.0) and not np.allclose(per.sum(axis=1), 1.0):
            raise ExerciseFailed("normalise each component's histogram on its own (each sums to 1), not all "
                                 "three together", "normalised_together")
        if np.allclose(per.max(axis=1), 1.0):
            raise ExerciseFailed("normalise by the sum, not by the largest bin", "normalised_by_max")
        for mistake, wrong, hint in _mistakes(normals, bins):
            if np.allclose(got, wrong, rtol=0, atol=1e-9):
                raise ExerciseFailed(hint, mistake)
        for mistake, wrong, hint in _mistakes(normals, bins):   # the same slip, divided by something else too
            if _same_shape(per, wrong.reshape(3, bins)):
                raise ExerciseFailed(hint, mistake)
        raise ExerciseFailed(f"bin values differ: expected {np.round(expected[:bins], 4).tolist()} for x, "
                             f"got {np.round(got[:bins], 4).tolist()}", "other")
    return passed(fn, "random unit normals, two bin counts")
