"""Loading on first use: a subpackage's public names from their private modules, and Open3D."""
from __future__ import annotations

import importlib
import importlib.util
import sys
import types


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


class _OnFirstUse(types.ModuleType):
    """Stands for a module not imported yet: reading an attribute imports it
    (`importlib.import_module`, under the import system's own lock, so two
    threads cannot see it half made, and a failed import leaves nothing
    behind to fail differently next time) and reads the attribute there."""

    def __getattr__(self, attr: str):
        name = object.__getattribute__(self, "__name__")
        return getattr(sys.modules.get(name) or importlib.import_module(name), attr)


def lazy_module(name: str):
    """The module `name` if it is imported already, else a stand-in that
    imports it when one of its attributes is first read. For Open3D, whose
    import takes about a second (half of it its visualisation's web
    framework) in every process that imports the perception, while many
    never call it: a capture worker on the built-in catalogue, the image
    grid's pipeline, a command that only loads a model. The stand-in is not
    put in `sys.modules`: `import open3d` elsewhere imports the real thing."""
    if name in sys.modules:
        return sys.modules[name]
    if importlib.util.find_spec(name) is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    return _OnFirstUse(name)
