"""Stage 6, the study: which kernel and C, how sure, how many views.

* `dataset_features`: the feature matrix of a capture (cached beside it);
* `study`: GridSearchCV over kernels and C with stratified k-fold CV;
* `confusion`, `learning_curve`: what gets confused, and how many samples
  are enough;
* `train`: the whole study on a capture, then the chosen model, its card
  and its unknown-object test, calibrated on held-out views whole and
  partly hidden (`partial_views`), saved (`classifier.save_model`). The card
  holds every number of the study; the report's figures are drawn from it
  by the display layer (`teach.save_training_report`).
"""
from __future__ import annotations

import hashlib
import json
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import scipy
import skops
import sklearn
from sklearn.metrics import confusion_matrix
from sklearn.model_selection import GridSearchCV, cross_val_predict

from ._capture_files import load_capture
from ._card import card_path
from ._classifier import (C_VALUES, DEFAULT_C, DEFAULT_KERNEL, KERNELS, PARTIAL_FRACTION, cross_validate,
    fit_novelty, folds, make_model, save_model)
from ..base import WorkbookError, atomic_write
from ..perception import FeatureConfig, features_of
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # imported only if its version is not in the package metadata


# --- data --------------------------------------------------------------------------------

def dataset_features(capture_dir, config: FeatureConfig | None = None, cache: bool = True, data=None):
    """(X (K, D), y (K,), names, data hash) of a capture folder, for `config`.
    Features are cached in the folder as features-<config key>.npz. `data`:
    the folder's `load_capture` if already read (else it is read here)."""
    config = (config or FeatureConfig()).validate()
    capture_dir = Path(capture_dir)
    data = load_capture(capture_dir) if data is None else data
    path = capture_dir / f"features-{config.key()}-{data['hash']}.npz"
    if cache and path.exists():
        with np.load(path) as z:
            return z["X"], z["y"], list(data["names"]), data["hash"]
    captured = data["manifest"]["config"]
    wanted = config.normals_key()
    if {k: captured.get(k) for k in wanted} == wanted:
        normals = [c.normals for c in data["clusters"]]
    elif config.normal_method == "grid":
        raise WorkbookError(f"the capture's normals were made with {({k: captured.get(k) for k in wanted})}, "
                            f"these features need {wanted}: grid normals need the camera's image, so capture "
                            "again with those settings", file=capture_dir)
    else:
        normals = None   # Open3D's, from each cluster's points (features.cluster_normals)
    X = features_of(data["clusters"], config, normals)
    y = data["labels"]
    if cache:
        atomic_write(path, lambda tmp: np.savez_compressed(tmp, X=X, y=y))
    return X, y, list(data["names"]), data["hash"]


def partial_views(clusters, seed: int = 0, fraction=PARTIAL_FRACTION) -> list:
    """One partial view of each captured cluster, as an object partly hidden
    by a neighbour is seen: the points on one side of a vertical plane of
    random direction, placed so that a share of the points drawn uniformly
    from `fraction` (40-100%) stays (at least one point). Returns a list of
    index arrays into each cluster's points, drawn with `seed`."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 16]))
    angles = rng.uniform(-np.pi, np.pi, len(clusters))
    shares = rng.uniform(*fraction, len(clusters))
    out = []
    for c, a, share in zip(clusters, angles, shares):
        along = c.points[:, :2] @ np.array([np.cos(a), np.sin(a)])       # (N,) metres along the plane's normal
        keep = max(1, int(round(share * len(c))))
        out.append(np.sort(np.argsort(along, kind="stable")[:keep]))
    return out


def partial_features(capture_dir, config: FeatureConfig | None = None, seed: int = 0, data=None) -> np.ndarray:
    """(K, D) the features of one partial view (see `partial_views`) of each
    of a capture's K views, in the order of `dataset_features`' rows.
    `data`: the folder's `load_capture` if already read."""
    config = (config or FeatureConfig()).validate()
    data = load_capture(capture_dir) if data is None else data
    keep = partial_views(data["clusters"], seed)
    parts = [c.select(k) for c, k in zip(data["clusters"], keep)]
    captured = data["manifest"]["config"]
    same = {k: captured.get(k) for k in config.normals_key()} == config.normals_key()
    return features_of(parts, config, [p.normals for p in parts] if same else None)


def subset_per_class(y: np.ndarray, n: int) -> np.ndarray:
    """Indices of the first `n` samples of each class."""
    return np.sort(np.concatenate([np.flatnonzero(y == k)[:n] for k in np.unique(y)]))


def data_hash(X, y) -> str:
    """16 hex digits of sha256 over the feature matrix and the labels."""
    return hashlib.sha256(np.ascontiguousarray(X).tobytes() + np.ascontiguousarray(y).tobytes()).hexdigest()[:16]


def library_versions() -> dict:
    """The versions of the libraries a model's numbers depend on (Open3D's and PyBullet's from
    their packages' metadata, without importing them)."""
    return {"numpy": np.__version__, "scipy": scipy.__version__, "scikit-learn": sklearn.__version__,
            "skops": skops.__version__, "open3d": _open3d_version(), "pybullet": version("pybullet")}


def _open3d_version() -> str:
    """Open3D's version from its package's metadata (the open3d or the open3d-cpu distribution),
    else from the module itself (which imports it)."""
    for distribution in ("open3d", "open3d-cpu"):
        try:
            return version(distribution)
        except PackageNotFoundError:
            continue
    return o3d.__version__


# --- the study ---------------------------------------------------------------------------

def study(X, y, kernels=KERNELS, Cs=C_VALUES, seed: int = 0, k: int = 5, n_jobs: int = -1) -> dict:
    """GridSearchCV over kernel x C. Returns `table` (a list of {kernel, C,
    mean, std}) and `best` {kernel, C, mean, std, scores (one per fold)}."""
    grid = GridSearchCV(make_model(seed=seed), {"svm__kernel": list(kernels), "svm__C": list(Cs)},
                        cv=folds(seed, k), n_jobs=n_jobs)
    grid.fit(X, y)
    r = grid.cv_results_
    table = [{"kernel": p["svm__kernel"], "C": float(p["svm__C"]), "mean": float(m), "std": float(s)}
             for p, m, s in zip(r["params"], r["mean_test_score"], r["std_test_score"])]
    best = {"kernel": grid.best_params_["svm__kernel"], "C": float(grid.best_params_["svm__C"]),
            "mean": float(grid.best_score_), "std": float(r["std_test_score"][grid.best_index_]),
            "scores": [float(r[f"split{i}_test_score"][grid.best_index_]) for i in range(k)]}
    return {"table": table, "best": best}


def normalised_confusion(raw: np.ndarray) -> np.ndarray:
    """(n, n) a confusion matrix of counts divided by its rows' sums (a row of zeros stays zeros)."""
    raw = np.asarray(raw)
    return raw / np.maximum(raw.sum(axis=1, keepdims=True), 1)


def confusion(model, X, y, names, seed: int = 0, k: int = 5) -> dict:
    """Cross-validated predictions, and the raw and row-normalised confusion matrices."""
    predicted = cross_val_predict(model, X, y, cv=folds(seed, k))
    raw = confusion_matrix(y, predicted, labels=range(len(names)))
    return {"predicted": predicted, "raw": raw, "normalised": normalised_confusion(raw)}


def learning_curve(X, y, sizes=(5, 50, 500), kernel=DEFAULT_KERNEL, C=DEFAULT_C, seed: int = 0) -> list:
    """CV accuracy (mean, std) training on the first n views of each object,
    for each n in `sizes` that the data holds."""
    out = []
    available = np.bincount(y).min()
    for n in sizes:
        if n > available:
            continue
        idx = subset_per_class(y, n)
        scores = cross_validate(make_model(kernel, C, seed), X[idx], y[idx], seed, k=min(5, n))
        out.append({"samples_per_object": int(n), "mean": float(scores.mean()), "std": float(scores.std())})
    return out


def _rounded(rows) -> list:
    return [{**row, "mean": round(row["mean"], 6), "std": round(row["std"], 6)} for row in rows]


def train(capture_dir, out, config: FeatureConfig | None = None, seed: int = 0, kernels=KERNELS, Cs=C_VALUES,
          k: int = 5, sizes=(5, 50, 500)) -> dict:
    """The whole study on a capture, then the chosen model saved to `out`
    with its card and its unknown-object reference. Returns the card as saved."""
    config = (config or FeatureConfig()).validate()
    data = load_capture(capture_dir)          # read once: the features, the partial views and the manifest
    X, y, names, capture_hash = dataset_features(capture_dir, config, data=data)
    if len(np.unique(y)) < 2:
        raise WorkbookError("the capture holds fewer than two objects: nothing to tell apart", file=capture_dir)
    if np.bincount(y).min() < k:
        raise WorkbookError(f"every object needs at least {k} views for {k}-fold cross-validation",
                            file=capture_dir)
    grid = study(X, y, kernels, Cs, seed, k)
    best = grid["best"]
    model = make_model(best["kernel"], best["C"], seed)
    scores = np.array(best["scores"])  # the grid search's folds for the chosen setting
    matrices = confusion(model, X, y, names, seed, k)
    curve = learning_curve(X, y, sizes, best["kernel"], best["C"], seed)
    model.fit(X, y)
    manifest = data["manifest"]
    card = {
        "model": {"pipeline": "StandardScaler + SVC", "kernel": best["kernel"], "C": best["C"], "seed": seed},
        "features": {**config.as_dict(), "key": config.key()},
        "classes": names,
        "cv": {"folds": k, "scores": [round(float(s), 6) for s in scores], "mean": round(float(scores.mean()), 6),
               "std": round(float(scores.std()), 6)},
        "grid": _rounded(grid["table"]),
        "confusion": matrices["raw"].tolist(),
        "learning_curve": _rounded(curve),
        "capture": {"seed": manifest["config"]["seed"], "samples_per_object": manifest["config"]["samples_per_object"],
                    "views": int(len(y)), "data_hash": capture_hash, "feature_hash": data_hash(X, y)},
        "versions": library_versions(),
    }
    novelty = fit_novelty(X, y, config, seed, partial=partial_features(capture_dir, config, seed, data))
    save_model(out, model, card, {**novelty, "partial_fraction": list(PARTIAL_FRACTION)})
    return json.loads(card_path(out).read_text())   # as saved: with the unknown-object test's entry
