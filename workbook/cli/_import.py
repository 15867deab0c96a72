"""The `import-models` and `import-world` commands: Gazebo model folders and worlds imported, with what was adjusted."""
from __future__ import annotations

from ..jobs import import_models, import_world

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
    if r["ignored"]:
        print(f"    ignored: {', '.join(r['ignored'])}")
