"""What every command of the CLI shares: stdout kept for the JSON alone,
the text tables, the Dask options and JSON for NumPy values."""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys

import numpy as np

from ..base import Backend


def flush_c_stdio():
    """Flush C's stdio buffers (PyBullet and Open3D print through them)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def quiet_stdout(enabled: bool = True):
    """While enabled, stdout is kept for the JSON alone: what Python code
    prints goes to stderr, and what C libraries print at the file-descriptor
    level (PyBullet's banner and warnings, Open3D's) is dropped."""
    if not enabled:
        yield
        return
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    flush_c_stdio()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def backend(args):
    """The scaleout.Backend that --workers, --scheduler and --local-cluster (or the environment) ask for."""
    return Backend.from_options(getattr(args, "workers", -1), args.scheduler, args.local_cluster)


def table(rows, headers) -> str:
    """`rows` (lists of cells) under `headers` as aligned text: the first
    column left-aligned, the others right-aligned, a rule under the headers."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = lambda r: "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
    return "\n".join([line(cells[0]), "  ".join("-" * w for w in widths)] + [line(r) for r in cells[1:]])


def jsonable(o):
    """json.dumps's `default`: a NumPy array as a list, anything else as its str."""
    return o.tolist() if isinstance(o, np.ndarray) else str(o)
