"""What the importer makes of one source in memory: an object (`Imported`,
its catalogue entry, OBJ text, PNG bytes and report) or a piece of furniture
(`Furniture`, a table or a refusal with its reason), and the conversion of a
plain mesh file (OBJ, GLB, STL, DAE) into an object."""
from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from ..world import MAX_EXTENT, MAX_MESH_BYTES, MAX_TEXTURE_SIDE
from ..base import WorkbookError, NAME
from ._mesh_files import read_mesh

DEFAULT_MASS = 0.2      # kg, for a plain mesh file or an SDF without <mass>


@dataclass
class Imported:
    """One object read and converted in memory: its catalogue `entry`, the
    OBJ text (None for a primitive), the PNG bytes (or None), what was found
    (`report`, with its list of `adjustments`), and what the physics check
    may change: the SDF's own collision (`sdf_collision`), whether the
    centre of mass given lies outside or at the edge of the mesh
    (`com_at_edge`) and the mesh's own centre of mass (`mesh_com`);
    `origin` is the object's origin (its footprint centre) in the link frame."""

    name: str
    entry: dict
    obj_text: str | None
    png: bytes | None
    report: dict
    sdf_collision: object = "hull"
    com_at_edge: bool = False
    mesh_com: list | None = None
    origin: tuple = (0.0, 0.0, 0.0)

    @property
    def mesh(self) -> bool:
        return self.entry["shape"] == "mesh"

    def adjust(self, line: str):
        """Note one change the importer made to what the files say, and why."""
        self.report.setdefault("adjustments", []).append(line)


@dataclass(frozen=True)
class Furniture:
    """A model too large to be picked: a `table` (static, with a flat top
    `top` metres high above the model's origin, `size` x, y metres) or
    refused, with the `reason`."""

    name: str
    source: str
    kind: str
    reason: str
    top: float | None = None
    size: tuple | None = None
    ignored: list = field(default_factory=list)
    centre: tuple | None = None   # (x, y) of the top's middle in the model frame

    def as_dict(self) -> dict:
        return {"name": self.name, "source": self.source, "kind": self.kind, "reason": self.reason,
                "top": self.top, "size": list(self.size) if self.size else None, "ignored": self.ignored}


def plain_name(text: str) -> str:
    """A catalogue name made of `text` (other characters become '_')."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", text.strip())[:64] or "object"
    return name if NAME.fullmatch(name) else "object"


def object_offset(vertices: np.ndarray) -> np.ndarray:
    """(3,) the object's origin in the mesh's frame: the centre of its footprint at its lowest point."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])


def png_bytes(image) -> bytes:
    """`image` as PNG bytes, RGB, at most MAX_TEXTURE_SIDE pixels a side."""
    image = image.convert("RGB")
    image.thumbnail((MAX_TEXTURE_SIDE, MAX_TEXTURE_SIDE))
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


def converted(name: str, mesh, image, mass: float, collision, found: dict, source: Path) -> Imported:
    """The OBJ text, PNG bytes and catalogue entry of a mesh already in the
    object's orientation (z up), with its report."""
    text, _ = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=image is not None,
                                              return_texture=True, write_texture=False, mtl_name=f"{name}.mtl")
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("mtllib", "usemtl"))) + "\n"
    if len(text.encode()) > MAX_MESH_BYTES:
        raise WorkbookError(f"its mesh would be an OBJ over {MAX_MESH_BYTES} bytes: simplify it first", file=source)
    entry = {"shape": "mesh", "mesh": f"{name}/{name}.obj", "mass": mass, "collision": collision}
    png = png_bytes(image) if image is not None else None
    if png is not None:
        entry["texture_image"] = f"{name}/{name}.png"
    extents = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    if not (extents.max() <= MAX_EXTENT and extents.min() > 0):
        raise WorkbookError(f"the mesh is {extents.max():.3g} m across and {extents.min():.3g} m thin once scaled; "
                            f"expected a solid at most {MAX_EXTENT:g} m across (in millimetres? scale it by 0.001)",
                            file=source)
    report = {"name": name, "source": str(source), "shape": "mesh", "faces": int(len(mesh.faces)),
              "extents": [round(float(v), 4) for v in extents],
              "texture": list(Image.open(io.BytesIO(png)).size) if png is not None else None, "mass": mass,
              "adjustments": [], **found}
    return Imported(name, entry, text, png, report, sdf_collision=collision)


def mesh_centre_of_mass(mesh) -> tuple:
    """((3,) the mesh's own centre of mass, what it was computed from):
    trimesh's, of the solid if the mesh encloses a volume, else of its convex hull."""
    if mesh.is_volume:
        return np.asarray(mesh.center_mass, float), "the mesh's own centre of mass (trimesh, of the solid)"
    return np.asarray(mesh.convex_hull.center_mass, float), "the centre of mass of the mesh's convex hull (trimesh)"


def read_plain_mesh(path: Path, size: float | None) -> Imported:
    """A mesh file (OBJ, GLB, STL, DAE) scaled so that its largest extent is `size` metres; hull collision."""
    if size is None or not 0 < size <= 2:
        raise WorkbookError("a plain mesh file needs --size (its largest extent, 0 to 2 metres)", file=path)
    mesh, image = read_mesh(path, None)
    extents = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    if extents.max() <= 0:
        raise WorkbookError("the mesh is a point: its vertices span nothing", file=path)
    mesh.apply_scale(size / float(extents.max()))
    return converted(plain_name(path.stem), mesh, image, DEFAULT_MASS, "hull",
                     {"collision": f"hull (a plain mesh; scaled to {size:g} m)", "centre_of_mass": None,
                      "ignored": []}, path)
