"""The modules that moved into subpackages, still importable by their old paths for one release, with a warning.

A notebook saved against an old path (``from workbook.camera import Camera``)
keeps running: the old name is the new module itself, and importing it warns
with a FutureWarning naming the subpackage to import from instead. The table
is the one place that knows the old paths; it goes in the next release.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

MOVED = {
    "workbook.camera": "workbook.sim._camera",
    "workbook.capture": "workbook.learning",
    "workbook.card": "workbook.learning._card",
    "workbook.catalogue": "workbook.world._catalogue",
    "workbook.classifier": "workbook.learning._classifier",
    "workbook.cli_args": "workbook.cli._args",
    "workbook.cli_commands": "workbook.cli._dispatch",
    "workbook.cli_common": "workbook.cli._common",
    "workbook.cli_perception": "workbook.cli",
    "workbook.cli_recognition": "workbook.cli",
    "workbook.cli_run": "workbook.cli",
    "workbook.cloud": "workbook.geometry._cloud",
    "workbook.clustering": "workbook.perception._clustering",
    "workbook.clutter": "workbook.jobs._clutter",
    "workbook.collision": "workbook.sim._collision",
    "workbook.comparator": "workbook.perception._comparator",
    "workbook.errors": "workbook.base._errors",
    "workbook.exercises.camera": "workbook.exercises._camera",
    "workbook.exercises.clustering": "workbook.exercises._clustering",
    "workbook.exercises.confusion": "workbook.exercises._confusion",
    "workbook.exercises.filtering": "workbook.exercises._filtering",
    "workbook.exercises.grasp": "workbook.exercises._grasp",
    "workbook.exercises.histogram": "workbook.exercises._histogram",
    "workbook.exercises.novelty": "workbook.exercises._novelty",
    "workbook.exercises.plane": "workbook.exercises._plane",
    "workbook.exercises.requests": "workbook.exercises._requests",
    "workbook.exercises.tilt": "workbook.exercises._tilt",
    "workbook.failures": "workbook.manipulation._failures",
    "workbook.features": "workbook.perception._features",
    "workbook.fields": "workbook.base._fields",
    "workbook.filters": "workbook.perception._filters",
    "workbook.fingerprint": "workbook.world._fingerprint",
    "workbook.footprint": "workbook.geometry._footprint",
    "workbook.fragments": "workbook.recognition._fragments",
    "workbook.grasps": "workbook.manipulation._grasps",
    "workbook.importer": "workbook.jobs._importer",
    "workbook.motions": "workbook.manipulation._motions",
    "workbook.neighbourhood": "workbook.perception._neighbourhood",
    "workbook.organised": "workbook.perception._organised",
    "workbook.palette": "workbook.view._palette",
    "workbook.picker": "workbook.manipulation._picker",
    "workbook.planning": "workbook.manipulation",
    "workbook.plots": "workbook.view._plots",
    "workbook.plots_recognition": "workbook.view._plots_recognition",
    "workbook.resources": "workbook.base._resources",
    "workbook.robot": "workbook.sim._robot",
    "workbook.robot_model": "workbook.world._robot_model",
    "workbook.scaleout": "workbook.base._scaleout",
    "workbook.scene": "workbook.sim._scene",
    "workbook.sdf": "workbook.world._sdf",
    "workbook.segmentation": "workbook.perception._plane",
    "workbook.sorting": "workbook.jobs._sorting",
    "workbook.stability": "workbook.sim._stability",
    "workbook.stages": "workbook.perception._stages",
    "workbook.survey": "workbook.recognition._survey",
    "workbook.teach": "workbook.learning._teach",
    "workbook.textures": "workbook.world._textures",
    "workbook.training": "workbook.learning._training",
    "workbook.transforms": "workbook.geometry._transforms",
    "workbook.viewer": "workbook.view._viewer",
    "workbook.viewer_robot": "workbook.view._viewer_robot",
    "workbook.worlds": "workbook.world._worlds",
    "workbook.writeup_order": "workbook.perception._writeup_order",
    "workbook.yamlio": "workbook.base._files",
}


def public_path(new: str) -> str:
    """The path to import from now: the subpackage, whose `__init__` exports the module's public names."""
    parts = new.split(".")
    return ".".join(parts[:-1]) if parts[-1].startswith("_") else new


class _Alias(importlib.abc.Loader):
    """Loads an old path as the module at its new path (the same module object)."""

    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        return importlib.import_module(self.new)

    def exec_module(self, module):
        pass


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Finds an old module path in MOVED, warns, and hands back the module at its new path."""

    def find_spec(self, fullname, path=None, target=None):
        new = MOVED.get(fullname)
        if new is None:
            return None
        warnings.warn(f"{fullname} has moved: import from {public_path(new)} instead "
                      "(the old path goes in the next release)", FutureWarning, stacklevel=2)  # warnings skips the import machinery's frames
        return importlib.util.spec_from_loader(fullname, _Alias(new))


def install() -> None:
    """Put the finder on `sys.meta_path` once."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
