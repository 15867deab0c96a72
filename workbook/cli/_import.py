"""The `import-models` and `import-world` commands, and a Gazebo world given to the other commands: Gazebo
model folders and worlds imported, with what was adjusted.

`run`, `recognize`, `perceive` and `grade` take `--world FILE.world --models DIR [DIR...]` through
`accepts_gazebo_world`: the world is imported (as `import-world` does) into a temporary folder inside
`--out` (the system's temporary folder for `grade`, which has no --out), the command runs on the world
YAML and catalogue written there, and the folder is removed once it is done; the command's result gets
the import's report as "imported".
"""
from __future__ import annotations

import argparse
import functools
import tempfile
from pathlib import Path

from ..base import WorkbookError
from ..jobs import import_models, import_world

GAZEBO_WORLD_SUFFIXES = (".world", ".sdf")

def cmd_import_models(args) -> dict:
    """The `import-models` command: import, then print what was found per object."""
    result = import_models(args.sources, args.out, args.size)
    if not args.json:
        for r in result["objects"]:
            print_object(r)
        for f in result["furniture"]:
            print(f"{f['name']}: {'a table' if f['kind'] == 'table' else 'not imported'}: {f['reason']}")
        print(f"wrote {result['catalogue']}")
    return result


def cmd_import_world(args) -> dict:
    """The `import-world` command: import, then print what was mapped and what was not used."""
    result = import_world(args.world_file, args.models, args.out, args.dropbox, args.pick_list)
    if not args.json:
        for r in result["objects"]:
            print_object(r)
        for p in result["placed"]:
            print(f"object {p['name']} at {p['pose']}")
        for name, t in result["tables"].items():
            print(f"table {name}: top {t['height']} m, {t['size'][0]} x {t['size'][1]} m at {t['centre']}")
        print(f"drop boxes: {', '.join(result['boxes'])}")
        for line in result["placement_notes"]:
            print(f"placed: {line}")
        for line in result["not_used"]:
            print(f"not used: {line}")
        print(f"wrote {result['catalogue']} and {result['world']}")
    return result


def print_object(r: dict):
    """The text report of one imported object: what it is, how it settled, every adjustment and what was ignored."""
    if r["shape"] == "mesh":
        texture = "x".join(map(str, r["texture"])) + " px texture" if r["texture"] else "no texture"
        what = f"{r['faces']} faces, {texture}"
    else:
        what = f"an SDF {r['shape']}, texture {r['texture']}"
    print(f"{r['name']}: {what}, {' x '.join(f'{e:.3f}' for e in r['extents'])} m, collision {r['collision']}, "
          f"{r['mass']:g} kg; settled alone: tilt {r['stability']['tilt_degrees']:.1f} deg "
          f"({'stands' if r['stability']['stands'] else 'TIPS'})")
    for line in r["adjustments"]:
        print(f"    adjusted {line}")
    if not r["gripper"]["fits"]:
        print(f"    {r['gripper']['says']}")
    if r["ignored"]:
        print(f"    ignored: {', '.join(r['ignored'])}")


def is_gazebo_world(world) -> bool:
    """Whether a --world value names a Gazebo world file (by its ending) rather than a world YAML or a number."""
    return isinstance(world, str) and world.lower().endswith(GAZEBO_WORLD_SUFFIXES)


def _check_gazebo_options(args) -> bool:
    """Whether `args.world` is a Gazebo world; refuses --models without one, --catalogue with one, and a
    command that follows a pick list (it has --pick-list) without one."""
    if not is_gazebo_world(getattr(args, "world", None)):
        if getattr(args, "models", None):
            raise WorkbookError("--models is for --world FILE.world: the folders of the models a Gazebo world names",
                                field="--models")
        return False
    if getattr(args, "clutter", 0):
        raise WorkbookError("run --clutter N makes its own scenes: it takes no --world FILE.world", field="--clutter")
    if args.catalogue:
        raise WorkbookError("a Gazebo world brings its own catalogue (its models, imported); leave out --catalogue",
                            field="--catalogue")
    if not Path(args.world).is_file():
        raise WorkbookError("no such Gazebo world file", file=args.world, field="--world")
    if hasattr(args, "pick_list") and args.pick_list is None:
        raise WorkbookError("a Gazebo world names no pick list: give one with --pick-list (the original "
                            "exercise's pick_list_N.yaml loads as it is)", field="--pick-list")
    return True


def _import_summary(world_file, result: dict) -> dict:
    """What the import of a Gazebo world mapped, without the temporary folder's paths."""
    return {"world_file": str(world_file), "objects": result["objects"], "placed": result["placed"],
            "tables": result["tables"], "boxes": result["boxes"], "not_used": result["not_used"],
            "placement_notes": result["placement_notes"]}


def accepts_gazebo_world(command):
    """`command` (args -> dict) also taking `--world FILE.world --models DIR...`, as the module docstring says."""
    @functools.wraps(command)
    def run(args):
        if not _check_gazebo_options(args):
            return command(args)
        out = getattr(args, "out", None)
        made = out is not None and not Path(out).exists()
        if out is not None:
            Path(out).mkdir(parents=True, exist_ok=True)
        try:
            with tempfile.TemporaryDirectory(dir=out, prefix=".gazebo-world-") as folder:
                imported = import_world(args.world, args.models, Path(folder) / "imported",
                                        pick_list=getattr(args, "pick_list", None))
                result = _run_imported(command, args, imported)
        finally:
            if made and not any(Path(out).iterdir()):   # refused: no empty --out left behind
                Path(out).rmdir()
        return {**result, "imported": _import_summary(args.world, imported)}
    return run


def _run_imported(command, args, imported: dict) -> dict:
    """Say what the import mapped (unless --json), then run `command` on the imported world and catalogue."""
    if not args.json:
        for r in imported["objects"]:
            print_object(r)
        print(f"imported {args.world}: objects {', '.join(p['name'] for p in imported['placed'])}; tables "
              f"{', '.join(imported['tables'])}; drop boxes {', '.join(imported['boxes'])}"
              + "".join(f"\n    not used: {line}" for line in imported["not_used"]))
    return command(argparse.Namespace(**{**vars(args), "world": imported["world"], "catalogue": imported["catalogue"]}))
