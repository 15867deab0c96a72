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
    (relative to the DAE; written unless `image` is False, as `texture_image(0)`
    if True, else the PIL image given): trimesh writes the UVs, pycollada adds
    the image reference, as a scan's DAE has it."""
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
    if image is not False:
        target = path.parent / image_name
        target.parent.mkdir(parents=True, exist_ok=True)
        (texture_image(0) if image is True else image).save(target)


# --- scan-like Gazebo folders of the eight catalogue objects ------------------------------------

SCAN_ROUGHNESS = 0.006   # metres: the underside's points lie anywhere this far above the lowest
SCAN_TEXTURE = 1024      # pixels a side of a scan's photographic texture
NO_COLLISION = ("soap2", "eraser")   # their SDFs give no <collision>; the others' is the mesh itself


def _scan_geometry(spec, rng) -> trimesh.Trimesh:
    """About 500 faces in the shape of catalogue object `spec` (box or
    cylinder of its size, origin at its footprint centre, z up), the
    underside's vertices at random heights in [0, SCAN_ROUGHNESS] and the
    sides jittered by 0.3 mm, as a scan's are. Vertices shared (watertight)."""
    sx, sy, sz = spec.size
    if spec.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=sx / 2, height=sz, sections=32).subdivide()
    else:
        mesh = trimesh.creation.box(extents=(sx, sy, sz)).subdivide_to_size(max(sx, sy, sz) / 5)
    v = mesh.vertices.copy()
    bottom = np.isclose(v[:, 2], -sz / 2)
    v[:, 2] += sz / 2
    v[bottom, 2] = rng.uniform(0.0, SCAN_ROUGHNESS, int(bottom.sum()))
    v[~bottom] += rng.normal(0.0, 0.0003, (int((~bottom).sum()), 3))
    v[~bottom, 2] = np.minimum(v[~bottom, 2], sz)
    return trimesh.Trimesh(v, mesh.faces, process=False)


def _scan_uv(mesh: trimesh.Trimesh, spec) -> trimesh.Trimesh:
    """`mesh` with each face's own vertices (unmerged) and texture
    coordinates in workbook.world' layout: the sides wrap the top three
    quarters of the image (u round the shape, v up it), the top and bottom
    faces take the left and right halves of the bottom quarter."""
    mesh = mesh.copy()
    mesh.unmerge_vertices()
    v = mesh.vertices
    normal_z = np.repeat(mesh.face_normals[:, 2], 3)
    sx, sy, sz = spec.size
    around = (np.arctan2(v[:, 1] / sy, v[:, 0] / sx) + np.pi) / (2 * np.pi)
    side_v = 0.25 + 0.75 * np.clip(v[:, 2] / sz, 0, 1)
    cap_u = 0.5 * np.clip(v[:, 0] / sx + 0.5, 0, 1) + np.where(normal_z < 0, 0.5, 0.0)
    cap_v = 0.25 * np.clip(v[:, 1] / sy + 0.5, 0, 1)
    cap = np.abs(normal_z) > 0.7
    uv = np.column_stack([np.where(cap, cap_u, around), np.where(cap, cap_v, side_v)])
    return trimesh.Trimesh(v, mesh.faces, visual=trimesh.visual.TextureVisuals(uv=uv), process=False)


def _scan_photo(spec, rng) -> Image.Image:
    """A SCAN_TEXTURE-pixel photo of the object's printed packaging: its
    catalogue texture, upsampled, softly blurred, with uneven light and grain."""
    from PIL import ImageFilter

    from workbook.world import texture_image as packaging
    image = Image.fromarray(packaging(spec.texture)).resize((SCAN_TEXTURE, SCAN_TEXTURE), Image.BICUBIC)
    pixels = np.asarray(image.filter(ImageFilter.GaussianBlur(2)), float)
    shade = np.linspace(0.9, 1.05, SCAN_TEXTURE)[None, :, None] * rng.uniform(0.95, 1.05)
    pixels = pixels * shade + rng.normal(0, 6, pixels.shape)
    return Image.fromarray(np.clip(pixels, 0, 255).astype(np.uint8), "RGB")


def scan_folders(root: Path, seed: int = 0, names=None) -> list:
    """Gazebo model folders, as a scanning rig ships them, of the eight
    catalogue objects (or `names`) under `root`: model.config, model.sdf
    (the link's mass; a visual mesh through model://; a collision that is the
    mesh itself, or none for NO_COLLISION), meshes/NAME.dae (about 500
    faces, UV-mapped, the catalogue's yaw turned into the mesh, a rough
    underside) and its photographic texture (under materials/textures for
    half of them, named ../materials/textures/... by the DAE, beside the DAE
    for the others). Returns the folders, in catalogue order."""
    from workbook.world import load_catalogue

    catalogue = load_catalogue()
    folders = []
    for k, spec in enumerate(catalogue):
        if names is not None and spec.name not in names:
            continue
        rng = np.random.default_rng([seed, k])
        name, folder = spec.name, root / spec.name
        (folder / "meshes").mkdir(parents=True, exist_ok=True)
        mesh = _scan_uv(_scan_geometry(spec, rng), spec)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(spec.yaw, (0, 0, 1)))
        image = f"../materials/textures/{name}.png" if k % 2 == 0 else f"{name}.png"
        textured_dae(mesh, folder / "meshes" / f"{name}.dae", image, image=_scan_photo(spec, rng))
        uri = f"model://{name}/meshes/{name}.dae"
        collision = "" if name in NO_COLLISION else (
            f"<collision name='collision'><geometry><mesh><uri>{uri}</uri></mesh></geometry></collision>")
        (folder / "model.config").write_text(
            f"<?xml version='1.0'?>\n<model><name>{name}</name><version>1.0</version>"
            f"<sdf version='1.6'>model.sdf</sdf><description>A scan of the {name}.</description></model>\n")
        (folder / "model.sdf").write_text(
            f"<?xml version='1.0'?>\n<sdf version='1.6'><model name='{name}'><link name='link'>"
            f"<inertial><mass>{spec.mass}</mass></inertial>"
            f"<visual name='visual'><geometry><mesh><uri>{uri}</uri></mesh></geometry></visual>"
            f"{collision}</link></model></sdf>\n")
        folders.append(folder)
    return folders


if __name__ == "__main__":   # python tests/model_folders.py DIR: write the eight scan-like folders into DIR
    import sys
    for made in scan_folders(Path(sys.argv[1])):
        print(made)
