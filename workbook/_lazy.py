"""Loading on first use: a subpackage's public names from their private modules, and Open3D."""
from __future__ import annotations

import importlib
import importlib.util
import sys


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


def lazy_module(name: str):
    """The module `name`, executed when one of its attributes is first read
    (the standard library's importlib.util.LazyLoader), or the module itself
    if it is loaded already. For Open3D, whose import takes about a second
    (half of it its visualisation's web framework) in every process that
    imports the perception, while most processes (a capture worker, a
    command on the image grid's pipeline) never call it. A missing module
    raises ModuleNotFoundError here, as `import` would."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
