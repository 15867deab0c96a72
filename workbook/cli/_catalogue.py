"""The `catalogue` command: each object of a catalogue, its shape, size and how it settles alone."""
from __future__ import annotations

from ..sim import check_stands
from ..world import load_catalogue
from ._common import table

def cmd_catalogue(args) -> dict:
    cat = load_catalogue(args.catalogue)
    settled = check_stands(cat)
    objects = [{"name": o.name, "shape": o.shape, "size": [round(s, 4) for s in o.size], "mass": o.mass,
                "palette": o.texture.palette if o.texture else None, "collision": o.collision.kind if o.shape == "mesh" else o.shape,
                "settled": settled[o.name].as_dict()} for o in cat]
    result = {"catalogue": str(cat.path), "objects": objects}
    if not args.json:
        print(f"{cat.path}: {len(objects)} objects")
        print(table([[o["name"], o["shape"], " x ".join(f"{s:.3f}" for s in o["size"]), o["mass"],
                      o["palette"] or "-", o["collision"], f"{o['settled']['tilt_degrees']:.1f}"] for o in objects],
                    ["object", "shape", "size (m)", "mass (kg)", "palette", "collision", "tilt settled (deg)"]))
    return result
