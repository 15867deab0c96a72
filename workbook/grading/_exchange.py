"""Plain data between the grading process and a learner's kernel: a JSON tree with its NumPy arrays in an .npz, never pickle.

`save(stem, value)` writes `stem.json` and `stem.npz`; `load(stem)` reads
them back. Tuples, lists, dicts (any plain keys), strings, numbers, None,
NumPy arrays and scalars of numbers or booleans keep their types. Frozen
dataclasses of the workbook (a DropBox sent to the learner) are written too,
and read back only where `classes=True` (in the kernel, never in the
grading process). `load` refuses files over `max_bytes` and anything else
with `ExchangeError`.
"""
from __future__ import annotations

import dataclasses
import importlib
import json
import os

import numpy as np

MAX_BYTES = 64 * 2 ** 20
_KINDS = "biufc"          # bool, int, unsigned, float, complex: no objects, no strings, no records


class ExchangeError(ValueError):
    """The data cannot be written as plain data, or the files are not plain data."""


def _encode(value, arrays: list):
    if value is None or isinstance(value, (bool, int, float, str)) and not isinstance(value, np.generic):
        return value
    if isinstance(value, (np.ndarray, np.generic)):
        a = np.asarray(value)
        if a.dtype.kind not in _KINDS:
            raise ExchangeError(f"an array of {a.dtype} is not plain numbers")
        arrays.append(a)
        return {"s" if isinstance(value, np.generic) else "a": f"a{len(arrays) - 1}"}
    if isinstance(value, tuple):
        return {"t": [_encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, dict):
        return {"d": [[_encode(k, arrays), _encode(v, arrays)] for k, v in value.items()]}
    if dataclasses.is_dataclass(value) and type(value).__module__.startswith("workbook."):
        fields = {f.name: _encode(getattr(value, f.name), arrays) for f in dataclasses.fields(value)}
        return {"c": f"{type(value).__module__}:{type(value).__qualname__}", "f": fields}
    raise ExchangeError(f"a {type(value).__name__} is not plain data")


def _decode(node, arrays, classes: bool):
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if isinstance(node, list):
        return [_decode(v, arrays, classes) for v in node]
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise ExchangeError("not a node of the exchange format")
    (tag, body), = list(node.items())[:1]
    if tag in ("a", "s"):
        if not isinstance(body, str) or body not in arrays.files:
            raise ExchangeError(f"no array {body!r}")
        a = arrays[body]
        if a.dtype.kind not in _KINDS:
            raise ExchangeError(f"an array of {a.dtype} is not plain numbers")
        return a[()] if tag == "s" else a
    if tag == "t":
        return tuple(_decode(v, arrays, classes) for v in body)
    if tag == "d":
        pairs = [(_decode(k, arrays, classes), _decode(v, arrays, classes)) for k, v in body]
        return {(k.item() if isinstance(k, np.generic) else k): v for k, v in pairs}
    if tag == "c" and classes:
        module, _, name = body.partition(":")
        if not module.startswith("workbook."):
            raise ExchangeError(f"not a workbook class: {body}")
        cls = getattr(importlib.import_module(module), name)
        return cls(**{k: _decode(v, arrays, classes) for k, v in node["f"].items()})
    raise ExchangeError(f"unknown tag {tag!r}")


def encodable(value) -> bool:
    """Whether `save` can write `value`."""
    try:
        _encode(value, [])
    except (ExchangeError, RecursionError):
        return False
    return True


def save(stem, value) -> None:
    """Write `value` as `stem.json` and `stem.npz` (ExchangeError if it is not plain data)."""
    arrays: list = []
    tree = _encode(value, arrays)
    np.savez(f"{stem}.npz", **{f"a{i}": a for i, a in enumerate(arrays)})
    with open(f"{stem}.json", "w") as f:
        json.dump(tree, f)


def load(stem, *, classes: bool = False, max_bytes: int = MAX_BYTES):
    """Read what `save` wrote; ExchangeError for anything else."""
    try:
        for ext in (".json", ".npz"):
            if os.path.islink(f"{stem}{ext}") or os.path.getsize(f"{stem}{ext}") > max_bytes:
                raise ExchangeError(f"{stem}{ext} is a link or over {max_bytes} bytes")
        with open(f"{stem}.json") as f:
            tree = json.load(f)
        with np.load(f"{stem}.npz", allow_pickle=False) as arrays:
            if sum(arrays[k].nbytes for k in arrays.files) > 4 * max_bytes:
                raise ExchangeError("the arrays are too large")
            return _decode(tree, arrays, classes)
    except ExchangeError:
        raise
    except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError, EOFError) as exc:
        raise ExchangeError(f"{type(exc).__name__}: {exc}") from None
    except Exception as exc:          # a damaged zip file raises BadZipFile and others: still not plain data
        raise ExchangeError(f"{type(exc).__name__}: {exc}") from None
