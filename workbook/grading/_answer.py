"""In the learner's kernel: call their function on the inputs the grading process sent, and write its answers back as plain data.

Nothing here judges: the grading process compares the answers with the
package's own in its process. While the learner's function runs, the
package's functions that answer the exercise (and the reference solutions,
where that file is there) raise `ReferenceUsed` when called (their code is
swapped), and a function that is one of them, or compiled from the same
source as the package's, is reported as such; the grading process scores
those answers zero.
"""
from __future__ import annotations

import importlib
import sys

from ._exchange import encodable, load, save

_CALLED: list = []
_NETWORK: list = []
_NET_EVENTS = ("socket.connect", "socket.sendto", "socket.sendmsg")


def _watch(event, args):
    if event in _NET_EVENTS:
        where = args[1] if len(args) > 1 else "?"
        _NETWORK.append(f"{event.split('.')[1]} {where!r}"[:200])
        raise PermissionError("no network while grading")


def watch_network() -> None:
    """Refuse (and note) every Python-level network call of this kernel from now on: its own messages
    go through ZeroMQ's C sockets, which this does not see."""
    sys.addaudithook(_watch)

# The package's functions a learner's answer must not call, by module.
GUARDED = {
    "workbook.sim": ("depth_to_points", "tilt_degrees"),
    "workbook.perception": ("fit_plane_ransac", "euclidean_clusters", "normal_histogram"),
    "workbook.manipulation": ("object_box",),
    "workbook.learning": ("fit_novelty", "nearest_reference"),
    "workbook.exercises._references": ("_radius_outlier", "_confusion_matrix", "_pick_request", "_grasp_width_yaw",
                                       "_novelty_threshold"),
    "workbook.exercises._requests": ("expected_request",),
    "workbook.exercises._filtering": ("expected_keep",),
    "workbook.exercises.solutions": None,       # every function, where the file is there (not in a sandbox)
}


class ReferenceUsed(Exception):
    """The learner's function called one of the package's answers."""


def _guarded_functions() -> list:
    found = []
    for module, names in GUARDED.items():
        try:
            m = importlib.import_module(module)
        except ImportError:
            continue
        names = names or [n for n in vars(m) if n.startswith("my_")]
        found += [getattr(m, n) for n in names if callable(getattr(m, n, None)) and hasattr(getattr(m, n), "__code__")]
    return list({id(f): f for f in found}.values())


def _used(name: str) -> ReferenceUsed:
    _CALLED.append(name)
    return ReferenceUsed(f"the package's own {name} was called")


def _poisoned(*args, **kwargs):
    # Runs with the swapped function's globals: reaches this module through the builtins only.
    raise __import__("workbook.grading._answer", fromlist=["_used"])._used(__import__("sys")._getframe(0).f_code.co_name)


def _poison(fn):
    """Swap `fn`'s code for `_poisoned`'s (under `fn`'s name); returns (fn, its code) to put back, or None."""
    original = fn.__code__
    try:
        fn.__code__ = _poisoned.__code__.replace(co_name=original.co_name)
    except ValueError:              # a closure: leave it to the copy check
        return None
    return fn, original


def _same_code(a, b) -> bool:
    return a.co_code == b.co_code and a.co_names == b.co_names and a.co_varnames == b.co_varnames


def answer(fn, stem: str) -> None:
    """Read the calls from `stem.in`, run `fn` on each, write `stem.out`:
    {"results": [{"ok": value} | {"raised": [name, text]} | {"unsendable": type}],
    "reference": names of the package's answers `fn` is or called}."""
    calls = load(f"{stem}.in", classes=True)
    guarded = _guarded_functions()
    code = getattr(getattr(fn, "__func__", fn), "__code__", None)
    copies = [g for g in guarded if g.__module__ != "workbook.exercises.solutions"]   # typed in, a solution is the learner's
    used = sorted({g.__name__ for g in guarded if fn is g or getattr(fn, "__func__", None) is g}
                  | {g.__name__ for g in copies if code is not None and _same_code(code, g.__code__)})
    swapped = [s for s in (_poison(g) for g in guarded) if s]
    results, before = [], len(_NETWORK)
    try:
        for args in calls:
            try:
                results.append({"ok": fn(*args)})
            except Exception as exc:            # the learner's error is reported, not raised
                results.append({"raised": [type(exc).__name__, str(exc)[:1000]]})
    finally:
        for g, original in swapped:
            g.__code__ = original
    for r in results:
        if "ok" in r and not encodable(r["ok"]):
            r["unsendable"] = type(r.pop("ok")).__name__
    save(f"{stem}.out", {"results": results, "reference": sorted(set(used + _CALLED)),
                         "network": _NETWORK[before:], "network_before": _NETWORK[:before]})
