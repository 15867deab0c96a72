"""Notebook 09: the unknown-object threshold from held-out distances."""
from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from ..learning import fit_novelty, nearest_reference
from ._core import case_seed, ExerciseFailed, passed, refuse_reference, solutions_for


def _novelty_case(seed: int, k: int = 4, bins: int = 24):
    """Colour-histogram-like rows (each sums to 3, like three channel
    histograms): `k` classes in look-alike pairs (like soap and soap2, which
    share a palette), 15 reference and 25 held-out views each."""
    rng = np.random.default_rng(case_seed(seed))
    palettes = rng.dirichlet(np.ones(bins), (k + 1) // 2)
    means = palettes[np.arange(k) // 2] + 0.15 * rng.dirichlet(np.ones(bins), k)
    means /= means.sum(axis=1, keepdims=True)

    def views(n):
        labels = np.repeat(np.arange(k), n)
        rows = np.stack([rng.dirichlet(200 * means[c] + 0.5) for c in labels]) * 3
        return rows, labels
    reference, ref_labels = views(15)
    held, held_labels = views(25)
    return held, held_labels, reference, ref_labels


def _mistakes(held, held_labels, reference, ref_labels, q):
    own = held_labels[:, None] == ref_labels[None, :]

    def per_class(metric, reduce):
        """Each view's distances to its own class's references, reduced (nanmin, nanmean, nanmax)."""
        return reduce(np.where(own, cdist(held, reference, metric=metric), np.nan), axis=1)
    nearest = nearest_reference(held, held_labels, reference, ref_labels)
    return [
        ("euclidean", np.quantile(per_class("euclidean", np.nanmin), q),
         "the test measures the L1 (city-block) distance between histograms: cdist(..., metric='cityblock')"),
        ("squared_euclidean", np.quantile(per_class("sqeuclidean", np.nanmin), q),
         "the test measures the L1 (city-block) distance, not the squared Euclidean one"),
        ("any_class", np.quantile(cdist(held, reference, metric="cityblock").min(axis=1), q),
         "compare each view with the references of its OWN class only (the class the SVM would give it)"),
        ("mean_distance", np.quantile(per_class("cityblock", np.nanmean), q),
         "the distance to the NEAREST reference of the class, not the mean distance to all of them"),
        ("farthest_reference", np.quantile(per_class("cityblock", np.nanmax), q),
         "the distance to the nearest reference (min), not the farthest (max)"),
        ("percentile_of_fraction", np.percentile(nearest, q),
         f"np.percentile takes percent: with quantile = {q} use np.quantile(d, q) or np.percentile(d, 100 * q)"),
        ("max_not_quantile", nearest.max(),
         "the threshold is the quantile of the held-out distances, not their maximum (one odd view would "
         "set it)"),
        ("mean_not_quantile", nearest.mean(),
         "the threshold is the quantile of the held-out distances, not their mean"),
        ("median_not_quantile", np.median(nearest),
         "use the quantile asked for, not the median"),
    ]


def grade_novelty_threshold(fn) -> bool:
    """Grade a learner's `fn(held, held_labels, reference, ref_labels, quantile) -> float`:
    held (M, D) and reference (R, D) colour histograms with (M,) and (R,)
    int class labels; each held-out view's L1 distance to the nearest
    reference of its own class, and the `quantile` (a fraction, 0.98) of
    those distances (see `workbook.learning.fit_novelty`)."""
    refuse_reference(fn, fit_novelty, nearest_reference, *solutions_for("novelty_threshold"))
    for seed, q in ((0, 0.98), (1, 0.9)):
        held, held_labels, reference, ref_labels = _novelty_case(seed)
        expected = float(np.quantile(nearest_reference(held, held_labels, reference, ref_labels), q))
        out = fn(held.copy(), held_labels.copy(), reference.copy(), ref_labels.copy(), q)
        try:
            got = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise ExerciseFailed("return one number, the threshold", "not_a_number") from None
        if got.size != 1:
            raise ExerciseFailed(f"return one number, the threshold, not {got.size} (take the quantile of the "
                                 "held-out distances)", "not_one_number")
        got = float(got.ravel()[0])
        if np.isclose(got, expected, rtol=1e-9, atol=1e-12):
            continue
        for mistake, wrong, hint in _mistakes(held, held_labels, reference, ref_labels, q):
            if np.isclose(got, wrong, rtol=1e-9, atol=1e-12):
                raise ExerciseFailed(hint, mistake)
        raise ExerciseFailed(f"the threshold should be {expected:.5f} (quantile {q}), got {got:.5f}", "other")
    return passed(fn, "four classes of histograms, two quantiles")
