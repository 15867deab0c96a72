"""Model folders and meshes the tests make: a textured, box-like "scan"
whose underside is uneven (its centre hangs `dip` metres below its rim, as a
scan's rough bottom does), written as OBJ + MTL + PNG, as a DAE with its
image, or as a Gazebo model folder (model.config, model.sdf)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

SIZE = (0.07, 0.05, 0.12)   # x, y, z extents in metres
BOX_TEXT = "{box: {size: [%g, %g, %g]}}" % SIZE   # a catalogue `collision` of that size


def scan_mesh(size=SIZE, dip=0.012, seed=0) -> trimesh.Trimesh:
    """A box of `size` (origin at its footprint centre, z up) whose bottom
    face's centre is pushed `dip` metres down: the hull rests on a point.
    UV-mapped (cylindrical u, height v) for a texture."""
    box = trimesh.creation.box(extents=size)
    box = box.subdivide().subdivide()
    v = box.vertices.copy()
    sx, sy, sz = size
    bottom = np.isclose(v[:, 2], -sz / 2)
    r = np.maximum(np.abs(v[:, 0]) / (sx / 2), np.abs(v[:, 1]) / (sy / 2))
    v[bottom, 2] -= dip * (1.0 - r[bottom])
    v[:, 2] += sz / 2
    rng = np.random.default_rng(seed)
    v[~bottom] += rng.normal(0, 0.0003, (int((~bottom).sum()), 3))
    uv = np.column_stack([(np.arctan2(v[:, 1], v[:, 0]) + np.pi) / (2 * np.pi), v[:, 2] / (sz + dip)])
    image = texture_image(seed)
    visual = trimesh.visual.TextureVisuals(uv=uv, image=image)
    return trimesh.Trimesh(v, box.faces, visual=visual, process=False)


def texture_image(seed=0, side=128) -> Image.Image:
    """A photo-like RGB image: colour bands with noise."""
    rng = np.random.default_rng(seed)
    rows = np.linspace(0, 1, side)[:, None, None]
    colours = rng.uniform(0.1, 0.9, (4, 3))
    band = (np.floor(rows * 4).astype(int) % 4)[:, :, 0]
    pixels = colours[band.repeat(side, 1)]
    pixels = pixels + rng.normal(0, 0.03, pixels.shape)
    return Image.fromarray((np.clip(pixels, 0, 1) * 255).astype(np.uint8), "RGB")


def write_obj(folder: Path, name="scan", mesh=None) -> Path:
    """OBJ + MTL + PNG of `mesh` (default `scan_mesh()`) in `folder`; returns the OBJ."""
    folder.mkdir(parents=True, exist_ok=True)
    mesh = mesh if mesh is not None else scan_mesh()
    path = folder / f"{name}.obj"
    mesh.export(path, mtl_name=f"{name}.mtl")
    return path


def catalogue_text(mesh_path, texture=None, collision=None, name="scan") -> str:
    lines = ["objects:", f"  {name}:", "    shape: mesh", f"    mesh: {mesh_path}", "    mass: 0.2"]
    if texture:
        lines.append(f"    texture_image: {texture}")
    if collision:
        lines.append(f"    collision: {collision}")
    return "\n".join(lines) + "\n"


def gazebo_folder(root: Path, name="tin", mesh_format="dae", box=True, pose="0 0 0.06 0 0 0",
                  texture="dae") -> Path:
    """A Gazebo model folder `root/name` with model.config, model.sdf (a
    mass, a visual mesh through a model:// URI and, with `box`, a box
    collision at `pose`) and the mesh as DAE (texture through the DAE's image
    reference) or OBJ (`texture`: 'mtl', or 'materials' for a PNG under
    materials/textures only)."""
    folder = root / name
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    mesh = scan_mesh()
    if mesh_format == "dae":
        mesh_file = "meshes/tin.dae"
        textured_dae(mesh, folder / mesh_file, "tin_diffuse.png")
        if texture != "dae":
            raise ValueError(texture)
    else:
        mesh_file = "meshes/tin.obj"
        if texture == "mtl":
            mesh.export(folder / mesh_file, mtl_name="tin.mtl")
        else:
            text = trimesh.exchange.obj.export_obj(mesh, write_texture=False)   # keeps vt, names an MTL
            (folder / mesh_file).write_text("\n".join(line for line in text.splitlines()
                                                      if not line.startswith(("mtllib", "usemtl"))))
            (folder / "materials" / "textures").mkdir(parents=True)
            texture_image(0).save(folder / "materials" / "textures" / "tin.png")
            if texture == "ogre":
                (folder / "materials" / "scripts").mkdir(parents=True)
                (folder / "materials" / "scripts" / "tin.material").write_text(
                    "material Tin/Diffuse\n{\n  technique\n  {\n    pass\n    {\n      texture_unit\n      {\n"
                    "        texture tin_diffuse.png\n      }\n    }\n  }\n}\n")
    collision = (f"<collision name='c'><pose>{pose}</pose><geometry><box><size>{SIZE[0]} {SIZE[1]} {SIZE[2]}"
                 "</size></box></geometry></collision>") if box else (
        f"<collision name='c'><geometry><mesh><uri>model://{name}/{mesh_file}</uri></mesh></geometry></collision>")
    (folder / "model.config").write_text(f"<?xml version='1.0'?><model><name>{name}</name><sdf version='1.6'>"
                                         "model.sdf</sdf></model>\n")
    (folder / "model.sdf").write_text(
        f"<?xml version='1.0'?><sdf version='1.6'><model name='{name}'><link name='link'>"
        "<inertial><mass>0.25</mass></inertial>"
        f"<visual name='v'><geometry><mesh><uri>model://{name}/{mesh_file}</uri></mesh></geometry></visual>"
        f"{collision}</link></model></sdf>\n")
    return folder


def textured_dae(mesh, path: Path, image_name: str, image=True):
    """Write `mesh` as a DAE whose diffuse colour is the image `image_name`
    (beside it; written unless `image` is False): trimesh writes the UVs,
    pycollada adds the image reference, as a scan's DAE has it."""
    import io

    import collada
    document = collada.Collada(io.BytesIO(trimesh.exchange.dae.export_collada(mesh)))
    picture = collada.material.CImage("diffuse-image", image_name)
    surface = collada.material.Surface("diffuse-surface", picture)
    sampler = collada.material.Sampler2D("diffuse-sampler", surface)
    document.images.append(picture)
    effect = document.effects[0]
    effect.params.extend([surface, sampler])
    effect.diffuse = collada.material.Map(sampler, "UVSET0")
    effect.save()
    document.write(str(path))
    if image:
        texture_image(0).save(path.parent / image_name)
