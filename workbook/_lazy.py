"""Lazy public names for a subpackage: each name is imported from its private module on first use."""
from __future__ import annotations

import importlib


def attach(package: str, table: dict):
    """`__getattr__`, `__dir__` and `__all__` for the subpackage `package`.

    `table` maps each private module (``"_camera"``) to the public names it
    defines. A name loads its module only when first asked for, so importing a
    subpackage for one light name (the command line's `--help`, a worker that
    needs the files' readers) does not load Open3D, scikit-learn or Matplotlib.
    """
    where = {name: module for module, names in table.items() for name in names}
    names = sorted(where)

    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        return value

    def __dir__():
        return names

    return __getattr__, __dir__, names
