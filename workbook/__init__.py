"""Tabletop Perception Workbook: the package behind the notebooks.

One subpackage per layer, lowest first: base, geometry, world, sim, view,
perception, learning, recognition, manipulation, jobs, exercises, grading,
cli. A subpackage imports only from those below it, and everything outside a
subpackage uses the names its `__init__` exports (tests/test_layers.py
checks both; docs/layout.md draws the layers).

`quick()` tells whether the quick mode for tests is on (WORKBOOK_QUICK=1).
"""
from __future__ import annotations

import os

__version__ = "0.1.0"

# The workbook shows 3D with meshcat; keep Open3D from starting its own
# WebRTC visualiser (and printing about it) when imported in Jupyter.
os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")


def quick() -> bool:
    """True when WORKBOOK_QUICK is set to 1/true/yes: notebooks and commands
    then use small sizes so the test suite stays fast. Read at call time."""
    return os.environ.get("WORKBOOK_QUICK", "").strip().lower() in ("1", "true", "yes", "on")


from . import _moved  # noqa: E402
from .base import WorkbookError, quiet_import  # noqa: E402

_moved.install()

# PyBullet prints a build-time banner on stderr when first imported. Import it
# here, quietly, before any module of the package imports it (in a command and
# in its worker processes alike), so that an error stays the only line on stderr.
quiet_import("pybullet")

__all__ = ["quick", "WorkbookError", "__version__"]
