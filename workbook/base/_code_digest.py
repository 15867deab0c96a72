"""A digest of the code this process runs: the package's .py files and its built-in data, hashed once per process.

A run's tasks travel to worker processes, which import the package from disk
when they start; a worker started after the files changed (a worker loky
replaced because its memory grew, a Dask worker restarted by its nanny, a
merge into the checkout between the run's start and the workers') would run
other code than the process that started the run. `code_digest()` names
what this process loaded: it is taken the first time it is asked for, which
`workbook.base._scaleout` does as it is imported, before a worker's task
module loads; `code_digest_now()` hashes the files again, to see whether
they still are what they were.

The digest covers every ``*.py`` file under the package's folder and every
file under its built-in `data/` and `models/` folders, each by its path
relative to its folder and its bytes, so a checkout and the wheel built from
it give the same digest. A user's own files (`--catalogue`, `--model`) are
not part of it.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from ._resources import KINDS, resource_dir

PACKAGE = Path(__file__).resolve().parents[1]


def package_files() -> list:
    """(name in the digest, path) of each file the digest covers, sorted by
    name: `workbook/...py` for the package's code, `data/...` and
    `models/...` for the built-in data (caches and hidden files left out)."""
    found = [(f"workbook/{p.relative_to(PACKAGE).as_posix()}", p) for p in PACKAGE.rglob("*.py")]
    for kind in KINDS:
        folder = resource_dir(kind)
        found += [(f"{kind}/{p.relative_to(folder).as_posix()}", p) for p in folder.rglob("*") if p.is_file()]
    return sorted((name, path) for name, path in found
                  if "__pycache__" not in name and not any(part.startswith(".") for part in name.split("/")))


def code_digest_now() -> str:
    """The SHA-256 (hex) of the package's files as they are on disk now: each
    file's name, its length and its bytes. A file that cannot be read counts
    by its name and the error's name, so the digest still differs."""
    h = hashlib.sha256()
    for name, path in package_files():
        try:
            data = path.read_bytes()
        except OSError as exc:
            data = f"unreadable: {type(exc).__name__}".encode()
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """This process's digest of the package (`code_digest_now` the first time
    it is asked for, the same string ever after)."""
    _SEEN["stats"] = _stats()
    return code_digest_now()


_SEEN = {"stats": None}   # the files' (name, size, mtime) when their content last matched code_digest()


def _stats() -> tuple:
    """(name, size, modification time in ns) of each file the digest covers: a cheap sign that none changed."""
    out = []
    for name, path in package_files():
        try:
            st = path.stat()
            out.append((name, st.st_size, st.st_mtime_ns))
        except OSError:
            out.append((name, -1, -1))
    return tuple(out)


def files_changed() -> bool:
    """Whether the package's files on disk now differ in content from those
    this process's `code_digest()` names. The files' sizes and modification
    times are compared first (a few stat calls); only when one of them moved
    are the bytes hashed again, so a file touched but not changed is no
    change, and the answer never rests on a clock."""
    digest = code_digest()
    stats = _stats()
    if stats == _SEEN["stats"]:
        return False
    if code_digest_now() != digest:
        return True
    _SEEN["stats"] = stats
    return False
