"""Notebook 06: the row-normalised confusion matrix from predictions."""
from __future__ import annotations

import numpy as np
from sklearn.metrics import confusion_matrix

from ._core import case_seed, ExerciseFailed, as_array, passed, refuse_reference, solutions_for


def _confusion_case(seed: int, k: int):
    """(y_true, y_pred) for k classes: 40 views of each class but the last,
    which has none (it is still predicted a few times), about 80% right."""
    rng = np.random.default_rng(case_seed(seed))
    y_true = np.repeat(np.arange(k - 1), 40)
    y_pred = y_true.copy()
    wrong = rng.random(len(y_true)) < 0.2
    y_pred[wrong] = rng.integers(0, k, wrong.sum())
    order = rng.permutation(len(y_true))
    return y_true[order], y_pred[order]


def _counts(y_true, y_pred, k):
    return np.bincount(y_true * k + y_pred, minlength=k * k).reshape(k, k).astype(float)


def _rows(m):
    s = m.sum(axis=1, keepdims=True)
    return np.divide(m, s, out=np.zeros_like(m), where=s > 0)


def _mistakes(y_true, y_pred, k):
    raw = _counts(y_true, y_pred, k)
    once = np.zeros((k, k))
    once[y_true, y_pred] = 1                              # what M[y_true, y_pred] += 1 leaves behind
    cols = raw.sum(axis=0, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        nan_rows = raw / raw.sum(axis=1, keepdims=True)
    return [
        ("transposed", _rows(raw.T),
         "rows are the TRUE class and columns the predicted one: M[true, predicted]"),
        ("not_normalised", raw,
         "divide each row by its number of views, so a row says which fraction went where"),
        ("normalised_by_total", raw / raw.sum(),
         "normalise each row on its own (by that class's number of views), not by all the views"),
        ("normalised_columns", np.divide(raw, cols, out=np.zeros_like(raw), where=cols > 0),
         "normalise each row (true class), not each column: row i says where the views of class i went"),
        ("buffered_increment", _rows(once),
         "M[y_true, y_pred] += 1 counts each (true, predicted) pair only once, however often it occurs: "
         "use np.add.at(M, (y_true, y_pred), 1) or np.bincount"),
        ("nan_rows", nan_rows,
         "a class with no views gives a row of 0 / 0: leave that row at 0 instead of NaN"),
    ]


def _close(a, b) -> bool:
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=0, atol=1e-12, equal_nan=True))


def grade_confusion_matrix(fn) -> bool:
    """Grade a learner's `fn(y_true, y_pred, n_classes) -> (K, K)`: entry
    [i, j] the fraction of the views of true class i predicted as class j
    (classes 0..K-1, K = n_classes); a class with no views has a row of zeros
    (scikit-learn's confusion_matrix(..., normalize="true"))."""
    refuse_reference(fn, *solutions_for("confusion_matrix"))
    for seed, k in ((0, 5), (1, 8)):
        y_true, y_pred = _confusion_case(seed, k)
        expected = confusion_matrix(y_true, y_pred, labels=np.arange(k), normalize="true")
        got = as_array(fn(y_true.copy(), y_pred.copy(), k), f"the ({k}, {k}) matrix")
        if got.ndim == 0:
            raise ExerciseFailed("return the (K, K) matrix, not one number (the accuracy is its diagonal's "
                                 "mean over the classes with views)", "scalar")
        if got.shape == (k - 1, k - 1):
            raise ExerciseFailed(f"the matrix has n_classes = {k} rows and columns, even if a class never "
                                 "appears (here the last class has no views): size it from n_classes, "
                                 "not from the labels seen", "size_from_labels")
        if got.shape == (k + 1, k + 1):
            raise ExerciseFailed("classes are numbered 0..K-1, so the matrix is (K, K): row i is class i "
                                 "(no 1-based indexing)", "one_based")
        if got.shape != (k, k):
            raise ExerciseFailed(f"expected a ({k}, {k}) matrix, got shape {got.shape}", "wrong_shape")
        if _close(got, expected):
            continue
        for mistake, wrong, hint in _mistakes(y_true, y_pred, k):
            if _close(got, wrong):
                raise ExerciseFailed(hint, mistake)
        if np.isnan(got).any():
            raise ExerciseFailed("your matrix has NaN: a class with no views keeps a row of zeros", "nan_rows")
        i, j = np.unravel_index(np.argmax(np.abs(got - expected)), got.shape)
        raise ExerciseFailed(f"entry [{i}, {j}] (true {i}, predicted {j}) should be {expected[i, j]:.4f}, "
                             f"got {got[i, j]:.4f}", "other")
    return passed(fn, "two sets of predictions, one class never seen")
