"""The object catalogue: what each object on the table is.

A catalogue is a YAML file (the built-in one is `data/catalogue.yaml`) with a
`palettes` section (named lists of colours, so objects can share one) and an
`objects` section. Each object is one of

* a primitive recipe: ``shape: box``, ``shape: cylinder`` or ``shape: sphere`` with ``size``
  (x, y, z extents in metres; a cylinder's x and y are its diameter, a sphere's three its diameter), ``mass``
  (kg), ``friction`` and a ``texture`` recipe (palette, pattern, seed) that
  `workbook.world` turns into an image, deterministically; or
* a mesh: ``shape: mesh`` with ``mesh`` (an OBJ file), optional
  ``texture_image``, ``scale``, ``rpy`` (radians), ``mass``, ``collision`` (`CollisionSpec`) and
  ``centre_of_mass`` (x, y, z metres in the object's frame; default the middle of its bounding box).

Paths are relative to the catalogue file; ``pybullet_data/…`` means the
meshes that ship with PyBullet. ``yaw`` (rad) turns the shape inside the
object's own frame, as the reference figures list it. Every object's origin is
the centre of its footprint, on the surface it stands on.
"""
from __future__ import annotations

import hashlib
import io
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet_data
from PIL import Image

from ..base import (DEFAULT_CATALOGUE, NAME_RULE, FileContext, WorkbookError, checked_path, excerpt, load_yaml,
    parse_colour, parse_number, parse_vector, regular_file, resource_dir, valid_name)
from ..geometry import rpy_matrix
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)

DATA_DIR = resource_dir("data")

SHAPES = ("box", "cylinder", "sphere", "mesh")
PRIMITIVES = ("box", "cylinder", "sphere")
PATTERNS = ("stripes", "bands", "dots", "checks", "label", "waves")


@dataclass(frozen=True)
class TextureSpec:
    """A generated texture: colours (RGB in [0, 1]; the first dominates),
    a pattern name and a seed."""

    colours: tuple
    pattern: str
    seed: int
    palette: str | None = None


COLLISIONS = ("hull", "box", "cylinder")   # not "mesh": PyBullet collides a concave mesh only when static


@dataclass(frozen=True)
class CollisionSpec:
    """A mesh object's collision: `kind` 'hull' (the mesh's convex hull), 'box' or 'cylinder' of (3,) `size`
    metres (a cylinder's x, y: diameter) at `pose` (x, y, z metres, roll, pitch, yaw rad: its centre) in the
    object's frame (footprint centre, z up, before `yaw`; default: standing on the origin)."""
    kind: str = "hull"
    size: tuple | None = None
    pose: tuple = (0.0,) * 6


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
    collision: CollisionSpec = CollisionSpec()
    centre_of_mass: tuple | None = None   # (3,) metres, object frame before `yaw`; None: the middle of `size`

    @property
    def height(self) -> float:
        return float(self.size[2])

    @property
    def com(self) -> np.ndarray:
        """(3,) metres: the centre of mass in the object's frame (footprint
        centre, z up, `yaw` applied): `centre_of_mass` turned by `yaw`, or
        half the height above the origin."""
        if self.centre_of_mass is None:
            return np.array([0.0, 0.0, self.height / 2])
        return rpy_matrix(0.0, 0.0, self.yaw) @ np.asarray(self.centre_of_mass, float)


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


MAX_EXTENT = 2.0          # metres: the largest object extent (a tabletop object; the sizes of the built-in ones are under 0.3)
MAX_MASS = 100.0         # kg
MAX_FRICTION = 10.0
MAX_ANGLE = 100.0        # radians, in absolute value (any angle fits in 2 pi; this only bounds nonsense)
MAX_SCALE = 1000.0
MAX_OBJECTS = 100        # objects in one catalogue
MAX_COLOURS = 32         # colours in one palette
MAX_SEED = 2 ** 32 - 1
MAX_MESH_BYTES = 50_000_000
MAX_IMAGE_BYTES = 20_000_000
MAX_IMAGE_SIDE = 8192    # pixels
COM_MARGIN = 0.01        # metres a centre of mass may lie outside the mesh's bounding box
MESH_SUFFIXES = (".obj",)
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def _resolve(ctx, d, key, where, base: Path, suffixes=None, limit=None) -> Path:
    value = d.get(key)
    if not isinstance(value, str) or not value:
        ctx.fail(d, key if key in d else None, f"{where}.{key}", f"expected a file path, got {excerpt(value)}")
    try:
        checked_path(value, "file")
    except WorkbookError as exc:
        ctx.fail(d, key, f"{where}.{key}", str(exc))
    if value.startswith("pybullet_data/"):
        path = Path(pybullet_data.getDataPath()) / value[len("pybullet_data/"):]
    else:
        path = (base / value).resolve()
    if suffixes and path.suffix.lower() not in suffixes:
        ctx.fail(d, key, f"{where}.{key}", f"expected a file ending in {' or '.join(suffixes)}, got {excerpt(value)}")
    try:
        regular_file(path, "file", limit)
    except WorkbookError as exc:
        ctx.fail(d, key, f"{where}.{key}", str(exc))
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
                     f"unknown palette {excerpt(palette)}; known: {', '.join(sorted(palettes))}")
        colours, name = palettes[palette], palette
    elif isinstance(palette, list) and 0 < len(palette) <= MAX_COLOURS:
        colours = tuple(parse_colour(ctx, tex, "palette", f"{where}.texture.palette", c) for c in palette)
        name = None
    else:
        ctx.fail(tex, "palette" if "palette" in tex else None, f"{where}.texture.palette",
                 f"expected a palette name or a list of 1 to {MAX_COLOURS} colours, got {excerpt(palette)}")
    pattern = tex.get("pattern")
    if not isinstance(pattern, str) or pattern not in PATTERNS:
        ctx.fail(tex, "pattern" if "pattern" in tex else None, f"{where}.texture.pattern",
                 f"expected one of {', '.join(PATTERNS)}, got {excerpt(pattern)}")
    seed = tex.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        ctx.fail(tex, "seed", f"{where}.texture.seed", f"expected a whole number in [0, {MAX_SEED}], got {excerpt(seed)}")
    return TextureSpec(colours=colours, pattern=pattern, seed=seed, palette=name)


_MESH_VERTICES: dict = {}   # (path, SHA-256 of its bytes) -> (N, 3) vertices read, in this process


def _mesh_vertices(path: Path) -> np.ndarray:
    """(N, 3) vertices of the mesh file `path` as Open3D reads them, kept per
    process for the file's contents: every capture chunk loads the catalogue."""
    key = (str(path), hashlib.sha256(path.read_bytes()).digest())
    if key not in _MESH_VERTICES:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):   # no warnings on stdout
            _MESH_VERTICES[key] = np.asarray(o3d.io.read_triangle_mesh(str(path)).vertices)
    return _MESH_VERTICES[key]


def _mesh_bounds(path: Path, scale, rpy):
    """Extents and the offset that puts the footprint centre at the origin,
    or None if no vertex could be read, or a str saying what is wrong with
    the vertices (not finite, or too large once scaled)."""
    vertices = _mesh_vertices(path)
    if len(vertices) == 0:
        return None
    if not np.isfinite(vertices).all():
        return "holds vertices that are NaN or infinite"
    with np.errstate(over="ignore", invalid="ignore"):
        vertices = (vertices * np.asarray(scale)) @ rpy_matrix(*rpy).T
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        extents = hi - lo
    if not (np.isfinite(extents).all() and np.isfinite(lo).all() and np.isfinite(hi).all()):
        return "holds vertices too large to be placed"
    if extents.max() > MAX_EXTENT or np.abs(np.concatenate([lo, hi])).max() > 10 * MAX_EXTENT:
        return (f"is {extents.max():.3g} m across (or far from its origin) once scaled; "
                f"at most {MAX_EXTENT} m expected")
    if extents.min() <= 0:
        return "is flat: its vertices span no volume"
    offset = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return tuple(float(v) for v in extents), tuple(float(v) for v in offset)


def check_image(path: Path) -> str | None:
    """None if `path` is an image PyBullet can use as a texture (PNG or JPEG,
    RGB or RGBA, 1 to MAX_IMAGE_SIDE pixels a side), else what is wrong.
    Decoding a scan's 2048-pixel texture takes a tenth of a second, and every
    capture chunk loads the catalogue, so the answer is kept per process for
    the file's contents (their SHA-256, a few milliseconds)."""
    try:
        if Path(path).stat().st_size > MAX_IMAGE_BYTES:
            return f"expected an image file of at most {MAX_IMAGE_BYTES} bytes"
        data = Path(path).read_bytes()
    except OSError as exc:
        return f"not a readable image ({exc.strerror or type(exc).__name__})"
    digest = hashlib.sha256(data).digest()
    if digest not in _IMAGE_CHECKS:
        _IMAGE_CHECKS[digest] = _decoded_image_problem(data)
    return _IMAGE_CHECKS[digest]


_IMAGE_CHECKS: dict = {}   # SHA-256 of an image file's bytes -> check_image's answer, in this process


def _decoded_image_problem(data: bytes) -> str | None:
    """What is wrong with the image file holding `data`, or None."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as image:
                if image.format not in ("PNG", "JPEG"):
                    return f"expected a PNG or JPEG image, got {image.format or 'another format'}"
                width, height = image.size
                if not (0 < width <= MAX_IMAGE_SIDE and 0 < height <= MAX_IMAGE_SIDE):
                    return f"expected an image of at most {MAX_IMAGE_SIDE} pixels a side, got {width} x {height}"
                image.load()   # decodes every pixel: a truncated or garbled file fails here
    except Exception as exc:  # PIL raises many kinds on a bad file
        return f"not a readable image ({type(exc).__name__})"
    return None


def _parse_collision(ctx, obj, where) -> CollisionSpec:
    w, value = f"{where}.collision", obj.get("collision", "hull")
    if value == "hull":
        return CollisionSpec()
    if value == "mesh" or (isinstance(value, dict) and "mesh" in value):
        ctx.fail(obj, "collision", w, "a concave mesh collides only when static; use hull, box or cylinder")
    if not (isinstance(value, dict) and len(value) == 1 and next(iter(value)) in COLLISIONS[1:]):
        ctx.fail(obj, "collision", w, f"expected hull, {{box: {{size: [x, y, z], pose: [...]}}}} or {{cylinder: ...}}")
    kind, d = next(iter(value.items()))
    if not isinstance(d, dict) or set(d) - {"size", "pose"}:
        ctx.fail(value, kind, f"{w}.{kind}", f"expected a mapping with size and an optional pose, got {excerpt(d)}")
    size = parse_vector(ctx, d, "size", f"{w}.{kind}", positive=True, high=MAX_EXTENT)
    pose = parse_vector(ctx, d, "pose", f"{w}.{kind}", n=6, default=(0, 0, size[2] / 2, 0, 0, 0), low=-MAX_ANGLE,
                   high=MAX_ANGLE)
    if (kind == "cylinder" and abs(size[0] - size[1]) > 1e-9) or max(map(abs, pose[:3])) > MAX_EXTENT:
        ctx.fail(d, "size", f"{w}.{kind}", f"expected a cylinder's x and y (its diameter) equal and a position "
                                          f"within {MAX_EXTENT} m, got size {list(size)}, pose {list(pose)}")
    return CollisionSpec(kind=kind, size=size, pose=pose)


def _parse_object(ctx, name, obj, palettes, base) -> ObjectSpec:
    where = f"objects.{name}"
    if not isinstance(obj, dict):
        ctx.fail(obj, None, where, "expected a mapping")
    shape = obj.get("shape")
    if not isinstance(shape, str) or shape not in SHAPES:
        ctx.fail(obj, "shape" if "shape" in obj else None, f"{where}.shape",
                 f"expected one of {', '.join(SHAPES)}, got {excerpt(shape)}")
    mass = parse_number(ctx, obj, "mass", where, positive=True, high=MAX_MASS)
    friction = parse_number(ctx, obj, "friction", where, default=0.8, positive=True, high=MAX_FRICTION)
    yaw = parse_number(ctx, obj, "yaw", where, default=0.0, low=-MAX_ANGLE, high=MAX_ANGLE)
    if shape in PRIMITIVES:
        size = parse_vector(ctx, obj, "size", where, positive=True, high=MAX_EXTENT)
        if shape == "cylinder" and abs(size[0] - size[1]) > 1e-9:
            ctx.fail(obj, "size", f"{where}.size",
                     f"a cylinder's x and y extents are its diameter and must be equal, got {list(size)}")
        if shape == "sphere" and max(size) - min(size) > 1e-9:
            ctx.fail(obj, "size", f"{where}.size",
                     f"a sphere's x, y and z extents are its diameter and must be equal, got {list(size)}")
        texture = _parse_texture(ctx, obj, where, palettes, base)
        return ObjectSpec(name=name, shape=shape, size=size, mass=mass, friction=friction,
                          yaw=yaw, texture=texture)
    mesh = _resolve(ctx, obj, "mesh", where, base, MESH_SUFFIXES, MAX_MESH_BYTES)
    texture_image = None
    if "texture_image" in obj:
        texture_image = _resolve(ctx, obj, "texture_image", where, base, IMAGE_SUFFIXES, MAX_IMAGE_BYTES)
        problem = check_image(texture_image)
        if problem:
            ctx.fail(obj, "texture_image", f"{where}.texture_image", f"{problem}: {texture_image}")
    scale = parse_vector(ctx, obj, "scale", where, positive=True, default=(1.0, 1.0, 1.0), high=MAX_SCALE)
    rpy = parse_vector(ctx, obj, "rpy", where, default=(0.0, 0.0, 0.0), low=-MAX_ANGLE, high=MAX_ANGLE)
    bounds = _mesh_bounds(mesh, scale, rpy)
    if bounds is None:
        ctx.fail(obj, "mesh", f"{where}.mesh", f"no vertices could be read from {mesh}")
    if isinstance(bounds, str):
        ctx.fail(obj, "mesh", f"{where}.mesh", f"the mesh {bounds}: {mesh}")
    size, offset = bounds
    texture = _parse_texture(ctx, obj, where, palettes, base) if "texture" in obj else None
    return ObjectSpec(name=name, shape="mesh", size=size, mass=mass, friction=friction, yaw=yaw,
                      texture=texture, mesh=mesh, texture_image=texture_image, scale=scale,
                      rpy=rpy, mesh_offset=offset, collision=_parse_collision(ctx, obj, where),
                      centre_of_mass=_parse_centre_of_mass(ctx, obj, where, size))


def _parse_centre_of_mass(ctx, obj, where, size):
    """A mesh entry's optional `centre_of_mass` (x, y, z metres, object frame
    before yaw), which must lie within the mesh's bounding box grown by
    COM_MARGIN (a Gazebo model's link origin, a millimetre or two below its
    mesh, is often its centre of mass)."""
    if "centre_of_mass" not in obj:
        return None
    com = parse_vector(ctx, obj, "centre_of_mass", where, low=-MAX_EXTENT, high=MAX_EXTENT)
    half = np.asarray(size) / 2 + COM_MARGIN
    if np.any(np.abs(com[:2]) > half[:2] + 1e-9) or not -COM_MARGIN - 1e-9 <= com[2] <= size[2] + COM_MARGIN + 1e-9:
        ctx.fail(obj, "centre_of_mass", f"{where}.centre_of_mass",
                 f"expected a point inside the mesh's bounding box, grown by {COM_MARGIN * 1000:g} mm (x, y within "
                 f"+/-{half[0]:.4g}, +/-{half[1]:.4g} m, z in [{-COM_MARGIN:g}, {size[2] + COM_MARGIN:.4g}] m), "
                 f"got {list(com)}")
    return com


def load_catalogue(path=None) -> Catalogue:
    """Read and validate a catalogue file (default: the built-in one).

    Raises WorkbookError naming the file, the line and the field on any
    problem: malformed YAML, unknown shape, a negative size, a missing mesh,
    a value out of range (see the MAX_ bounds above), a bad name.
    """
    path = checked_path(path, "catalogue") if path is not None else DEFAULT_CATALOGUE
    data = load_yaml(path)
    ctx = FileContext(path)
    if not isinstance(data, dict):
        raise WorkbookError("expected a mapping with an 'objects' section", file=path)
    palettes = {}
    raw_palettes = data.get("palettes", {}) or {}
    if not isinstance(raw_palettes, dict):
        ctx.fail(data, "palettes", "palettes", "expected a mapping of name: [colours]")
    for pname, colours in raw_palettes.items():
        if not valid_name(pname):
            ctx.fail(raw_palettes, pname, f"palettes.{excerpt(pname)}", f"palette {NAME_RULE}")
        if not isinstance(colours, list) or not 0 < len(colours) <= MAX_COLOURS:
            ctx.fail(raw_palettes, pname, f"palettes.{pname}", f"expected a list of 1 to {MAX_COLOURS} colours")
        palettes[pname] = tuple(parse_colour(ctx, raw_palettes, pname, f"palettes.{pname}", c) for c in colours)
    objects = data.get("objects")
    if not isinstance(objects, dict) or not objects:
        ctx.fail(data, "objects" if "objects" in data else None, "objects",
                 "expected a mapping of object name: recipe")
    if len(objects) > MAX_OBJECTS:
        ctx.fail(data, "objects", "objects", f"expected at most {MAX_OBJECTS} objects, got {len(objects)}")
    catalogue = Catalogue(path=path, palettes=palettes)
    for name, obj in objects.items():
        if not valid_name(name):
            ctx.fail(objects, name, f"objects.{excerpt(name)}", f"object {NAME_RULE}")
        catalogue.objects[name] = _parse_object(ctx, name, obj, palettes, path.parent)
    return catalogue
