"""Stage 6: the object classifier, its study, and its safe storage.

* `dataset_features`: the feature matrix of a capture (cached beside it);
* `make_model`: a scikit-learn Pipeline, StandardScaler then SVC (or
  LinearSVC);
* `study`: GridSearchCV over kernels and C with stratified k-fold CV;
* `confusion`, `learning_curve`: what gets confused, and how many samples
  are enough;
* `save_model` / `load_model`: skops files (never pickle) with a JSON model
  card beside them. Loading refuses a model whose feature configuration is
  not the caller's, and a pickle file outright.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .errors import WorkbookError
from .features import FeatureConfig, features_of
from .yamlio import atomic_write, atomic_write_text

from .resources import resource_dir

DEFAULT_MODEL = resource_dir("models") / "default.skops"
KERNELS = ("linear", "rbf", "poly", "sigmoid")
C_VALUES = (0.01, 0.1, 1.0, 10.0, 100.0, 1000.0)
DEFAULT_KERNEL, DEFAULT_C = "rbf", 10.0
CARD_SUFFIX = ".card.json"


# --- data --------------------------------------------------------------------------------

def dataset_features(capture_dir, config: FeatureConfig | None = None, cache: bool = True):
    """(X (K, D), y (K,), names, data hash) of a capture folder, for `config`.
    Features are cached in the folder as features-<config key>.npz."""
    from .capture import load_capture
    config = (config or FeatureConfig()).validate()
    capture_dir = Path(capture_dir)
    data = load_capture(capture_dir)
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


def subset_per_class(y: np.ndarray, n: int) -> np.ndarray:
    """Indices of the first `n` samples of each class."""
    return np.sort(np.concatenate([np.flatnonzero(y == k)[:n] for k in np.unique(y)]))


# --- models ------------------------------------------------------------------------------

def make_model(kernel: str = DEFAULT_KERNEL, C: float = DEFAULT_C, seed: int = 0, linear_svc: bool = False):
    """StandardScaler, then an SVC with `kernel` and `C` (or LinearSVC)."""
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC, LinearSVC
    if linear_svc:
        svm = LinearSVC(C=C, random_state=seed, max_iter=20000)
    else:
        if kernel not in KERNELS:
            raise WorkbookError(f"expected one of {', '.join(KERNELS)}, got {kernel!r}", field="kernel")
        svm = SVC(kernel=kernel, C=C, random_state=seed)
    return Pipeline([("scale", StandardScaler()), ("svm", svm)])


def folds(seed: int = 0, k: int = 5):
    from sklearn.model_selection import StratifiedKFold
    return StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)


def cross_validate(model, X, y, seed: int = 0, k: int = 5) -> np.ndarray:
    """(k,) accuracies of stratified k-fold cross-validation."""
    from sklearn.model_selection import cross_val_score
    return cross_val_score(model, X, y, cv=folds(seed, k), n_jobs=1)


def study(X, y, kernels=KERNELS, Cs=C_VALUES, seed: int = 0, k: int = 5, n_jobs: int = -1) -> dict:
    """GridSearchCV over kernel x C. Returns `table` (a list of {kernel, C,
    mean, std}) and `best` {kernel, C, mean, std, scores (one per fold)}."""
    from sklearn.model_selection import GridSearchCV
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


def confusion(model, X, y, names, seed: int = 0, k: int = 5) -> dict:
    """Cross-validated predictions, and the raw and row-normalised confusion matrices."""
    from sklearn.metrics import confusion_matrix
    from sklearn.model_selection import cross_val_predict
    predicted = cross_val_predict(model, X, y, cv=folds(seed, k))
    raw = confusion_matrix(y, predicted, labels=range(len(names)))
    return {"predicted": predicted, "raw": raw, "normalised": raw / np.maximum(raw.sum(axis=1, keepdims=True), 1)}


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


# --- storage -----------------------------------------------------------------------------

def card_path(model_path) -> Path:
    model_path = Path(model_path)
    return model_path.with_name(model_path.name.removesuffix(".skops") + CARD_SUFFIX)


def library_versions() -> dict:
    import open3d
    import scipy
    import sklearn
    import skops
    from importlib.metadata import version
    return {"numpy": np.__version__, "scipy": scipy.__version__, "scikit-learn": sklearn.__version__,
            "skops": skops.__version__, "open3d": open3d.__version__, "pybullet": version("pybullet")}


def novelty_path(model_path) -> Path:
    return Path(model_path).with_suffix(".novelty.npz")


def save_model(path, model, card: dict, novelty: dict | None = None) -> tuple:
    """Write the model with skops and its card as JSON beside it, atomically;
    with `novelty` (see `fit_novelty`), also its reference views as an .npz
    (arrays only, no pickle), whose hash goes on the card."""
    import skops.io as sio
    path = Path(path)
    if path.suffix != ".skops":
        raise WorkbookError(f"expected a .skops file name, got {path.name!r}", file=path)
    atomic_write(path, lambda tmp: _normalised_zip(sio.dumps(model), tmp))
    if novelty is not None:
        arrays = {"reference": novelty["reference"], "labels": novelty["labels"]}
        atomic_write(novelty_path(path), lambda tmp: _write_npz(arrays, tmp))
        card = {**card, "novelty": {**{k: v for k, v in novelty.items() if k not in arrays},
                                    "file": novelty_path(path).name,
                                    "sha256": hashlib.sha256(novelty_path(path).read_bytes()).hexdigest()[:16]}}
    atomic_write_text(card_path(path), json.dumps(card, indent=2, sort_keys=True) + "\n")
    return path, card_path(path)


def _write_npz(arrays: dict, out: str):
    """An .npz (NumPy arrays, no pickles) with fixed time stamps: the same arrays give the same bytes."""
    import io
    import zipfile
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as dst:
        for name, array in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            dst.writestr(info, buf.getvalue())


# --- knowing what it does not know ---------------------------------------------------------

NOVELTY_REFERENCE = 100   # training views per class kept as the reference
NOVELTY_QUANTILE = 0.98   # of the held-out views' distances: the threshold
UNKNOWN = "unknown"


def colour_part(X: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """The colour histograms of (K, D) feature rows: (K, 3 * colour_bins)."""
    return np.asarray(X)[:, :3 * config.colour_bins]


def nearest_reference(colours: np.ndarray, labels, reference: np.ndarray, ref_labels: np.ndarray) -> np.ndarray:
    """(K,) for each colour histogram, the L1 distance to the nearest reference
    histogram of its own label (inf if the label has none): one cdist call
    per label, against that label's references only."""
    from scipy.spatial.distance import cdist
    colours, labels, ref_labels = np.asarray(colours), np.asarray(labels), np.asarray(ref_labels)
    out = np.full(len(colours), np.inf)
    for label in np.unique(labels):
        mine, refs = np.flatnonzero(labels == label), np.flatnonzero(ref_labels == label)
        if len(refs):
            out[mine] = cdist(colours[mine], reference[refs], metric="cityblock").min(axis=1)
    return out


def fit_novelty(X, y, config: FeatureConfig, seed: int = 0, per_class: int = NOVELTY_REFERENCE,
                quantile: float = NOVELTY_QUANTILE) -> dict:
    """A test for objects the model was not trained on. The colour histograms
    of `per_class` training views of each class (chosen with `seed`) are kept
    as the reference (half of them if there are fewer than twice as many);
    the other views' distances to the nearest reference of
    their class give the threshold, their `quantile`. A cluster whose colours
    are farther than that from every reference view of the class the SVM
    gives it is "unknown"."""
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
    d = nearest_reference(colours[held], y[held], colours[ref], y[ref])
    return {"reference": colours[ref].astype(np.float32), "labels": y[ref].astype(np.int32),
            "threshold": round(float(np.quantile(d, quantile)), 6), "quantile": quantile,
            "per_class": per_class, "held_out_max": round(float(d.max()), 6),
            "measure": "L1 distance between colour histograms, to the nearest reference view of the predicted class"}


def _normalised_zip(data: bytes, out: str):
    """Rewrite a skops archive so that the same model gives the same bytes:
    skops names arrays and memo entries after object addresses and stamps the
    current time; number them in order of appearance and use a fixed time."""
    import io
    import re
    import zipfile
    src = zipfile.ZipFile(io.BytesIO(data))
    schema = src.read("schema.json").decode()
    names = [i.filename for i in src.infolist() if i.filename != "schema.json"]
    order = sorted(names, key=lambda n: (schema.find(f'"{n}"') if f'"{n}"' in schema else len(schema), n))
    rename = {n: f"{k:04d}{Path(n).suffix}" for k, n in enumerate(order)}
    schema = re.sub(r'"([^"]+\.npy)"', lambda m: f'"{rename.get(m.group(1), m.group(1))}"', schema)
    ids = {}  # skops's memo ids are addresses too: number them in order of appearance
    schema = re.sub(r'"__id__": (\d+)', lambda m: f'"__id__": {ids.setdefault(m.group(1), len(ids) + 1)}', schema)
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as dst:
        for name, content in [("schema.json", schema.encode())] + [(rename[n], src.read(n)) for n in order]:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            dst.writestr(info, content)


_TRUSTED_PREFIXES = ("sklearn.", "numpy.", "scipy.")


def load_model(path, config: FeatureConfig | None = None):
    """(model, card) from a .skops file and its card.

    Refuses: a pickle file, a file that is not a skops model, a model that
    holds types other than scikit-learn's and NumPy's, a missing card, and a
    card whose feature configuration is not `config` (default FeatureConfig())."""
    import skops.io as sio
    path = Path(path)
    config = (config or FeatureConfig()).validate()
    if not path.is_file():
        raise WorkbookError("model file not found", file=path)
    head = path.read_bytes()[:4]
    if path.suffix in (".pkl", ".pickle", ".joblib", ".sav") or head[:1] == b"\x80":
        raise WorkbookError("refusing a pickle file: pickles can run any code when loaded. Models are "
                            "skops files; retrain with `python -m workbook train`", file=path)
    if head != b"PK\x03\x04":
        raise WorkbookError("not a skops model file (expected a zip archive)", file=path)
    try:
        untrusted = sio.get_untrusted_types(file=path)
    except Exception as exc:  # skops raises several kinds on a corrupted archive
        raise WorkbookError(f"corrupted or foreign model file ({type(exc).__name__})", file=path) from None
    foreign = [t for t in untrusted if not t.startswith(_TRUSTED_PREFIXES)]
    if foreign:
        raise WorkbookError(f"the model holds types that are not scikit-learn's or NumPy's: {foreign}", file=path)
    cpath = card_path(path)
    if not cpath.is_file():
        raise WorkbookError(f"the model card {cpath.name} is missing beside the model", file=path)
    try:
        card = json.loads(cpath.read_text())
        trained_with = card["features"]
    except (json.JSONDecodeError, KeyError, TypeError):
        raise WorkbookError("the model card is not valid: expected JSON with a 'features' section", file=cpath) from None
    if trained_with.get("key") != config.key():
        raise WorkbookError(
            f"the model was trained with other features ({_describe(trained_with)}) than these "
            f"({_describe({**config.as_dict(), 'key': config.key()})}); retrain it with "
            f"`python -m workbook train --out {path}`", file=path)
    try:
        model = sio.load(path, trusted=untrusted)
    except Exception as exc:
        raise WorkbookError(f"corrupted model file ({type(exc).__name__}: {exc})", file=path) from None
    if "novelty" in card:
        npath = path.parent / card["novelty"]["file"]
        if not npath.is_file():
            raise WorkbookError(f"the unknown-object reference {npath.name} is missing beside the model", file=path)
        if hashlib.sha256(npath.read_bytes()).hexdigest()[:16] != card["novelty"].get("sha256"):
            raise WorkbookError("does not match its model card (hash); retrain with `python -m workbook train`",
                                file=npath)
        with np.load(npath, allow_pickle=False) as z:
            # Stored in single precision; held in double, as cdist computes in it (so not converted per frame).
            card["novelty"] = {**card["novelty"], "reference": z["reference"].astype(np.float64), "labels": z["labels"]}
    return model, card


def _describe(features: dict) -> str:
    keys = ("colour_space", "colour_bins", "normal_bins", "normal_radius", "extents", "version")
    return ", ".join(f"{k}={features.get(k)}" for k in keys)


def data_hash(X, y) -> str:
    return hashlib.sha256(np.ascontiguousarray(X).tobytes() + np.ascontiguousarray(y).tobytes()).hexdigest()[:16]


def train(capture_dir, out, config: FeatureConfig | None = None, seed: int = 0, kernels=KERNELS, Cs=C_VALUES,
          k: int = 5, sizes=(5, 50, 500), report=None) -> dict:
    """The whole study on a capture, then the chosen model saved to `out`
    with its card. With `report` (a folder), also the raw and normalised
    confusion matrices and the kernel x C plot as PNG files. Returns the card."""
    config = (config or FeatureConfig()).validate()
    X, y, names, capture_hash = dataset_features(capture_dir, config)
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
    from .capture import load_capture
    manifest = load_capture(capture_dir)["manifest"]
    card = {
        "model": {"pipeline": "StandardScaler + SVC", "kernel": best["kernel"], "C": best["C"], "seed": seed},
        "features": {**config.as_dict(), "key": config.key()},
        "classes": names,
        "cv": {"folds": k, "scores": [round(float(s), 6) for s in scores], "mean": round(float(scores.mean()), 6),
               "std": round(float(scores.std()), 6)},
        "grid": [{**row, "mean": round(row["mean"], 6), "std": round(row["std"], 6)} for row in grid["table"]],
        "confusion": matrices["raw"].tolist(),
        "learning_curve": [{**row, "mean": round(row["mean"], 6), "std": round(row["std"], 6)} for row in curve],
        "capture": {"seed": manifest["config"]["seed"], "samples_per_object": manifest["config"]["samples_per_object"],
                    "views": int(len(y)), "data_hash": capture_hash, "feature_hash": data_hash(X, y)},
        "versions": library_versions(),
    }
    save_model(out, model, card, fit_novelty(X, y, config, seed))
    card = json.loads(card_path(out).read_text())   # as saved: with the unknown-object test's entry
    if report is not None:
        import matplotlib.pyplot as plt

        from .plots import plot_confusion, plot_grid, save_figure
        report = Path(report)
        for name, fig in (("confusion_raw.png", plot_confusion(matrices["raw"], names)),
                          ("confusion_normalised.png", plot_confusion(matrices["normalised"], names, normalised=True)),
                          ("grid.png", plot_grid(grid["table"]))):
            save_figure(fig, report / name)
            plt.close(fig)
    return card
