"""A capture folder read back as untrusted files: its manifest and its chunks, checked, and their clusters."""
from __future__ import annotations

import hashlib
import re
import zipfile
from pathlib import Path

import numpy as np

from ..base import WorkbookError, checked_path, excerpt, read_json, regular_file, valid_name
from ..geometry import Cloud
from ..world import MAX_OBJECTS

MAX_MANIFEST_BYTES = 1_000_000
MAX_CHUNK_BYTES = 200_000_000        # one chunk file; a chunk of 25 views is about 1 MB
MAX_CHUNK_UNPACKED = 1_000_000_000   # its arrays once decompressed
CHUNK_ARRAYS = {"views": 1, "sizes": 1, "purity": 1, "viewpoints": 2, "missed": 1,
                "points": 2, "colors": 2, "normals": 2, "weights": 1}   # name: dimensions
_CHUNK_NAME = re.compile(r"[A-Za-z0-9_]{1,64}_[0-9]{4,}\.npz")


def load_capture(out) -> dict:
    """Every stored cluster of a capture folder: `clusters` (list of Clouds),
    `labels` (K,) object indices, `names`, `missed` views, and `hash`.
    Only files named as chunks are read: a hidden temporary file that a
    write killed half-way left in chunks/ (`.name_0000.xyz.npz`) is not."""
    out = checked_path(out, "capture folder")
    manifest_path = out / "capture.json"
    if not (manifest_path.exists() or manifest_path.is_symlink()):
        raise WorkbookError("no capture here (capture.json is missing): run `python -m workbook capture` first",
                            file=out)
    manifest = read_manifest(manifest_path)
    names = manifest["objects"]
    clusters, labels, missed = [], [], 0
    digest = hashlib.sha256()
    for path in chunk_files(out, names):
        name = path.stem.rsplit("_", 1)[0]
        arrays = read_chunk(path)
        digest.update(path.name.encode())
        for key in ("views", "points", "colors", "normals", "weights"):   # all that training reads
            digest.update(arrays[key].tobytes())
        bounds = np.concatenate([[0], np.cumsum(arrays["sizes"])])
        for k in range(len(arrays["sizes"])):
            s = slice(bounds[k], bounds[k + 1])
            clusters.append(Cloud(arrays["points"][s], arrays["colors"][s], weights=arrays["weights"][s],
                                  viewpoint=arrays["viewpoints"][k], normals=arrays["normals"][s]))
            labels.append(names.index(name))
        missed += len(arrays["missed"])
    return {"clusters": clusters, "labels": np.array(labels, dtype=np.int64), "names": names, "missed": missed,
            "hash": digest.hexdigest()[:16], "manifest": manifest}


def chunk_files(out: Path, names) -> list:
    """The chunk files of capture folder `out` for objects `names`, sorted:
    `chunks/<name>_<index>.npz` only (a temporary file, hidden, is left out)."""
    files = (p for p in sorted((out / "chunks").glob("*.npz")) if _CHUNK_NAME.fullmatch(p.name))
    return [p for p in files if p.stem.rsplit("_", 1)[0] in names]


def read_manifest(path) -> dict:
    """A capture's capture.json, checked: a JSON object with `objects` (a
    list of different object names), `config` (with whole numbers `seed`
    and `samples_per_object`), `catalogue` and `catalogue_hash` (strings)."""
    path = Path(path)
    manifest = read_json(path, "capture manifest", MAX_MANIFEST_BYTES)
    if not isinstance(manifest, dict):
        raise WorkbookError(f"expected a JSON object, got {excerpt(manifest)}", file=path)
    objects = manifest.get("objects")
    if (not isinstance(objects, list) or not 0 < len(objects) <= MAX_OBJECTS or not all(map(valid_name, objects))
            or len(set(objects)) != len(objects)):
        raise WorkbookError(f"expected a list of different object names, got {excerpt(objects)}", file=path,
                            field="objects")
    config = manifest.get("config")
    if not isinstance(config, dict):
        raise WorkbookError(f"expected a mapping, got {excerpt(config)}", file=path, field="config")
    for key in ("seed", "samples_per_object"):
        value = config.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise WorkbookError(f"expected a whole number >= 0, got {excerpt(value)}", file=path, field=f"config.{key}")
    for key in ("catalogue", "catalogue_hash"):
        if not isinstance(manifest.get(key), str):
            raise WorkbookError(f"expected a string, got {excerpt(manifest.get(key))}", file=path, field=key)
    return manifest


def read_chunk(path) -> dict:
    """The arrays of one capture chunk, checked: exactly CHUNK_ARRAYS (no
    pickles), bounded once decompressed, of consistent lengths (`sizes`
    adding up to the points), finite, and of the expected widths."""
    path, _ = regular_file(path, "capture chunk", MAX_CHUNK_BYTES)
    hint = "; delete it and capture again"
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
            if sum(m.file_size for m in members) > MAX_CHUNK_UNPACKED:
                raise WorkbookError(f"unpacks to more than {MAX_CHUNK_UNPACKED} bytes{hint}", file=path)
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in CHUNK_ARRAYS if k not in z.files]
            if missing:
                raise WorkbookError(f"an unreadable capture chunk: no array {missing[0]!r}{hint}", file=path)
            arrays = {k: z[k] for k in CHUNK_ARRAYS}
    except WorkbookError:
        raise
    except Exception as exc:  # zipfile and numpy raise many kinds on a corrupted file
        raise WorkbookError(f"an unreadable capture chunk ({type(exc).__name__}){hint}", file=path) from None
    for key, ndim in CHUNK_ARRAYS.items():
        a = arrays[key]
        if a.ndim != ndim or a.dtype.kind not in "iuf" or (ndim == 2 and a.shape[1] != 3):
            raise WorkbookError(f"{key}: expected a {'(N, 3)' if ndim == 2 else '1-D'} numeric array, got "
                                f"{a.dtype} {a.shape}{hint}", file=path)
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise WorkbookError(f"{key}: holds NaN or infinite values{hint}", file=path)
    sizes, n = arrays["sizes"], len(arrays["points"])
    if sizes.dtype.kind not in "iu" or (sizes < 0).any() or int(sizes.sum()) != n:
        raise WorkbookError(f"sizes: expected counts >= 0 adding up to the {n} points{hint}", file=path)
    if any(len(arrays[k]) != n for k in ("colors", "normals", "weights")):
        raise WorkbookError(f"points, colors, normals and weights: expected {n} rows each{hint}", file=path)
    if any(len(arrays[k]) != len(sizes) for k in ("views", "purity", "viewpoints")):
        raise WorkbookError(f"views, purity and viewpoints: expected one per stored view ({len(sizes)}){hint}",
                            file=path)
    return arrays

