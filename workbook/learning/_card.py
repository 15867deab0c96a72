"""The classifier's files, and the checks that let an untrusted one in.

A model is three files side by side: the fitted pipeline as a skops archive
(`name.skops`, never a pickle), its model card as JSON (`name.card.json`)
and the unknown-object test's reference views as an .npz of plain arrays
(`name.novelty.npz`). `write_model_files` writes them so that the same model
gives the same bytes; `read_model_files` treats every one of them as
untrusted: it refuses a pickle outright, any type but the pipeline's exact
ones, a card that is not this model's or whose feature configuration is not
the caller's. `workbook.learning.load_model` builds the Classifier.
"""
from __future__ import annotations

import hashlib
import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import skops.io as sio
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC, LinearSVC

from ..base import (valid_name, WorkbookError, excerpt, atomic_write, atomic_write_text, checked_path, read_bytes,
    read_json, regular_file)
from ..perception import FeatureConfig
from ._versions import check_versions

CARD_SUFFIX = ".card.json"


def card_path(model_path) -> Path:
    """The model card's path: `name.card.json` beside `name.skops`."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.name.removesuffix(".skops") + CARD_SUFFIX)


def novelty_path(model_path) -> Path:
    """The unknown-object reference's path: `name.novelty.npz` beside `name.skops`."""
    return Path(model_path).with_suffix(".novelty.npz")


def write_model_files(path, model, card: dict, novelty: dict | None = None) -> tuple:
    """Write the fitted pipeline `model` with skops and its `card` as JSON
    beside it, atomically; with `novelty` (see classifier.fit_novelty), also
    its reference views as an .npz (arrays only, no pickle), whose hash goes
    on the card. Returns (model path, card path)."""
    path = Path(path)
    if path.suffix != ".skops":
        raise WorkbookError(f"expected a .skops file name, got {path.name!r}", file=path)
    atomic_write(path, lambda tmp: normalised_zip(sio.dumps(model), tmp))
    if "classes" in card:
        card = {**card, "binding": model_binding(path.read_bytes(), card["classes"])}
    if novelty is not None:
        arrays = {"reference": novelty["reference"], "labels": novelty["labels"]}
        atomic_write(novelty_path(path), lambda tmp: write_npz(arrays, tmp))
        card = {**card, "novelty": {**{k: v for k, v in novelty.items() if k not in arrays},
                                    "file": novelty_path(path).name,
                                    "sha256": hashlib.sha256(novelty_path(path).read_bytes()).hexdigest()[:16]}}
    atomic_write_text(card_path(path), json.dumps(card, indent=2, sort_keys=True) + "\n")
    return path, card_path(path)


def write_npz(arrays: dict, out: str):
    """An .npz (NumPy arrays, no pickles) with fixed time stamps: the same arrays give the same bytes."""
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as dst:
        for name, array in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            dst.writestr(info, buf.getvalue())


def normalised_zip(data: bytes, out: str):
    """Rewrite a skops archive so that the same model gives the same bytes:
    skops names arrays and memo entries after object addresses and stamps the
    current time; number them in order of appearance and use a fixed time."""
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


MAX_MODEL_BYTES = 100_000_000      # a workbook model is under 1 MB
MAX_MODEL_UNPACKED = 500_000_000   # bytes of all the archive's members once decompressed
MAX_SCHEMA_BYTES = 20_000_000
MAX_CARD_BYTES = 1_000_000
MAX_NOVELTY_BYTES = 100_000_000
MAX_CLASSES = 100

# The exact types a workbook model (make_model's pipeline, fitted) is made of, as skops
# stores them: (module, class, skops loader). A schema naming anything else is refused
# before skops builds a single object, whatever skops itself would trust.
MODEL_NODES = frozenset({
    ("builtins", "dict", "DictNode"), ("builtins", "list", "ListNode"), ("builtins", "tuple", "TupleNode"),
    ("builtins", "str", "JsonNode"), ("builtins", "int", "JsonNode"), ("builtins", "float", "JsonNode"),
    ("builtins", "bool", "JsonNode"), ("builtins", "NoneType", "JsonNode"), ("builtins", "str", "TypeNode"),
    ("numpy", "ndarray", "NdArrayNode"), ("numpy", "float64", "NdArrayNode"), ("numpy", "float32", "NdArrayNode"),
    ("numpy", "int32", "NdArrayNode"), ("numpy", "int64", "NdArrayNode"),
    ("sklearn.pipeline", "Pipeline", "ObjectNode"),
    ("sklearn.preprocessing._data", "StandardScaler", "ObjectNode"),
    ("sklearn.svm._classes", "SVC", "ObjectNode"), ("sklearn.svm._classes", "LinearSVC", "ObjectNode"),
})
# What skops.io.load is told to trust: the estimator types above, by exact name, nothing by prefix.
TRUSTED_TYPES = ("sklearn.pipeline.Pipeline", "sklearn.preprocessing._data.StandardScaler",
                 "sklearn.svm._classes.SVC", "sklearn.svm._classes.LinearSVC")


def _schema_types(schema) -> list:
    """Every (module, class, loader) named in a skops schema, depth first.
    A node with any other key layout is reported as its own kind."""
    found, stack = [], [schema]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            if "__class__" in node or "__loader__" in node:
                found.append((node.get("__module__"), node.get("__class__"), node.get("__loader__")))
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return found


def model_binding(model_bytes: bytes, classes) -> str:
    """The card's `binding`: sha256 of the model file's bytes and the class
    names in order (16 hex digits). A card is accepted only beside the model
    it was written for, with its classes in the model's order: it catches a
    card copied from another model or edited by hand, not a forgery."""
    return hashlib.sha256(model_bytes + b"\n" + json.dumps(list(classes)).encode()).hexdigest()[:16]


def _archive_schema(data: bytes, path: Path):
    """The schema of a skops archive (its bytes, read from `path`), after
    bounding the archive's members."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = archive.infolist()
            if len(members) > 10_000 or sum(m.file_size for m in members) > MAX_MODEL_UNPACKED:
                raise WorkbookError(f"the archive unpacks to more than {MAX_MODEL_UNPACKED} bytes or 10000 files",
                                    file=path)
            names = {m.filename: m for m in members}
            if "schema.json" not in names:
                raise WorkbookError("not a skops model file (no schema.json in the archive)", file=path)
            if names["schema.json"].file_size > MAX_SCHEMA_BYTES:
                raise WorkbookError(f"its schema is larger than {MAX_SCHEMA_BYTES} bytes", file=path)
            text = archive.read("schema.json")
        return json.loads(text.decode("utf-8"))
    except WorkbookError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, UnicodeDecodeError, ValueError, RecursionError, OSError,
            EOFError, NotImplementedError) as exc:
        raise WorkbookError(f"corrupted or foreign model file ({type(exc).__name__})", file=path) from None


def _card_error(cpath, field, problem):
    return WorkbookError(problem, file=cpath, field=field)


def read_card(cpath: Path) -> dict:
    """A model card (JSON), every field the workbook uses checked by type
    and range; a WorkbookError names the card and the field."""
    card = read_json(cpath, "model card", MAX_CARD_BYTES, problem="the model card is not valid: ")
    if not isinstance(card, dict):
        raise WorkbookError("the model card is not valid: expected a JSON object with a 'features' section", file=cpath)
    features = card.get("features")
    if not isinstance(features, dict) or not isinstance(features.get("key"), str):
        raise _card_error(cpath, "features", "the model card is not valid: expected a 'features' section with a key")
    classes = card.get("classes")
    if (not isinstance(classes, list) or not 2 <= len(classes) <= MAX_CLASSES
            or not all(valid_name(c) for c in classes) or len(set(classes)) != len(classes)):
        raise _card_error(cpath, "classes", f"expected a list of 2 to {MAX_CLASSES} different object names, "
                          f"got {excerpt(classes)}")
    if not isinstance(card.get("binding"), str):
        raise _card_error(cpath, "binding", "missing: this card was not written by this workbook's "
                          "`python -m workbook train`; retrain the model")
    if "novelty" in card:
        test = card["novelty"]
        if not isinstance(test, dict):
            raise _card_error(cpath, "novelty", f"expected a mapping, got {excerpt(test)}")
        name = test.get("file")
        if not (isinstance(name, str) and name == Path(name).name and name not in (".", "..")
                and name.endswith(".npz") and len(name) <= 200 and "\x00" not in name and "\\" not in name):
            raise _card_error(cpath, "novelty.file", "expected the name of an .npz file beside the model "
                              f"(no folders), got {excerpt(name)}")
        if not (isinstance(test.get("sha256"), str) and len(test["sha256"]) == 16):
            raise _card_error(cpath, "novelty.sha256", f"expected 16 hex digits, got {excerpt(test.get('sha256'))}")
        threshold = test.get("threshold")
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not (
                np.isfinite(threshold) and threshold >= 0):
            raise _card_error(cpath, "novelty.threshold", f"expected a number >= 0, got {excerpt(threshold)}")
    return card


def _check_pipeline(model, path: Path, n_classes: int, n_features: int):
    """Refuse anything but make_model's pipeline, fitted on `n_features`
    features and `n_classes` classes 0..n_classes-1, that runs."""
    steps = getattr(model, "steps", None) if type(model) is Pipeline else None
    if not (isinstance(steps, list) and len(steps) == 2 and all(isinstance(s, tuple) and len(s) == 2 for s in steps)
            and [s[0] for s in steps] == ["scale", "svm"] and type(steps[0][1]) is StandardScaler
            and type(steps[1][1]) in (SVC, LinearSVC)):
        raise WorkbookError(f"expected the workbook's pipeline (StandardScaler, then SVC or LinearSVC), got "
                            f"{excerpt(type(model).__name__)}", file=path)
    svm = steps[1][1]
    classes = getattr(svm, "classes_", None)
    if not (isinstance(classes, np.ndarray) and classes.shape == (n_classes,)
            and np.array_equal(classes, np.arange(n_classes))):
        raise WorkbookError(f"the model is not fitted on the card's {n_classes} classes", file=path)
    if getattr(model, "n_features_in_", None) != n_features:
        raise WorkbookError(f"the model takes {excerpt(getattr(model, 'n_features_in_', None))} features, "
                            f"these features have {n_features}", file=path)
    try:
        with np.errstate(all="ignore"):
            scores = np.asarray(model.decision_function(np.zeros((2, n_features))))
    except Exception as exc:  # a tampered estimator fails in many ways
        raise WorkbookError(f"the model does not run ({type(exc).__name__})", file=path) from None
    if scores.shape not in ((2, n_classes), (2,)) or (scores.ndim == 1 and n_classes != 2):
        raise WorkbookError(f"the model gives scores of shape {scores.shape} for {n_classes} classes", file=path)


def _load_novelty(npath: Path, card: dict, n_classes: int, config: FeatureConfig) -> dict:
    """The unknown-object test's reference views, checked: exactly the arrays
    reference (M, 3 * colour_bins) finite >= 0 and labels (M,) in
    [0, n_classes), every class with at least one reference view."""
    data = read_bytes(npath, "unknown-object reference", MAX_NOVELTY_BYTES)
    if hashlib.sha256(data).hexdigest()[:16] != card["novelty"]["sha256"]:
        raise WorkbookError("does not match its model card (hash); retrain with `python -m workbook train`",
                            file=npath)
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = {m.filename: m for m in archive.infolist()}
            if set(members) != {"reference.npy", "labels.npy"}:
                raise WorkbookError(f"expected the arrays reference and labels, got {excerpt(sorted(members))}",
                                    file=npath)
            if sum(m.file_size for m in members.values()) > 4 * MAX_NOVELTY_BYTES:
                raise WorkbookError("its arrays are too large", file=npath)
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            reference, labels = z["reference"], z["labels"]
    except WorkbookError:
        raise
    except Exception as exc:  # numpy and zipfile raise many kinds on a corrupted file
        raise WorkbookError(f"unreadable unknown-object reference ({type(exc).__name__})", file=npath) from None
    width = 3 * config.colour_bins
    if not (reference.ndim == 2 and reference.shape[1] == width and len(reference) > 0
            and reference.dtype.kind == "f"):
        raise WorkbookError(f"reference: expected a (M, {width}) float array with M > 0, got {reference.dtype} "
                            f"{reference.shape}", file=npath)
    if not (labels.shape == (len(reference),) and labels.dtype.kind in "iu"):
        raise WorkbookError(f"labels: expected ({len(reference)},) whole numbers, got {labels.dtype} {labels.shape}",
                            file=npath)
    if not (np.isfinite(reference).all() and (reference >= 0).all()):
        raise WorkbookError("reference: expected finite histogram values >= 0", file=npath)
    if not np.array_equal(np.unique(labels), np.arange(n_classes)):
        raise WorkbookError(f"labels: expected every class 0..{n_classes - 1} to have reference views", file=npath)
    return {"reference": reference.astype(np.float64), "labels": labels.astype(np.int64)}


def _model_bytes(path: Path) -> bytes:
    """The bytes of a model file, after refusing a pickle (by name or by its
    first byte), anything but a regular file of at most MAX_MODEL_BYTES, and
    an archive whose schema names a type outside MODEL_NODES."""
    if path.suffix.lower() in (".pkl", ".pickle", ".joblib", ".sav"):
        raise WorkbookError("refusing a pickle file: pickles can run any code when loaded. Models are "
                            "skops files; retrain with `python -m workbook train`", file=path)
    if not path.exists() and not path.is_symlink():
        raise WorkbookError("model file not found", file=path)
    regular_file(path, "model file", MAX_MODEL_BYTES)   # its size, before a byte is read
    model_bytes = read_bytes(path, "model file", MAX_MODEL_BYTES)   # read once: checked and loaded from memory
    head = model_bytes[:4]
    if head[:1] == b"\x80":
        raise WorkbookError("refusing a pickle file: pickles can run any code when loaded. Models are "
                            "skops files; retrain with `python -m workbook train`", file=path)
    if head != b"PK\x03\x04":
        raise WorkbookError("not a skops model file (expected a zip archive)", file=path)
    schema = _archive_schema(model_bytes, path)
    for module, cls, loader in _schema_types(schema):
        if (module, cls, loader) not in MODEL_NODES:
            raise WorkbookError(f"refusing a model that holds the type {excerpt(f'{module}.{cls}', 80)} "
                                f"({excerpt(loader)}): a workbook model holds only its pipeline's types", file=path)
    return model_bytes


def read_model_files(path, config: FeatureConfig) -> tuple:
    """(pipeline, card, reference) from a .skops file, its card and its
    unknown-object reference: the fitted make_model pipeline, the card as
    plain JSON, and {"reference" (M, 3 * colour_bins) float64, "labels" (M,)
    int64} (None if the card has no unknown-object test). Every one of these
    files may come from someone else, so reading trusts nothing it has not
    checked:

    * the file: a regular file of at most MAX_MODEL_BYTES; a pickle is
      refused outright (a pickle runs code when loaded);
    * the archive: bounded once unpacked; its schema may name only the exact
      types in MODEL_NODES (make_model's pipeline and the NumPy arrays in
      it), so no function or foreign class is ever built;
    * the card: every field by type and range (`read_card`), its `binding`
      to this model file and its class order, its feature configuration
      against `config`;
    * the object skops builds: make_model's pipeline, fitted on the card's
      classes and these features, and it runs; anything else is refused,
      never replaced by the default model;
    * the unknown-object reference: beside the model, matching the card's
      hash, arrays of the expected shapes.
    """
    path = checked_path(path, "model file")
    model_bytes = _model_bytes(path)
    cpath = card_path(path)
    if not cpath.exists():
        raise WorkbookError(f"the model card {cpath.name} is missing beside the model", file=path)
    card = read_card(cpath)
    if model_binding(model_bytes, card["classes"]) != card["binding"]:
        raise WorkbookError("the card does not belong to this model file, or its classes are not in the model's "
                            "order (binding); retrain with `python -m workbook train`", file=cpath, field="binding")
    if card["features"].get("key") != config.key():
        raise WorkbookError(
            f"the model was trained with other features ({_describe(card['features'])}) than these "
            f"({_describe({**config.as_dict(), 'key': config.key()})}); retrain it with "
            f"`python -m workbook train --out {path}`", file=path)
    check_versions(card, cpath, path)
    try:
        model = sio.loads(model_bytes, trusted=list(TRUSTED_TYPES))
    except Exception as exc:  # skops raises many kinds on a corrupted archive
        raise WorkbookError(f"corrupted model file ({type(exc).__name__})", file=path) from None
    n_classes = len(card["classes"])
    _check_pipeline(model, path, n_classes, config.size)
    reference = None
    if "novelty" in card:
        npath = path.parent / card["novelty"]["file"]
        if not npath.exists():
            raise WorkbookError(f"the unknown-object reference {npath.name} is missing beside the model", file=path)
        reference = _load_novelty(npath, card, n_classes, config)
    return model, card, reference


def _describe(features: dict) -> str:
    keys = ("colour_space", "colour_bins", "normal_bins", "normal_radius", "extents", "version")
    return ", ".join(f"{k}={features.get(k)}" for k in keys)


