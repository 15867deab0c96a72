"""`import-models`: Gazebo model folders and plain mesh files into a catalogue.

    python -m workbook import-models models/tin models/mug --out my/catalogue.yaml
    python -m workbook import-models scans/bottle.glb --size 0.2 --out my/catalogue.yaml

A Gazebo folder holds `model.config` (naming an SDF per format version:
the importer reads the newest that is in the folder, as Gazebo does, else
`model.sdf`) and `model.sdf`; the importer reads the first link's `<inertial><mass>`, its visual `<mesh>`
(`<uri>`, `model://NAME/...` meaning the folder NAME beside this one, and
`<scale>`; the visual's `<pose>` is applied) and its `<collision>` geometry
(box, cylinder or mesh, at its `<pose>`). Meshes are DAE (read by trimesh
through pycollada; its `<unit meter=...>` applied, its `<up_axis>` not: the
data are taken as z up, as Gazebo shows them), OBJ (with its MTL) or STL; the texture is the one the
mesh names (DAE image, MTL map_Kd), else the OGRE material script's
`texture` under materials/scripts, else the single image in
materials/textures. A plain OBJ/GLB/STL/DAE file (a GLB turned from y-up to z-up) needs `--size` (its largest
extent in metres); it weighs DEFAULT_MASS kg.

Every mesh keeps its scale and orientation (z up) and is written as OBJ +
PNG (the texture scaled down to at most MAX_TEXTURE_SIDE pixels a side: the
camera sees an object over a few hundred pixels) in a folder per object
beside the output catalogue. The SDF's collision box or cylinder becomes the
entry's `collision`, moved into the object's frame (footprint centre).
An object with no box or cylinder (the SDF's collision is the mesh itself,
or there is none, or a plain mesh file) collides as its hull if that hull,
settled alone on the table, stands within HULL_TILT_DEGREES of upright; a
scan's rough underside usually makes it lean or tip, and then the entry gets
the box fitted to the mesh as it stands (`collision.fitted_box`), and the
report says so and how the hull settled (`hull_stability`). Nothing is
written until every input is read; the converted files and the catalogue are
built and checked in a scratch folder beside the output and moved into
place only once they load and settle, so a refusal leaves nothing behind.
Every file a model names (its mesh, SDF, MTL, textures) must lie inside the
folder that holds the model folders: a crafted model cannot make the import
read another file on the disk.
"""
from __future__ import annotations

import io
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
import yaml
from defusedxml import ElementTree
from PIL import Image

from ..world import (MAX_EXTENT, MAX_MESH_BYTES, check_image, load_catalogue, centre_of_mass, element_pose, floats,
    inside, line_of, link_collision, mesh_visual, resolve_uri, sdf_link, MAX_TEXTURE_SIDE)
from ..sim import fitted_box, settle_alone, settle_catalogue
from ..base import WorkbookError, NAME, atomic_write, atomic_write_text, check_out_file, regular_file

MESH_SUFFIXES = (".dae", ".obj", ".stl", ".glb")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
DEFAULT_MASS = 0.2      # kg, for a plain mesh file
MAX_FACES = 500_000     # a mesh with more is refused: the hull, the settle check and every capture would crawl
MAX_MTL_BYTES = 1_000_000
HULL_TILT_DEGREES = 1.0   # a hull settling further than this from upright gets a box fitted to the mesh
_MAP_KD = re.compile(r"^\s*map_Kd\s+(?:-\S+\s+\S+\s+)*(.+?)\s*$", re.M)
_OGRE_TEXTURE = re.compile(r"^\s*texture\s+(\S+)", re.M)


@dataclass
class Imported:
    """One object read and converted in memory: its catalogue `entry`, the
    OBJ text, the PNG bytes (or None) and what was found (`report`)."""

    name: str
    entry: dict
    obj_text: str
    png: bytes | None
    report: dict

    @property
    def hull(self) -> bool:
        """True if the entry collides as its hull: no box or cylinder came with it, so the importer may fit one."""
        return self.entry["collision"] == "hull"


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


def _folder_texture(folder: Path) -> Path | None:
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


def _read_mesh(path: Path, folder: Path | None) -> tuple:
    """(trimesh.Trimesh, PIL image or None) of a mesh file, its texture
    found as the module docstring says; refuses a mesh it cannot read and
    a texture it names that is not there."""
    regular_file(path, "mesh", MAX_MESH_BYTES)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise WorkbookError(f"expected a mesh ending in {', '.join(MESH_SUFFIXES)}", file=path)
    try:
        referenced = [_find_texture(p, folder) for p in _referenced_images(path, folder.parent if folder else path.parent)]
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
    if image is None and folder is not None and (texture := _folder_texture(folder)) is not None:
        problem = check_image(texture)
        if problem:
            raise WorkbookError(problem, file=texture)
        image = Image.open(texture)
    if image is not None and getattr(mesh.visual, "uv", None) is None:
        raise WorkbookError("the mesh has a texture but no texture coordinates", file=path)
    return mesh, image


def _converted(name: str, mesh, image, mass: float, collision, found: dict, source: Path) -> Imported:
    """The OBJ text, PNG bytes and catalogue entry of a mesh already in the
    object's orientation (z up), with its report."""
    text, _ = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=image is not None,
                                              return_texture=True, write_texture=False, mtl_name=f"{name}.mtl")
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("mtllib", "usemtl"))) + "\n"
    if len(text.encode()) > MAX_MESH_BYTES:
        raise WorkbookError(f"its mesh would be an OBJ over {MAX_MESH_BYTES} bytes: simplify it first", file=source)
    entry = {"shape": "mesh", "mesh": f"{name}/{name}.obj", "mass": mass, "collision": collision}
    png = None
    if image is not None:
        image = image.convert("RGB")
        image.thumbnail((MAX_TEXTURE_SIDE, MAX_TEXTURE_SIDE))
        buffer = io.BytesIO()
        image.save(buffer, format="PNG")
        png = buffer.getvalue()
        entry["texture_image"] = f"{name}/{name}.png"
    extents = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    if not (extents.max() <= MAX_EXTENT and extents.min() > 0):
        raise WorkbookError(f"the mesh is {extents.max():.3g} m across and {extents.min():.3g} m thin once scaled; "
                            f"expected a solid at most {MAX_EXTENT:g} m across (in millimetres? scale it by 0.001)",
                            file=source)
    report = {"name": name, "source": str(source), "faces": int(len(mesh.faces)),
              "extents": [round(float(v), 4) for v in extents],
              "texture": list(image.size) if image is not None else None, "mass": mass, **found}
    return Imported(name, entry, text, png, report)


def _object_offset(vertices: np.ndarray) -> np.ndarray:
    """(3,) the object's origin in the mesh's frame: the centre of its footprint at its lowest point."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])


def _plain_name(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_]", "_", text.strip())[:64] or "object"
    return name if NAME.fullmatch(name) else "object"


def read_gazebo_folder(folder: Path) -> Imported:
    """One Gazebo model folder, read and converted in memory (see the module docstring)."""
    sdf, model, link = sdf_link(folder)
    mass_element = link.find("inertial/mass")
    mass = floats(mass_element, 1, "link.inertial.mass", sdf)[0] if mass_element is not None else DEFAULT_MASS
    if not 0 < mass <= 100:
        raise WorkbookError(f"expected a mass in (0, 100] kg, got {mass}", file=sdf, field="link.inertial.mass",
                            line=line_of(mass_element))
    visual = mesh_visual(link, sdf)
    mesh_path = resolve_uri(visual.find("geometry/mesh/uri"), folder, sdf)
    mesh, image = _read_mesh(mesh_path, folder)
    scale_element = visual.find("geometry/mesh/scale")
    scale = floats(scale_element, 3, "visual.mesh.scale", sdf) if scale_element is not None else [1, 1, 1]
    mesh.apply_transform(element_pose(visual, sdf, "visual") @ np.diag([*scale, 1.0]))
    offset = _object_offset(mesh.vertices)
    collision, said = link_collision(link, sdf, offset)
    found = {"collision": said, "centre_of_mass": centre_of_mass(link, sdf, offset, mesh.vertices)}
    name = _plain_name(model.get("name", folder.name) if model is not None else folder.name)
    imported = _converted(name, mesh, image, mass, collision, found, folder)
    if found["centre_of_mass"] is not None:
        imported.entry["centre_of_mass"] = found["centre_of_mass"]
    return imported


def read_plain_mesh(path: Path, size: float | None) -> Imported:
    """A mesh file (OBJ, GLB, STL, DAE) scaled so that its largest extent is `size` metres; hull collision."""
    if size is None or not 0 < size <= 2:
        raise WorkbookError("a plain mesh file needs --size (its largest extent, 0 to 2 metres)", file=path)
    mesh, image = _read_mesh(path, None)
    extents = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    if extents.max() <= 0:
        raise WorkbookError("the mesh is a point: its vertices span nothing", file=path)
    mesh.apply_scale(size / float(extents.max()))
    return _converted(_plain_name(path.stem), mesh, image, DEFAULT_MASS, "hull",
                      {"collision": f"hull (a plain mesh; scaled to {size:g} m)", "centre_of_mass": None}, path)


def import_models(sources, out, size: float | None = None) -> dict:
    """Read every source (a Gazebo model folder or a mesh file), refuse the
    first problem (WorkbookError naming the file), then write the converted
    files in a folder per object beside `out` and the catalogue `out`.
    Returns {"catalogue": path, "objects": [report per object]}, each report
    with how the object settled alone on the table (`stability`)."""
    out = check_out_file(out, "out", (".yaml", ".yml"))
    if not sources:
        raise WorkbookError("expected one or more model folders or mesh files", field="sources")
    imported = []
    for source in map(Path, sources):
        if source.is_dir():
            imported.append(read_gazebo_folder(source))
        elif source.is_file():
            imported.append(read_plain_mesh(source, size))
        else:
            raise WorkbookError("no such model folder or mesh file", file=source)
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
            (out.parent / item.name).mkdir(exist_ok=True)
            for f in sorted((Path(scratch) / item.name).iterdir()):
                os.replace(f, out.parent / item.name / f.name)
        os.replace(Path(scratch) / out.name, out)
    return {"catalogue": str(out), "objects": result}


def _build_and_settle(out: Path, imported: list) -> list:
    """Write the converted files and the catalogue `out` (in a scratch
    folder), load and settle it, fit a box to each hull that tips, and
    return each object's report."""
    for item in imported:
        folder = out.parent / item.name
        atomic_write_text(folder / f"{item.name}.obj", item.obj_text)
        if item.png is not None:
            atomic_write(folder / f"{item.name}.png", lambda tmp, data=item.png: Path(tmp).write_bytes(data))
    catalogue = _write_catalogue(out, imported)
    settled = settle_catalogue(catalogue)
    refit = [item for item in imported if item.hull and settled[item.name].tilt > HULL_TILT_DEGREES]
    for item in refit:   # the hull rests crooked on a rough underside: a box fitted to the mesh stands
        item.entry["collision"] = fitted_box(catalogue[item.name])
        item.report["hull_stability"] = settled[item.name].as_dict()
        item.report["collision"] = (f"box fitted to the mesh, since its hull tips {settled[item.name].tilt:.1f} "
                                    f"deg; was {item.report['collision']}")
    if refit:   # each object settles alone: only the refitted ones need settling again
        catalogue = _write_catalogue(out, imported)
        settled = {**settled, **{item.name: settle_alone(catalogue, item.name) for item in refit}}
    for item in imported:
        item.report["stability"] = settled[item.name].as_dict()
    return [item.report for item in imported]


def _write_catalogue(out: Path, imported: list):
    """Write the catalogue of the `imported` entries to `out`; returns it loaded."""
    header = "# Written by `python -m workbook import-models`; paths are relative to this file.\n"
    atomic_write_text(out, header + yaml.safe_dump({"objects": {i.name: i.entry for i in imported}},
                                                   sort_keys=False, default_flow_style=None))
    return load_catalogue(out)


def cmd_import_models(args) -> dict:
    """The `import-models` command: import, then print what was found per object."""
    result = import_models(args.sources, args.out, args.size)
    if not args.json:
        for r in result["objects"]:
            texture = "x".join(map(str, r["texture"])) + " px" if r["texture"] else "no texture"
            print(f"{r['name']}: {r['faces']} faces, {' x '.join(f'{e:.3f}' for e in r['extents'])} m, {texture}, "
                  f"collision {r['collision']}, {r['mass']:g} kg; settled alone: tilt "
                  f"{r['stability']['tilt_degrees']:.1f} deg ({'stands' if r['stability']['stands'] else 'TIPS'})")
        print(f"wrote {result['catalogue']}")
    return result
