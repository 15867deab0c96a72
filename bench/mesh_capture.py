"""Benchmark: capture time per view of a mesh object against a primitive.

Imports the shipped Gazebo model data/models/tea_tin with `import-models`
(with its texture replaced by a 2048 x 2048 photo-like image, as a real
scan's is; the importer keeps at most 512 pixels a side) and captures
`--samples-per-object` views of it, then of a textured box primitive of
the same size, both in this process with one worker, and prints the
seconds per view of each and their ratio (issue 19 asks for at most 1.5),
and for comparison the mesh's time with the full 2048-pixel texture.

    python bench/mesh_capture.py [--samples-per-object N] [--json]
"""
from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from workbook import quick
from workbook.capture import capture
from workbook.catalogue import DATA_DIR
from workbook.importer import import_models


def photo_like(side: int, seed: int = 0) -> Image.Image:
    """A side x side RGB image of smooth colour blobs and grain."""
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(0, 255, (16, 16, 3)).astype(np.uint8)
    image = np.asarray(Image.fromarray(coarse).resize((side, side), Image.BICUBIC), float)
    image += rng.normal(0, 12, image.shape)
    return Image.fromarray(np.clip(image, 0, 255).astype(np.uint8))


def per_view(catalogue: Path, out: Path, samples: int) -> float:
    t0 = time.perf_counter()
    manifest = capture(out, samples_per_object=samples, seed=0, catalogue=catalogue, workers=1, progress=False)
    return (time.perf_counter() - t0) / max(manifest["views"] + manifest["missed"], 1)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-object", type=int, default=10 if quick() else 100)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mesh-capture-") as tmp:
        tmp = Path(tmp)
        model = shutil.copytree(DATA_DIR / "models" / "tea_tin", tmp / "models" / "tea_tin")
        photo_like(2048).save(model / "meshes" / "tin_diffuse.png")
        imported = import_models([model], tmp / "mesh" / "catalogue.yaml")["objects"][0]
        size = ", ".join(f"{v:.4f}" for v in imported["extents"])
        (tmp / "box.yaml").write_text("objects:\n  tea_tin:\n    shape: box\n    size: [" + size + "]\n"
                                      "    mass: 0.25\n    texture: {palette: ['#c8742c', '#3b1d0e'], "
                                      "pattern: label, seed: 1}\n")
        per_view(tmp / "box.yaml", tmp / "warm-up", 1)   # the first capture in a process pays for imports
        box = per_view(tmp / "box.yaml", tmp / "cap-box", args.samples_per_object)
        mesh = per_view(tmp / "mesh" / "catalogue.yaml", tmp / "cap-mesh", args.samples_per_object)
        raw = tmp / "mesh" / "raw.yaml"   # the same mesh with the scan's full 2048-pixel texture, for comparison
        raw.write_text((tmp / "mesh" / "catalogue.yaml").read_text().replace(
            "tea_tin/tea_tin.png", str(model / "meshes" / "tin_diffuse.png")))
        full = per_view(raw, tmp / "cap-raw", args.samples_per_object)
    result = {"benchmark": "mesh_capture", "samples": args.samples_per_object, "mesh_seconds_per_view": round(mesh, 4),
              "primitive_seconds_per_view": round(box, 4), "ratio": round(mesh / box, 2),
              "full_texture_seconds_per_view": round(full, 4), "full_texture_ratio": round(full / box, 2),
              "mesh": {k: imported[k] for k in ("faces", "texture", "collision")}}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"mesh {mesh * 1000:.0f} ms/view ({imported['faces']} faces, texture {imported['texture']}), "
              f"primitive {box * 1000:.0f} ms/view: ratio {mesh / box:.2f} (at most 1.5 asked); with the full "
              f"2048-pixel texture {full * 1000:.0f} ms/view, ratio {full / box:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
