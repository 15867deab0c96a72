"""The catalogue's fingerprint: a hash of everything a capture of its
objects depends on (`catalogue_hash`), so that `train` can refuse a capture
made with other objects, or with the same objects and another texture file."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

from ._catalogue import MAX_MESH_BYTES, Catalogue
from ..base import WorkbookError, regular_file

_MTLLIB = re.compile(rb"^[ \t]*mtllib[ \t]+(.+?)[ \t]*$", re.M)
_ADDED_OPTIONAL = ("centre_of_mass",)   # fields added later: left unset they leave older catalogues' hashes alone
_MAP = re.compile(rb"^[ \t]*map_\w+[ \t]+(?:-\S+[ \t]+\S+[ \t]+)*(.+?)[ \t]*$", re.M)


def _file_digest(path: Path, digest, depth: int = 0) -> None:
    """Add `path`'s name and bytes to `digest`, then those of the files it
    names that PyBullet reads too: an OBJ's `mtllib` files and an MTL's
    `map_*` images (relative to the file; a missing one counts as missing)."""
    try:
        regular_file(path, "file", MAX_MESH_BYTES)
        data = path.read_bytes()
    except (WorkbookError, OSError):
        digest.update(b"missing:" + path.name.encode())
        return
    digest.update(path.name.encode() + b"\0" + hashlib.sha256(data).digest())
    pattern = {".obj": _MTLLIB, ".mtl": _MAP}.get(path.suffix.lower())
    if pattern is not None and depth < 2:
        for ref in pattern.findall(data):
            _file_digest(path.parent / ref.decode("utf-8", "replace"), digest, depth + 1)


def catalogue_hash(catalogue: Catalogue) -> str:
    """16 hex digits of a SHA-256 over everything a capture depends on: every
    field of every object (in name order) and the bytes of every file an
    object reads (its mesh, the mesh's MTL files and the images they name,
    its texture_image). File paths count only through their contents, so a
    catalogue moved with its files keeps its hash."""
    digest = hashlib.sha256()
    for spec in sorted(catalogue, key=lambda o: o.name):
        fields = {k: (None if isinstance(v, Path) else v) for k, v in vars(spec).items()
                  if not (k in _ADDED_OPTIONAL and v is None)}
        digest.update(repr(sorted(fields.items())).encode())
        for path in (spec.mesh, spec.texture_image):
            if path is not None:
                _file_digest(path, digest)
    return digest.hexdigest()[:16]
