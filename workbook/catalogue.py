"""The object catalogue: what each object on the table is.

A catalogue is a YAML file (the built-in one is `data/catalogue.yaml`) with a
`palettes` section (named lists of colours, so objects can share one) and an
`objects` section. Each object is one of

* a primitive recipe: ``shape: box`` or ``shape: cylinder`` with ``size``
  (x, y, z extents in metres; a cylinder's x and y are its diameter), ``mass``
  (kg), ``friction`` and a ``texture`` recipe (palette, pattern, seed) that
  `workbook.textures` turns into an image, deterministically; or
* a mesh: ``shape: mesh`` with ``mesh`` (an OBJ file), optional
  ``texture_image``, ``scale``, ``rpy`` (radians) and ``mass``.

Paths are relative to the catalogue file; ``pybullet_data/…`` means the
meshes that ship with PyBullet. ``yaw`` (rad) turns the shape inside the
object's own frame, as the reference figures list it. Every object's origin is
the centre of its footprint, on the surface it stands on.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import WorkbookError
from .yamlio import LineDict, load_yaml

from .resources import resource_dir
DATA_DIR = resource_dir("data")
DEFAULT_CATALOGUE = DATA_DIR / "catalogue.yaml"

SHAPES = ("box", "cylinder", "mesh")
PATTERNS = ("stripes", "bands", "dots", "checks", "label", "waves")
_HEX = re.compile(r"^#[0-9a-fA-F]{6}$")


@dataclass(frozen=True)
class TextureSpec:
    """A generated texture: colours (RGB in [0, 1]; the first dominates),
    a pattern name and a seed."""

    colours: tuple
    pattern: str
    seed: int
    palette: str | None = None


@dataclass(frozen=True)
class ObjectSpec:
    """One catalogue object. `size` is the (3,) extents in metres of the
    object's shape before `yaw`; for a mesh, of the scaled, rotated mesh."""

    name: str
    shape: str
    size: tuple
    mass: float
    friction: float = 0.8
    yaw: float = 0.0
    texture: TextureSpec | None = None
    mesh: Path | None = None
    texture_image: Path | None = None
    scale: tuple = (1.0, 1.0, 1.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    mesh_offset: tuple = (0.0, 0.0, 0.0)  # added to the mesh's vertices (scaled, rotated)

    @property
    def height(self) -> float:
        return float(self.size[2])


@dataclass
class Catalogue:
    path: Path
    objects: dict = field(default_factory=dict)
    palettes: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> ObjectSpec:
        try:
            return self.objects[name]
        except KeyError:
            known = ", ".join(sorted(self.objects))
            raise WorkbookError(f"unknown object {name!r}; the catalogue has: {known}",
                                file=self.path) from None

    def __contains__(self, name: str) -> bool:
        return name in self.objects

    def __iter__(self):
        return iter(self.objects.values())

    def __len__(self) -> int:
        return len(self.objects)

    @property
    def names(self) -> list:
        return list(self.objects)


class _Ctx:
    """Where we are in the file, for error messages."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, mapping, key, field_name: str, message: str):
        line = mapping.line(key) if isinstance(mapping, LineDict) else None
        raise WorkbookError(message, file=self.path, field=field_name, line=line)


def _number(ctx, d, key, where, *, default=None, positive=False, nonneg=False):
    if key not in d:
        if default is None:
            ctx.fail(d, None, f"{where}.{key}", "missing; expected a number")
        return float(default)
    value = d[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        ctx.fail(d, key, f"{where}.{key}", f"expected a number, got {value!r}")
    if positive and value <= 0:
        ctx.fail(d, key, f"{where}.{key}", f"expected a positive number, got {value!r}")
    if nonneg and value < 0:
        ctx.fail(d, key, f"{where}.{key}", f"expected a number >= 0, got {value!r}")
    return float(value)


def _vector(ctx, d, key, where, n=3, *, positive=False, default=None):
    if key not in d:
        if default is None:
            ctx.fail(d, None, f"{where}.{key}", f"missing; expected a list of {n} numbers")
        return tuple(float(v) for v in default)
    value = d[key]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and n == 3 and key == "scale":
        value = [value] * 3
    ok = isinstance(value, list) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value)
    if not ok:
        ctx.fail(d, key, f"{where}.{key}", f"expected a list of {n} numbers, got {value!r}")
    if positive and any(v <= 0 for v in value):
        ctx.fail(d, key, f"{where}.{key}", f"expected positive sizes in metres, got {value!r}")
    return tuple(float(v) for v in value)


def _colour(ctx, container, key, where, value):
    if not (isinstance(value, str) and _HEX.match(value)):
        ctx.fail(container, key, where, f"expected a colour like '#a1b2c3', got {value!r}")
    return tuple(int(value[i:i + 2], 16) / 255.0 for i in (1, 3, 5))


def _resolve(ctx, d, key, where, base: Path) -> Path:
    value = d.get(key)
    if not isinstance(value, str) or not value:
        ctx.fail(d, key if key in d else None, f"{where}.{key}", "expected a file path")
    if value.startswith("pybullet_data/"):
        import pybullet_data
        path = Path(pybullet_data.getDataPath()) / value[len("pybullet_data/"):]
    else:
        path = (base / value).resolve()
    if not path.is_file():
        ctx.fail(d, key, f"{where}.{key}", f"file not found: {path}")
    return path


def _parse_texture(ctx, obj, where, palettes, base):
    tex = obj.get("texture")
    if not isinstance(tex, dict):
        ctx.fail(obj, "texture" if "texture" in obj else None, f"{where}.texture",
                 "expected a mapping with palette, pattern and seed")
    palette = tex.get("palette")
    if isinstance(palette, str):
        if palette not in palettes:
            ctx.fail(tex, "palette", f"{where}.texture.palette",
                     f"unknown palette {palette!r}; known: {', '.join(sorted(palettes))}")
        colours, name = palettes[palette], palette
    elif isinstance(palette, list) and palette:
        colours = tuple(_colour(ctx, tex, "palette", f"{where}.texture.palette", c) for c in palette)
        name = None
    else:
        ctx.fail(tex, "palette" if "palette" in tex else None, f"{where}.texture.palette",
                 "expected a palette name or a list of colours")
    pattern = tex.get("pattern")
    if pattern not in PATTERNS:
        ctx.fail(tex, "pattern" if "pattern" in tex else None, f"{where}.texture.pattern",
                 f"expected one of {', '.join(PATTERNS)}, got {pattern!r}")
    seed = tex.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        ctx.fail(tex, "seed", f"{where}.texture.seed", f"expected a whole number >= 0, got {seed!r}")
    return TextureSpec(colours=colours, pattern=pattern, seed=seed, palette=name)


def _mesh_bounds(path: Path, scale, rpy):
    """Extents and the offset that puts the footprint centre at the origin."""
    import open3d as o3d
    from .transforms import rpy_matrix

    mesh = o3d.io.read_triangle_mesh(str(path))
    vertices = np.asarray(mesh.vertices)
    if len(vertices) == 0:
        return None
    vertices = (vertices * np.asarray(scale)) @ rpy_matrix(*rpy).T
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    offset = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return tuple(float(v) for v in hi - lo), tuple(float(v) for v in offset)


def _parse_object(ctx, name, obj, palettes, base) -> ObjectSpec:
    where = f"objects.{name}"
    if not isinstance(obj, dict):
        ctx.fail(obj, None, where, "expected a mapping")
    shape = obj.get("shape")
    if shape not in SHAPES:
        ctx.fail(obj, "shape" if "shape" in obj else None, f"{where}.shape",
                 f"expected one of {', '.join(SHAPES)}, got {shape!r}")
    mass = _number(ctx, obj, "mass", where, positive=True)
    friction = _number(ctx, obj, "friction", where, default=0.8, positive=True)
    yaw = _number(ctx, obj, "yaw", where, default=0.0)
    if shape in ("box", "cylinder"):
        size = _vector(ctx, obj, "size", where, positive=True)
        if shape == "cylinder" and abs(size[0] - size[1]) > 1e-9:
            ctx.fail(obj, "size", f"{where}.size",
                     f"a cylinder's x and y extents are its diameter and must be equal, got {list(size)}")
        texture = _parse_texture(ctx, obj, where, palettes, base)
        return ObjectSpec(name=name, shape=shape, size=size, mass=mass, friction=friction,
                          yaw=yaw, texture=texture)
    mesh = _resolve(ctx, obj, "mesh", where, base)
    texture_image = _resolve(ctx, obj, "texture_image", where, base) if "texture_image" in obj else None
    scale = _vector(ctx, obj, "scale", where, positive=True, default=(1.0, 1.0, 1.0))
    rpy = _vector(ctx, obj, "rpy", where, default=(0.0, 0.0, 0.0))
    bounds = _mesh_bounds(mesh, scale, rpy)
    if bounds is None:
        ctx.fail(obj, "mesh", f"{where}.mesh", f"no vertices could be read from {mesh}")
    size, offset = bounds
    texture = _parse_texture(ctx, obj, where, palettes, base) if "texture" in obj else None
    return ObjectSpec(name=name, shape="mesh", size=size, mass=mass, friction=friction, yaw=yaw,
                      texture=texture, mesh=mesh, texture_image=texture_image, scale=scale,
                      rpy=rpy, mesh_offset=offset)


def load_catalogue(path=None) -> Catalogue:
    """Read and validate a catalogue file (default: the built-in one).

    Raises WorkbookError naming the file, the line and the field on any
    problem: malformed YAML, unknown shape, a negative size, a missing mesh.
    """
    path = Path(path) if path is not None else DEFAULT_CATALOGUE
    data = load_yaml(path)
    ctx = _Ctx(path)
    if not isinstance(data, dict):
        raise WorkbookError("expected a mapping with an 'objects' section", file=path)
    palettes = {}
    raw_palettes = data.get("palettes", {}) or {}
    if not isinstance(raw_palettes, dict):
        ctx.fail(data, "palettes", "palettes", "expected a mapping of name: [colours]")
    for pname, colours in raw_palettes.items():
        if not isinstance(colours, list) or not colours:
            ctx.fail(raw_palettes, pname, f"palettes.{pname}", "expected a list of colours")
        palettes[pname] = tuple(_colour(ctx, raw_palettes, pname, f"palettes.{pname}", c) for c in colours)
    objects = data.get("objects")
    if not isinstance(objects, dict) or not objects:
        ctx.fail(data, "objects" if "objects" in data else None, "objects",
                 "expected a mapping of object name: recipe")
    catalogue = Catalogue(path=path, palettes=palettes)
    for name, obj in objects.items():
        if not isinstance(name, str) or not re.match(r"^[A-Za-z0-9_]+$", name):
            ctx.fail(objects, name, f"objects.{name}", "object names are letters, digits and _")
        catalogue.objects[name] = _parse_object(ctx, name, obj, palettes, path.parent)
    return catalogue
