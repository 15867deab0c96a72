"""Stage 6: the object classifier, and the test for objects it does not know.

* `make_model`: a scikit-learn Pipeline, StandardScaler then SVC (or
  LinearSVC); `folds`, `cross_validate`: stratified k-fold CV of one;
* `fit_novelty`, `nearest_reference`, `NoveltyTest`: the unknown-object
  test, colour histograms against reference views of the predicted class;
* `Classifier`: a fitted pipeline with its classes, its feature
  configuration, its unknown-object test and its card; it labels clusters,
  each with the SVM's margin (`svm_margins`);
* `load_model` / `save_model`: a Classifier from and to its files (the
  skops model, the JSON card and the unknown-object reference beside it;
  the checks of untrusted files are in `workbook.learning`).

The study that chooses the kernel and C, and `train`, are in
`workbook.learning`.
"""
from __future__ import annotations

import copy
import functools
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial.distance import cdist
from sklearn.model_selection import StratifiedKFold, cross_val_score
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC, LinearSVC

from ._card import read_model_files, write_model_files
from ..base import WorkbookError
from ..perception import FeatureConfig, features_of

KERNELS = ("linear", "rbf", "poly", "sigmoid")
C_VALUES = (0.01, 0.1, 1.0, 10.0, 100.0, 1000.0)
DEFAULT_KERNEL, DEFAULT_C = "rbf", 10.0
NOVELTY_REFERENCE = 100   # training views per class kept as the reference
NOVELTY_QUANTILE = 0.98   # of the held-out views' distances (whole and partial): the threshold
PARTIAL_FRACTION = (0.4, 1.0)   # the share of a held-out view's points a partial view keeps
UNKNOWN = "unknown"


# --- models ------------------------------------------------------------------------------

def make_model(kernel: str = DEFAULT_KERNEL, C: float = DEFAULT_C, seed: int = 0, linear_svc: bool = False):
    """StandardScaler, then an SVC with `kernel` and `C` (or LinearSVC)."""
    if linear_svc:
        svm = LinearSVC(C=C, random_state=seed, max_iter=20000)
    else:
        if kernel not in KERNELS:
            raise WorkbookError(f"expected one of {', '.join(KERNELS)}, got {kernel!r}", field="kernel")
        svm = SVC(kernel=kernel, C=C, random_state=seed)
    return Pipeline([("scale", StandardScaler()), ("svm", svm)])


def folds(seed: int = 0, k: int = 5) -> StratifiedKFold:
    """The k stratified folds, shuffled with `seed`, that every comparison uses."""
    return StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)


def cross_validate(model, X, y, seed: int = 0, k: int = 5) -> np.ndarray:
    """(k,) accuracies of stratified k-fold cross-validation."""
    return cross_val_score(model, X, y, cv=folds(seed, k), n_jobs=1)


# --- knowing what it does not know ---------------------------------------------------------

def colour_part(X: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """The colour histograms of (K, D) feature rows: (K, 3 * colour_bins)."""
    return np.asarray(X)[:, :3 * config.colour_bins]


def nearest_reference(colours: np.ndarray, labels, reference: np.ndarray, ref_labels: np.ndarray) -> np.ndarray:
    """(K,) for each colour histogram, the L1 distance to the nearest reference
    histogram of its own label (inf if the label has none): one cdist call
    per label, against that label's references only."""
    return _nearest(colours, labels, _by_label(reference, ref_labels))


def _by_label(reference: np.ndarray, ref_labels: np.ndarray) -> dict:
    """label -> the (R, D) reference histograms of that label, in order, in
    double precision and contiguous (what cdist would convert them to on every call)."""
    reference, ref_labels = np.asarray(reference), np.asarray(ref_labels)
    return {int(label): np.ascontiguousarray(reference[ref_labels == label], dtype=np.float64)
            for label in np.unique(ref_labels)}


def _nearest(colours: np.ndarray, labels, by_label: dict) -> np.ndarray:
    """nearest_reference with the references already split by label (`_by_label`)."""
    colours, labels = np.asarray(colours), np.asarray(labels)
    out = np.full(len(colours), np.inf)
    for label in np.unique(labels):
        refs = by_label.get(int(label))
        if refs is not None:
            mine = np.flatnonzero(labels == label)
            out[mine] = cdist(colours[mine], refs, metric="cityblock").min(axis=1)
    return out


def fit_novelty(X, y, config: FeatureConfig, seed: int = 0, per_class: int = NOVELTY_REFERENCE,
                quantile: float = NOVELTY_QUANTILE, partial: np.ndarray | None = None) -> dict:
    """A test for objects the model was not trained on. The colour histograms
    of `per_class` training views of each class (chosen with `seed`) are kept
    as the reference (half of them if there are fewer than twice as many);
    the other views' distances to the nearest reference of
    their class give the threshold, their `quantile`. `partial` (K, D), if
    given, holds the features of a partial view of each of the K views (row
    for row; see training.partial_views), so that an object partly hidden is
    still itself: the reference views' partial views join the reference, and
    the held-out views' partial views count in the threshold. A cluster
    whose colours are farther than the threshold from every reference view
    of the class the SVM gives it is "unknown". Returns the card's entry
    (threshold, quantile, per_class, held_out_max, partial_views: how many
    were used, measure) with the arrays `reference` (M, 3 * colour_bins) and
    `labels` (M,)."""
    rng = np.random.default_rng(seed)
    colours = colour_part(X, config)
    per_class = min(per_class, max(1, int(np.bincount(y).min()) // 2))   # small captures keep half as reference
    ref, held = [], []
    for label in np.unique(y):
        idx = rng.permutation(np.flatnonzero(y == label))
        ref.append(idx[:per_class])
        held.append(idx[per_class:])
    ref, held = np.concatenate(ref), np.concatenate(held)
    if len(held) == 0:
        raise WorkbookError(f"too few views to calibrate the unknown-object test: need more than {per_class} "
                            "per object", field="samples_per_object")
    reference, labels = colours[ref], y[ref]
    if partial is not None:
        if np.shape(partial) != np.shape(X):
            raise WorkbookError(f"expected one partial view per view, {np.shape(X)}, got {np.shape(partial)}",
                                field="partial")
        partial = colour_part(partial, config)
        reference, labels = np.concatenate([reference, partial[ref]]), np.concatenate([labels, y[ref]])
    d = nearest_reference(colours[held], y[held], reference, labels)
    if partial is not None:
        d = np.concatenate([d, nearest_reference(partial[held], y[held], reference, labels)])
    return {"reference": reference.astype(np.float32), "labels": labels.astype(np.int32),
            "threshold": round(float(np.quantile(d, quantile)), 6), "quantile": quantile,
            "per_class": per_class, "held_out_max": round(float(d.max()), 6),
            "partial_views": 0 if partial is None else int(len(ref) + len(held)),
            "measure": "L1 distance between colour histograms, to the nearest reference view of the predicted class"}


@dataclass(frozen=True, eq=False)
class NoveltyTest:
    """The unknown-object test of a fitted classifier: the colour histograms
    `reference` (M, 3 * colour_bins) of training views, their classes
    `labels` (M,), and the `threshold` on the L1 distance (see fit_novelty)."""

    reference: np.ndarray = field(repr=False)
    labels: np.ndarray = field(repr=False)
    threshold: float = 0.0

    def distances(self, colours: np.ndarray, predicted: np.ndarray) -> np.ndarray:
        """(K,) each colour histogram's distance to the nearest reference view of its predicted class."""
        return _nearest(colours, predicted, self._by_label)

    @functools.cached_property
    def _by_label(self) -> dict:
        """The reference split by class once (see _by_label), not on every frame."""
        return _by_label(self.reference, self.labels)


# --- the classifier ------------------------------------------------------------------------

def svm_margins(svm, Z: np.ndarray) -> tuple:
    """(winner (K,), margin (K,)) for scaled feature rows Z (K, D) and a
    fitted SVC `svm`. The winner is the SVM's own label (an SVC's: the class
    with the highest one-against-one vote score). Its margin is the smallest of its
    one-against-one decision values against each other class: 0 on the
    boundary with its closest rival, 1 on the edge of the margin the SVM was
    trained to keep, negative where it lost that duel and won on votes.
    Without one-against-one duels (LinearSVC: one against the rest), half
    the gap between the two highest scores, which is 1 on the margins' edges too."""
    scores = np.asarray(svm.decision_function(Z))
    if scores.ndim == 1:  # two classes: one decision value per cluster, > 0 for the second class
        scores = np.column_stack([-scores, scores])
    winner, n, rows = scores.argmax(axis=1), scores.shape[1], np.arange(len(Z))
    if n == 2:           # one duel: its decision value, on the winner's side
        return winner, scores[rows, winner]
    if not hasattr(svm, "decision_function_shape"):
        top = np.sort(scores, axis=1)
        return winner, (top[:, -1] - top[:, -2]) / 2
    pairwise = copy.copy(svm).set_params(decision_function_shape="ovo")   # the fitted SVC, read as duels
    duels = np.asarray(pairwise.decision_function(Z)).reshape(len(Z), -1)   # (K, n(n-1)/2): > 0 for i in (i, j)
    i, j = np.triu_indices(n, 1)                                          # libsvm's order of the pairs
    against = np.full((len(Z), n, n), np.inf)                             # against[k, a, b]: a's value against b
    against[:, i, j], against[:, j, i] = duels, -duels
    return winner, against[rows, winner].min(axis=1)


@dataclass(frozen=True, eq=False)
class Classifier:
    """A fitted `pipeline` (make_model's) that tells the objects `classes`
    apart (class i is `classes[i]`), from features made with `features`;
    `novelty` its unknown-object test (None: every cluster gets a class);
    `card` the model card as read or written (plain JSON, for the record).
    Every part is given to the constructor; nothing is computed later."""

    pipeline: Pipeline
    classes: tuple
    features: FeatureConfig = FeatureConfig()
    novelty: NoveltyTest | None = None
    card: dict = field(default_factory=dict, repr=False)

    def label_features(self, X: np.ndarray) -> tuple:
        """(labels (K,), margin (K,), novelty (K,)) for feature rows X (K, D).
        The SVM gives the label and its margin (see `svm_margins`: about 1 or
        more when the cluster lies as far on its class's side of every
        boundary as the training views were kept, near 0 when one other class
        nearly won); a row whose colours are farther than the unknown-object
        test's threshold from every reference view of that class is labelled
        UNKNOWN instead. `novelty` is that distance (NaN without the test)."""
        if len(X) == 0:
            return [], np.zeros(0), np.zeros(0)
        best, margin = svm_margins(self.pipeline[-1], self.pipeline[:-1].transform(X))
        labels = [self.classes[i] for i in best]
        novelty = np.full(len(best), np.nan)
        if self.novelty is not None:
            novelty = self.novelty.distances(colour_part(X, self.features), best)
            labels = [UNKNOWN if d > self.novelty.threshold else label for label, d in zip(labels, novelty)]
        return labels, margin, novelty

    def label(self, clusters) -> tuple:
        """(labels (K,), confidence (K,), novelty (K,)) for a list of K
        clusters (Clouds, world frame), from their features; see `label_features`."""
        if not clusters:
            return [], np.zeros(0), np.zeros(0)
        return self.label_features(features_of(clusters, self.features))

    def with_threshold(self, threshold: float) -> Classifier:
        """The same classifier with its unknown-object test's threshold moved."""
        if self.novelty is None:
            raise WorkbookError("this classifier has no unknown-object test", field="threshold")
        return replace(self, novelty=replace(self.novelty, threshold=float(threshold)))


# --- files ---------------------------------------------------------------------------------

def save_model(path, pipeline, card: dict, novelty: dict | None = None) -> tuple:
    """Write the fitted `pipeline` with skops and its `card` as JSON beside
    it, atomically; with `novelty` (see `fit_novelty`), also its reference
    views as an .npz (arrays only, no pickle), whose hash goes on the card.
    Returns (model path, card path); see `workbook.learning.write_model_files`."""
    return write_model_files(path, pipeline, card, novelty)


def load_model(path, config: FeatureConfig | None = None) -> Classifier:
    """The Classifier stored in a .skops file, its card and its unknown-object
    reference, for features made with `config` (default FeatureConfig()).
    Every file is untrusted and checked before use (`workbook.learning.read_model_files`)."""
    config = (config or FeatureConfig()).validate()
    pipeline, card, arrays = read_model_files(path, config)
    novelty = None
    if arrays is not None:
        novelty = NoveltyTest(arrays["reference"], arrays["labels"], float(card["novelty"]["threshold"]))
    return Classifier(pipeline, tuple(card["classes"]), config, novelty, card)
