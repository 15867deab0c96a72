"""The baseline of a side-by-side benchmark: another checkout's `workbook` package, imported as `workbook_main`.

    python bench/run.py --against DIR     # DIR/workbook_main: e.g. main's package, renamed
    (git archive main workbook | tar -x -C DIR && mv DIR/workbook DIR/workbook_main)

`their(DIR, "jobs")` is that package's `workbook_main.jobs`. The package
imports its own modules relatively, so both copies live in one process
and the benchmark alternates between them: the same machine, load and
libraries for both sides.
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path


def their(folder, module: str):
    """The module `workbook_main.<module>` of the package in `folder` (a path)."""
    root = str(Path(folder).resolve())
    if not (Path(root) / "workbook_main" / "__init__.py").is_file():
        raise SystemExit(f"{folder}: no workbook_main package here (see bench/_against.py)")
    loaded = sys.modules.get("workbook_main")
    if loaded is not None and Path(loaded.__file__).resolve().parent.parent != Path(root):
        # another folder's package was imported before (a test's): forget it, modules and path
        for name in [n for n in sys.modules if n == "workbook_main" or n.startswith("workbook_main.")]:
            del sys.modules[name]
        sys.path[:] = [p for p in sys.path if p != str(Path(loaded.__file__).resolve().parent.parent)]
    if root not in sys.path:
        sys.path.insert(0, root)
    return importlib.import_module(f"workbook_main.{module}")
