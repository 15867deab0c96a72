"""One Gazebo model folder read into an object or a piece of furniture, in memory.

A link drawn by a mesh becomes a mesh entry (its SDF collision box or
cylinder, its centre of mass in the object's frame); a link drawn by an SDF
box, cylinder or sphere becomes the catalogue's own shape of that size, its
texture recipe coloured as the visual's material (or the folder's texture
image) is. A model more than MAX_OBJECT_EXTENT across is furniture: a table
if it is static with a flat top (of its SDF boxes and cylinders, else of its
mesh: `_import_furniture`), else refused with its reason; a static model
that is an open box (of SDF boxes, or a mesh) is a container.
"""
from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
from PIL import Image

from ..world import (COM_MARGIN, MAX_EXTENT, centre_of_mass, check_image, element_pose, floats, geometry_of, ignored,
    is_static, line_of, link_collision, link_visuals, resolve_uri, sdf_link, visual_colour)
from ..base import WorkbookError
from ._imported import (DEFAULT_MASS, Furniture, Imported, converted, mesh_centre_of_mass, object_offset,
    plain_name)
from ._import_furniture import FLAT_TOP_AREA, mesh_open_container, mesh_table_top
from ._mesh_files import folder_texture, read_mesh

MAX_OBJECT_EXTENT = 0.5   # metres: a model larger than this across is furniture, not an object the PR2 picks
COM_EDGE = 0.001          # metres: a centre of mass nearer the mesh's bounding box than this is at its edge


def read_gazebo_folder(folder: Path):
    """One Gazebo model folder, read and converted in memory: an `Imported` object or a `Furniture`."""
    sdf, model, link = sdf_link(folder)
    return read_model(folder, sdf, model, link)


def read_model(folder: Path, sdf: Path, model, link, roots=(), name=None, root=None):
    """A <model> element (`link` its first link) of the file `sdf`, its relative and model:// URIs resolved
    against `folder` (and the model folders under `roots`): an `Imported` object or a `Furniture`, named
    `name` (default: the model's own name); every file it names must lie under `root` (default: the folder
    holding `folder`) or `roots`."""
    name = plain_name(name or (model.get("name", folder.name) if model is not None else folder.name))
    mass = _mass(link, sdf)
    visuals = link_visuals(link, sdf)
    chosen = next((pair for pair in visuals if pair[1].kind == "mesh"), visuals[0])
    skipped = ignored(model, link) + [f"link.visual {v.get('name', '?')} (a {g.kind}; only one visual is drawn)"
                                      for v, g in visuals if v is not chosen[0]]
    if chosen[1].kind == "mesh":
        mesh, image = _visual_mesh(folder, sdf, *chosen, roots, root)
        lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    else:
        lo, hi = _primitive_bounds([g for _, g in visuals])
    container = open_container(link, sdf) if is_static(model) else None
    if container is None and is_static(model) and chosen[1].kind == "mesh":
        container = mesh_open_container(mesh, element_pose(link, sdf, "link"))
    if container is not None:
        centre, top, size = container
        return Furniture(name, str(folder), "container", f"static, open at the top {top:.3f} m high, {size[0]:.2f} x "
                         f"{size[1]:.2f} x {size[2]:.2f} m: a drop box", round(top, 4),
                         tuple(round(float(v), 4) for v in size), skipped, tuple(round(float(c), 4) for c in centre))
    if (hi - lo).max() > MAX_OBJECT_EXTENT and (chosen[1].kind != "mesh" or (hi - lo).max() <= MAX_EXTENT):
        return _furniture(name, folder, sdf, model, link, lo, hi, skipped, mesh if chosen[1].kind == "mesh" else None)
    if chosen[1].kind == "mesh":
        item = _mesh_object(name, folder, sdf, link, mesh, image, mass)
    else:
        item = _primitive_object(name, folder, sdf, link, *chosen, mass)
    item.report["ignored"] = skipped
    if is_static(model):   # a database folder may mark an object static; a catalogue object always moves
        item.adjust("static: the SDF holds it fixed where it stands; imported as an object that moves, so that it "
                    "can be picked (import-world does not place a static model as an object)")
    return item


def _mass(link, sdf: Path) -> float:
    element = link.find("inertial/mass")
    mass = floats(element, 1, "link.inertial.mass", sdf)[0] if element is not None else DEFAULT_MASS
    if not 0 < mass <= 100:
        raise WorkbookError(f"expected a mass in (0, 100] kg, got {mass}", file=sdf, field="link.inertial.mass",
                            line=line_of(element))
    return mass


def _visual_mesh(folder: Path, sdf: Path, visual, geometry, roots=(), root=None) -> tuple:
    """(trimesh.Trimesh in the link frame, its image or None) of a <mesh> visual: its file, `<scale>` and pose."""
    uri = geometry.element.find("uri")
    if uri is None:
        raise WorkbookError("expected a <uri> in the <mesh>", file=sdf, field="visual.geometry.mesh.uri",
                            line=line_of(geometry.element))
    mesh, image = read_mesh(resolve_uri(uri, folder, sdf, roots=roots, root=root), folder)
    scale_element = geometry.element.find("scale")
    scale = floats(scale_element, 3, "visual.mesh.scale", sdf) if scale_element is not None else [1, 1, 1]
    mesh.apply_transform(geometry.pose @ np.diag([*scale, 1.0]))
    return mesh, image


def _mesh_object(name, folder: Path, sdf: Path, link, mesh, image, mass: float) -> Imported:
    """A mesh entry: the SDF's collision box or cylinder (else hull) and its centre of mass in the object's frame."""
    offset = object_offset(mesh.vertices)
    collision, said = link_collision(link, sdf, offset)
    item = converted(name, mesh, image, mass, collision, {"collision": said, "centre_of_mass": None}, folder)
    item.origin = tuple(float(v) for v in offset)
    own, how = mesh_centre_of_mass(mesh)
    item.mesh_com = [round(float(v), 6) for v in own - offset]
    given = centre_of_mass(link, sdf)
    if given is None:
        return item
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    depth = float(min((given - lo).min(), (hi - given).min()))   # how far inside the bounding box; < 0 outside
    com = [round(float(v), 6) for v in given - offset]
    if depth < -COM_MARGIN:
        item.adjust(f"centre of mass: the SDF's {np.round(given, 4).tolist()} m (link frame) lies "
                    f"{-depth * 1000:.1f} mm outside the mesh, more than the {COM_MARGIN * 1000:g} mm a catalogue "
                    f"takes; moved to {how}, {item.mesh_com} m")
        com = item.mesh_com
    else:
        item.com_at_edge = depth < COM_EDGE
    item.entry["centre_of_mass"] = item.report["centre_of_mass"] = com
    return item


def _primitive_bounds(geometries) -> tuple:
    """(lo, hi) (3,) of the boxes around primitive geometries at their poses (link frame)."""
    corners = np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5], indexing="ij")).reshape(3, -1).T
    points = np.vstack([(corners * g.size) @ g.pose[:3, :3].T + g.pose[:3, 3] for g in geometries])
    return points.min(axis=0), points.max(axis=0)


def _primitive_object(name, folder: Path, sdf: Path, link, visual, geometry, mass: float) -> Imported:
    """The catalogue's own box, cylinder or sphere of the visual's size and yaw, with a texture recipe."""
    R = geometry.pose[:3, :3]
    if geometry.kind != "sphere" and R[2, 2] < 1 - 1e-6:
        raise WorkbookError(f"the <{geometry.kind}> visual is turned away from upright (roll or pitch); the "
                            "catalogue's shapes stand upright: give the model a mesh visual", file=sdf,
                            field="link.visual.pose", line=line_of(visual.find("pose")))
    yaw = float(np.arctan2(R[1, 0], R[0, 0])) if geometry.kind != "sphere" else 0.0
    texture, said = _primitive_texture(name, folder, sdf, visual)
    size = [round(float(v), 6) for v in geometry.size]
    entry = {"shape": geometry.kind, "size": size, "mass": mass, "texture": texture}
    if abs(yaw) > 1e-9:
        entry["yaw"] = round(yaw, 6)
    report = {"name": name, "source": str(folder), "shape": geometry.kind, "faces": None, "extents": size,
              "texture": said, "mass": mass, "collision": f"the {geometry.kind} itself", "centre_of_mass": None,
              "adjustments": []}
    item = Imported(name, entry, None, None, report, sdf_collision=geometry.kind,
                    origin=tuple(float(v) for v in geometry.pose[:3, 3] - [0.0, 0.0, size[2] / 2]))
    collision = geometry_of(link.find("collision"), sdf, "collision")
    if collision is not None and (collision.kind != geometry.kind or not np.allclose(collision.size or 0, size)):
        item.adjust(f"collision: the SDF's is a {collision.kind} {list(collision.size or [])}; the catalogue's "
                    f"{geometry.kind} collides as the shape it draws")
    given = centre_of_mass(link, sdf)
    middle = geometry.pose[:3, 3]
    if given is not None and np.linalg.norm(given - middle) > COM_EDGE:
        item.adjust(f"centre of mass: the {geometry.kind}'s middle; the SDF's {np.round(given, 4).tolist()} m "
                    f"(link frame) is not used (a catalogue primitive's centre of mass is its middle)")
    return item


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(round(float(np.clip(c, 0, 1)) * 255)):02x}" for c in rgb)


def _primitive_texture(name, folder: Path, sdf: Path, visual) -> tuple:
    """(texture recipe, what the report says): the visual's material colour,
    else the three main colours of the folder's texture image, else grey."""
    seed = zlib.crc32(name.encode()) & 0xFFFF
    found = visual_colour(visual, sdf)
    if found is not None:
        colour, where = found
        return ({"palette": [_hex(colour), _hex(np.asarray(colour) * 0.6)], "pattern": "bands", "seed": seed},
                f"a recipe in the colour of its {where}")
    texture = folder_texture(folder)
    if texture is not None:
        problem = check_image(texture)
        if problem:
            raise WorkbookError(problem, file=texture)
        with Image.open(texture) as image:
            small = image.convert("RGB").resize((64, 64)).quantize(3, method=Image.Quantize.MEDIANCUT)
        counts = sorted(small.getcolors(), reverse=True)
        palette = small.getpalette()
        colours = [_hex(np.array(palette[3 * i:3 * i + 3]) / 255) for _, i in counts]
        return ({"palette": colours, "pattern": "label", "seed": seed},
                f"a recipe in the main colours of {texture.name} (a catalogue primitive takes a recipe)")
    return ({"palette": ["#9a9a9a", "#5c5c5c"], "pattern": "bands", "seed": seed},
            "a grey recipe (the SDF names no colour the import knows)")


def table_top(link, sdf: Path):
    """(top height m, (x, y) size m, (x, y) centre m) of a model's flat top, in its model frame: of its box
    and cylinder collisions (else visuals), the highest one at least FLAT_TOP_AREA large seen from above;
    None if none."""
    link_T = element_pose(link, sdf, "link")
    for kind in ("collision", "visual"):
        found = []
        for i, element in enumerate(link.findall(kind)):
            g = geometry_of(element, sdf, f"link.{kind}[{i}]")
            if g is not None and g.kind in ("box", "cylinder") and g.size[0] * g.size[1] >= FLAT_TOP_AREA:
                T = link_T @ g.pose
                found.append((T[2, 3] + g.size[2] / 2, tuple(g.size[:2]), tuple(T[:2, 3])))
        if found:
            return max(found)
    return None


def open_container(link, sdf: Path):
    """((x, y) centre, top height, (3,) size) in the model frame of a model whose box collisions make an open
    box: a floor (the lowest box, covering most of the footprint) and at least four thin walls up to its top;
    None otherwise."""
    link_T = element_pose(link, sdf, "link")
    boxes = []
    for i, element in enumerate(link.findall("collision")):
        g = geometry_of(element, sdf, f"link.collision[{i}]")
        if g is None or g.kind != "box":
            return None
        T = link_T @ g.pose
        half = np.abs(T[:3, :3]) @ np.asarray(g.size) / 2
        boxes.append((T[:3, 3] - half, T[:3, 3] + half))
    if len(boxes) < 5:
        return None
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    size = hi - lo
    floor = [b for b in boxes if b[1][2] < lo[2] + 0.3 * size[2]
             and np.prod(b[1][:2] - b[0][:2]) >= 0.5 * size[0] * size[1]]
    walls = [b for b in boxes if b[1][2] > hi[2] - 0.01 and min(b[1][:2] - b[0][:2]) <= 0.15 * min(size[:2])]
    if not floor or len(walls) < 4:
        return None
    return tuple((lo[:2] + hi[:2]) / 2), float(hi[2]), tuple(size)


def _furniture(name, folder: Path, sdf: Path, model, link, lo, hi, skipped, mesh=None) -> Furniture:
    """A model too large to pick: a table if static with a flat top at its highest point (of its SDF boxes
    and cylinders, else of its `mesh`), else refused."""
    extent = float((hi - lo).max())
    top = table_top(link, sdf)
    if top is None and mesh is not None:
        top = mesh_table_top(mesh, element_pose(link, sdf, "link"))
    if is_static(model) and top is not None and top[0] >= element_pose(link, sdf, "link")[2, 3] + hi[2] - 0.03:
        height, size, centre = top
        return Furniture(name, str(folder), "table", f"static, with a flat top {height:.3f} m high, {size[0]:.2f} x "
                         f"{size[1]:.2f} m: a table, not an object (import-world places it as one)",
                         round(float(height), 4), tuple(round(float(s), 4) for s in size), skipped,
                         tuple(round(float(c), 4) for c in centre))
    why = "it is not static" if not is_static(model) else "it has no flat top"
    return Furniture(name, str(folder), "refused", f"{extent:.2f} m across, more than the {MAX_OBJECT_EXTENT:g} m "
                     f"an object the PR2 picks may be, and not a table ({why})", ignored=skipped)
