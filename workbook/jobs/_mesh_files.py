"""Reading the mesh files of imported models: DAE (its `<unit>` applied, z up as
Gazebo shows it), OBJ with its MTL, STL and GLB (turned from y up to z up),
with the texture each names, else the OGRE material script's, else the
model folder's single image in materials/textures; every file checked to lie
inside the folder that holds the model folders."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import trimesh
from defusedxml import ElementTree
from PIL import Image

from ..world import MAX_MESH_BYTES, check_image, inside
from ..base import WorkbookError, regular_file

MESH_SUFFIXES = (".dae", ".obj", ".stl", ".glb")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
MAX_FACES = 500_000     # a mesh with more is refused: the hull, the settle check and every capture would crawl
MAX_MTL_BYTES = 1_000_000
_MAP_KD = re.compile(r"^\s*map_Kd\s+(?:-\S+\s+\S+\s+)*(.+?)\s*$", re.M)
_OGRE_TEXTURE = re.compile(r"^\s*texture\s+(\S+)", re.M)


def _referenced_images(mesh_path: Path, root: Path) -> list:
    """The image files a mesh names: a DAE's <image> paths, an OBJ's MTL
    map_Kd (relative to the mesh), each refused unless inside `root`. The
    DAE is parsed here by defusedxml first, so a DAE with entities is
    refused before pycollada (lxml) ever reads it."""
    suffix = mesh_path.suffix.lower()
    names = []
    if suffix == ".dae":
        root_element = ElementTree.fromstring(mesh_path.read_bytes())
        names = [e.text.strip() for e in root_element.iter() if e.tag.endswith("init_from") and e.text
                 and e.text.strip().lower().endswith(IMAGE_SUFFIXES)]
    elif suffix == ".obj":
        for line in mesh_path.read_text(errors="replace").splitlines():
            if line.strip().startswith("mtllib"):
                mtl = mesh_path.parent / line.strip()[len("mtllib"):].strip()
                if mtl.is_file():
                    regular_file(inside(mtl, root, mesh_path, "mtllib"), "MTL", MAX_MTL_BYTES)
                    names += _MAP_KD.findall(mtl.read_text(errors="replace"))
    paths = [mesh_path.parent / n.replace("file://", "") for n in names]
    return [inside(p, root, mesh_path, "texture") if p.exists() else p for p in paths]


def _find_texture(named: Path, folder: Path | None) -> Path:
    """The image file a mesh names: `named` if it is there, else the file of
    the same name in the model folder's materials/textures (where Gazebo's
    resource paths find it), else `named` (missing)."""
    if named.is_file() or folder is None:
        return named
    beside = folder / "materials" / "textures" / named.name
    return beside if beside.is_file() else named


def folder_texture(folder: Path) -> Path | None:
    """The texture a Gazebo folder names in an OGRE material script, else its single image in materials/textures."""
    textures = folder / "materials" / "textures"
    for script in sorted((folder / "materials" / "scripts").glob("*.material")):
        regular_file(script, "OGRE material script", MAX_MTL_BYTES)
        for name in _OGRE_TEXTURE.findall(script.read_text(errors="replace")):
            if not (textures / name).is_file():
                raise WorkbookError(f"the material script names the texture {name!r}, which is not in {textures}",
                                    file=script, field="texture")
            return inside(textures / name, folder, script, "texture")
    images = sorted(p for p in textures.glob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    return images[0] if len(images) == 1 else None


def read_mesh(path: Path, folder: Path | None) -> tuple:
    """(trimesh.Trimesh, PIL image or None) of a mesh file, its texture
    found as the module docstring says; refuses a mesh it cannot read and
    a texture it names that is not there."""
    regular_file(path, "mesh", MAX_MESH_BYTES)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise WorkbookError(f"expected a mesh ending in {', '.join(MESH_SUFFIXES)}", file=path)
    try:
        root = folder.parent if folder else path.parent
        referenced = [_find_texture(p, folder) for p in _referenced_images(path, root)]
        mesh = trimesh.load(path, force="mesh", process=False)
        if path.suffix.lower() == ".dae" and mesh.units not in (None, "meters"):
            mesh.convert_units("meters")   # the DAE's <unit meter=...>: trimesh records it, Gazebo applies it
    except WorkbookError:
        raise
    except Exception as exc:  # trimesh and pycollada raise many kinds on a bad file
        raise WorkbookError(f"cannot read this mesh ({type(exc).__name__})", file=path) from None
    missing = next((p for p in referenced if not p.is_file()), None)
    if missing is not None:
        where = f" (nor in {folder / 'materials' / 'textures'})" if folder is not None else ""
        raise WorkbookError(f"the mesh names the texture {missing.name!r}, which is not there{where}", file=path)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or not np.isfinite(mesh.vertices).all():
        raise WorkbookError("cannot read this mesh (no faces, or vertices that are not finite)", file=path)
    if len(mesh.faces) > MAX_FACES:
        raise WorkbookError(f"{len(mesh.faces)} faces, more than {MAX_FACES}: simplify the mesh first (e.g. "
                            "trimesh's simplify_quadric_decimation, or Blender's Decimate)", file=path)
    image = None
    if path.suffix.lower() == ".glb":   # glTF is y-up; the workbook is z-up
        mesh.apply_transform(np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]]))
    if (referenced or path.suffix.lower() == ".glb") and mesh.visual.kind == "texture":   # a GLB holds its images
        material = mesh.visual.material
        image = getattr(material, "image", None) or getattr(material, "baseColorTexture", None)
    if image is None and referenced:   # named and there, but trimesh did not load it (e.g. a ../ path)
        problem = check_image(referenced[0])
        if problem:
            raise WorkbookError(problem, file=referenced[0])
        image = Image.open(referenced[0])
    if image is None and folder is not None and (texture := folder_texture(folder)) is not None:
        problem = check_image(texture)
        if problem:
            raise WorkbookError(problem, file=texture)
        image = Image.open(texture)
    if image is not None and getattr(mesh.visual, "uv", None) is None:
        raise WorkbookError("the mesh has a texture but no texture coordinates", file=path)
    return mesh, image
