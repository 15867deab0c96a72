"""`import-models`: Gazebo model folders and plain mesh files into a catalogue.

    python -m workbook import-models models/tin models/mug --out my/catalogue.yaml
    python -m workbook import-models scans/bottle.glb --size 0.2 --out my/catalogue.yaml

A Gazebo folder is read as Gazebo reads it (`workbook.world`'s SDF reader:
model.config's newest SDF, anything before the XML declaration skipped,
unknown elements and plugins listed in the report as ignored) into a mesh
entry or, for a link drawn by an SDF box, cylinder or sphere, the
catalogue's own shape (`_gazebo_folder`); a model larger than an object is
furniture, reported as a table or refused with its reason, and left out of
the catalogue. Meshes are DAE (its `<unit>` applied), OBJ with its MTL, STL
or, as a plain file with `--size`, GLB (`_mesh_files`); each is written as
OBJ + PNG in a folder per object beside the output catalogue. Each object is
then settled alone on the table and, if it tips, its centre of mass and
collision shape are changed until it stands (`_import_physics`); the report
lists, per object, every change and why, and whether the shape it collides
as fits the PR2's open gripper (`_import_grip`). Nothing is written until every
input is read; the converted files and the catalogue are built and checked
in a scratch folder beside the output and moved into place only once they
load and settle, so a refusal leaves nothing behind. Every file a model
names must lie inside the folder that holds the model folders.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import yaml

from ..world import load_catalogue
from ..base import WorkbookError, atomic_write, atomic_write_text, check_out_file
from ._gazebo_folder import read_gazebo_folder
from ._import_grip import gripper_fit
from ._import_physics import settle_imported
from ._imported import Furniture, read_plain_mesh


def import_models(sources, out, size: float | None = None) -> dict:
    """Read every source (a Gazebo model folder or a mesh file), refuse the
    first problem (WorkbookError naming the file), then write the converted
    files in a folder per object beside `out` and the catalogue `out`.
    Returns {"catalogue": path, "objects": [report per object], "furniture":
    [what each piece of furniture is]}, each object's report with how it
    settled alone on the table (`stability`) and what was changed
    (`adjustments`) and not used (`ignored`)."""
    out = check_out_file(out, "out", (".yaml", ".yml"))
    if not sources:
        raise WorkbookError("expected one or more model folders or mesh files", field="sources")
    read = []
    for source in map(Path, sources):
        if source.is_dir():
            read.append(read_gazebo_folder(source))
        elif source.is_file():
            read.append(read_plain_mesh(source, size))
        else:
            raise WorkbookError("no such model folder or mesh file", file=source)
    furniture = [item.as_dict() for item in read if isinstance(item, Furniture)]
    imported = [item for item in read if not isinstance(item, Furniture)]
    if not imported:
        raise WorkbookError("no object to import: " + "; ".join(f"{f['name']}: {f['reason']}" for f in furniture),
                            field="sources")
    return {"catalogue": str(out), "objects": write_imported(imported, out), "furniture": furniture}


def write_imported(imported: list, out: Path, extra=None) -> list:
    """Write the objects `imported` as the catalogue `out` (their files in a
    folder each beside it), each settled and adjusted (`settle_imported`),
    built in a scratch folder and moved into place only once all stand;
    `extra` (path -> text) are more files to write beside `out` then.
    Returns each object's report."""
    names = [item.name for item in imported]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise WorkbookError(f"two models are named {twice!r}; import them into different catalogues", field="sources")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".import-") as scratch:
        # Built and checked (loaded, settled) in a scratch folder beside `out`, moved into place only then:
        # a refusal leaves nothing behind.
        result = _build_and_settle(Path(scratch) / out.name, imported)
        for item in imported:
            if not (Path(scratch) / item.name).is_dir():
                continue
            (out.parent / item.name).mkdir(exist_ok=True)
            for f in sorted((Path(scratch) / item.name).iterdir()):
                os.replace(f, out.parent / item.name / f.name)
        os.replace(Path(scratch) / out.name, out)
    for path, text in (extra or {}).items():
        atomic_write_text(path, text)
    return result


def _build_and_settle(out: Path, imported: list) -> list:
    """Write the converted files and the catalogue `out` (in a scratch
    folder), load it, settle and adjust each object (`settle_imported`),
    and return each object's report."""
    for item in imported:
        if item.obj_text is None:   # a primitive: the catalogue draws it
            continue
        folder = out.parent / item.name
        atomic_write_text(folder / f"{item.name}.obj", item.obj_text)
        if item.png is not None:
            atomic_write(folder / f"{item.name}.png", lambda tmp, data=item.png: Path(tmp).write_bytes(data))
    reports = settle_imported(out, imported, _write_catalogue)
    catalogue = load_catalogue(out)
    for item in imported:
        item.report["gripper"] = gripper_fit(catalogue[item.name]).as_dict()
    return reports


def _write_catalogue(out: Path, imported: list):
    """Write the catalogue of the `imported` entries to `out`; returns it loaded."""
    header = "# Written by `python -m workbook import-models`; paths are relative to this file.\n"
    atomic_write_text(out, header + yaml.safe_dump({"objects": {i.name: i.entry for i in imported}},
                                                   sort_keys=False, default_flow_style=None))
    return load_catalogue(out)
