"""The feature and SVM study of notebooks 05 and 06, as one call per question.

On the default capture (views of each object resting on the table, HSV
colour, normals and extents) colour alone cross-validates at 1.000 and the
kernels and Cs worth trying score close to it. To see what a choice does, the notebooks first work in a
*teaching regime* like the original exercise's: a few views of each object
floating alone in a random orientation under a random light (the capture's
`mode="floating"`), and features without the box's extents, so that the
look-alike pairs (soap and soap2, biscuits and snacks share a palette) must
be told apart by colour and normals alone.

* `teaching_set`: capture (or reuse) such a set and load it;
* `features`: the (K, D) feature matrix of captured clusters for a
  `FeatureConfig`, with the normals stored in the capture;
* `parts`: which columns of a feature vector are colour, normals, extents;
* `compare`: stratified k-fold CV accuracy of one model on several feature
  matrices, or of several models on one matrix, with the same folds for all;
* `score`: one choice (features, parts of them, kernel, C) scored by CV,
  with its confusion matrix: what a notebook's slider calls;
* `difference`: how far one choice is ahead of another (checked on other
  seeds' teaching sets in the notebooks);
* `confused_pairs`, `off_diagonal`, `look_alike_errors`: what a confusion
  matrix mixes up;
* `save_training_report`: the figures of `python -m workbook train`'s study
  (confusion matrices, kernel x C), drawn from the model card.

Every score comes from fixed seeds and the same data and folds for every
choice compared, so a difference between two scores is the choice's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._capture import capture
from ._capture_files import load_capture
from ._classifier import cross_validate, make_model
from ..perception import FeatureConfig, features_of
from ..view import save_figure, plot_confusion, plot_grid
from ._training import confusion, normalised_confusion

TEACHING_CONFIG = FeatureConfig(extents=False)   # the teaching regime's features: no box extents
LOOK_ALIKES = (("soap", "soap2"), ("biscuits", "snacks"))


def teaching_set(out, views_per_object: int, seed: int = 17, mode: str = "floating", workers: int = -1) -> dict:
    """Capture `views_per_object` views of every catalogue object into the
    folder `out` (the capture's `mode`: 'floating', the original's way, or
    'table'), or reuse the capture already there, and load it: a dict with
    `clusters` (list of Clouds, points in metres in the world frame, with
    their normals), `labels` (K,) object indices, `names` (the objects)."""
    manifest = capture(out, samples_per_object=views_per_object, seed=seed, mode=mode, workers=workers,
                       progress=False, overwrite=True)
    data = load_capture(out)
    return {"clusters": data["clusters"], "labels": data["labels"], "names": data["names"],
            "missed": manifest["missed"]}


def features(clusters, config: FeatureConfig = TEACHING_CONFIG) -> np.ndarray:
    """(K, config.size) feature vectors of captured clusters, made with the
    normals each cluster carries (those the capture stored), so changing the
    bins or the colour space re-bins the same normals."""
    return features_of(clusters, config, [c.normals for c in clusters])


def parts(config: FeatureConfig = TEACHING_CONFIG) -> dict:
    """{'colour', 'normals', 'extents'}: the column slice of each part of a
    feature vector made with `config` (extents only if it has them)."""
    cb, nb = 3 * config.colour_bins, 3 * config.normal_bins
    out = {"colour": slice(0, cb), "normals": slice(cb, cb + nb)}
    if config.extents:
        out["extents"] = slice(cb + nb, cb + nb + 3)
    return out


def compare(y, X=None, matrices: dict | None = None, models: dict | None = None, kernel: str = "linear",
            C: float = 1.0, k: int = 5, seed: int = 0) -> dict:
    """Mean stratified k-fold CV accuracy (a fraction) for each choice, all
    with the same folds (`seed`) on the same views `y` (K,):

    * `matrices` {name: X (K, D)}: one model (`kernel`, `C`) on each feature matrix;
    * `models` {name: (kernel, C)}: each model on the one matrix `X` (K, D).

    Returns {name: accuracy}."""
    if (matrices is None) == (models is None):
        raise ValueError("give either matrices (one model on each) or models (each on X)")
    if matrices is not None:
        return {name: float(cross_validate(make_model(kernel, C, seed), Xm, y, seed, k).mean())
                for name, Xm in matrices.items()}
    return {name: float(cross_validate(make_model(kern, c, seed), X, y, seed, k).mean())
            for name, (kern, c) in models.items()}


def columns(config: FeatureConfig, use=("colour", "normals")) -> np.ndarray:
    """Indices of the columns of `config`'s feature vector that belong to
    the parts named in `use` (of 'colour', 'normals', 'extents')."""
    spans = parts(config)
    unknown = set(use) - set(spans)
    if unknown:
        raise ValueError(f"this feature vector has no {sorted(unknown)} (it has {sorted(spans)})")
    return np.concatenate([np.arange(config.size)[spans[name]] for name in use])


def score(clusters, labels, config: FeatureConfig = TEACHING_CONFIG, use=("colour", "normals"),
          kernel: str = "linear", C: float = 1.0, k: int = 5, seed: int = 0) -> dict:
    """One choice scored: the features of `clusters` made with `config`,
    only the parts in `use`, a StandardScaler + SVC(`kernel`, `C`),
    stratified k-fold cross-validated predictions (folds from `seed`).
    Returns `accuracy` (the fraction of views predicted right) and `raw`,
    the (n, n) confusion matrix of counts (rows true, columns predicted)."""
    labels = np.asarray(labels)
    X = features(clusters, config)[:, columns(config, use)]
    raw = confusion(make_model(kernel, C, seed), X, labels, list(range(int(labels.max()) + 1)), seed, k)["raw"]
    return {"accuracy": float(np.trace(raw) / raw.sum()), "raw": raw}


def difference(clusters, labels, first: dict, second: dict, **common) -> float:
    """How much more accurate (a fraction; negative if less) the choice
    `first` is than `second`, each a dict of `score`'s keyword arguments
    (config, use, kernel, C) on top of `common`, on the same views and folds."""
    return score(clusters, labels, **{**common, **first})["accuracy"] - \
        score(clusters, labels, **{**common, **second})["accuracy"]


def confused_pairs(raw, names, top: int = 3) -> list:
    """The `top` pairs of objects a confusion matrix `raw` (n, n counts; rows
    true, columns predicted) mixes up most, either way round: a list of
    (count, name, name), largest first, pairs never confused left out."""
    raw = np.asarray(raw)
    both = raw + raw.T
    i, j = np.triu_indices(len(names), k=1)
    order = np.lexsort((j, i, -both[i, j]))[:top]
    return [(int(both[i[o], j[o]]), names[i[o]], names[j[o]]) for o in order if both[i[o], j[o]] > 0]


def off_diagonal(raw) -> int:
    """How many views a confusion matrix (n, n counts) puts on a wrong object."""
    raw = np.asarray(raw)
    return int(raw.sum() - np.trace(raw))


def look_alike_errors(raw, names, pairs=LOOK_ALIKES) -> int:
    """How many views a confusion matrix (n, n counts) gives to the other
    object of their look-alike pair (either way round)."""
    raw = np.asarray(raw)
    return int(sum(raw[names.index(a), names.index(b)] + raw[names.index(b), names.index(a)] for a, b in pairs))


def save_training_report(card: dict, folder) -> list:
    """The study of a model `card` (from `training.train`) as PNG files in
    `folder`: the raw and the row-normalised confusion matrices of its
    cross-validated predictions, and CV accuracy against C for each kernel.
    Returns the paths written."""
    import matplotlib.pyplot as plt  # heavy, display only: loaded when a report is drawn
    folder, raw, names = Path(folder), np.asarray(card["confusion"]), card["classes"]
    written = []
    for name, fig in (("confusion_raw.png", plot_confusion(raw, names)),
                      ("confusion_normalised.png", plot_confusion(normalised_confusion(raw), names, normalised=True)),
                      ("grid.png", plot_grid(card["grid"]))):
        written.append(save_figure(fig, folder / name))
        plt.close(fig)
    return written
