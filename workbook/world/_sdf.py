"""Reading a Gazebo model folder's SDF as Gazebo's parser reads it: which
SDF (model.config), the first link's mass, visuals, collision geometry and
centre of mass, each checked, a problem refused in one line naming the file,
the line and the field (the parser notes each element's line: `line_of`).

Like Gazebo's parser it accepts whitespace, blank lines or a byte-order mark
before the XML declaration, SDF 1.4 to 1.9 (a 1.9 `<pose>` in degrees or as a
quaternion), comments, and elements it does not use (`ignored` lists them,
plugins included, for the import report). Poses are SDF's (x y z roll pitch
yaw, metres and radians, in the link's frame); `workbook.jobs` moves them into
the object's frame (the centre of the mesh's footprint at its lowest point).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xml.etree.ElementTree as StdElementTree
from defusedxml import ElementTree
from scipy.spatial.transform import Rotation

from ..base import WorkbookError, regular_file
from ..geometry import make_transform, rpy_matrix

MAX_XML_BYTES = 5_000_000
GEOMETRIES = ("box", "cylinder", "sphere", "mesh")
_READ = {"model": {"link", "pose", "static", "name"}, "link": {"inertial", "visual", "collision", "pose"},
         "visual": {"geometry", "pose", "material"}, "collision": {"geometry", "pose"}}


def inside(path: Path, root: Path, file, field: str, line: int | None = None) -> Path:
    """`path` with its symlinks resolved, refused (one line naming `file`
    and `field`) unless it lies inside `root`: a model folder may name the
    files of the model folders beside it (model://), never others on the
    disk, which the import would otherwise read and copy beside --out."""
    resolved = Path(path).resolve()
    if not resolved.is_relative_to(Path(root).resolve()):
        raise WorkbookError(f"refusing a file outside {root} ({path})", file=file, field=field, line=line)
    return resolved


class _Element(StdElementTree.Element):
    """An element that remembers the line it starts on (`line`)."""

    line = None


class _LineParser(ElementTree.DefusedXMLParser):
    """defusedxml's parser (no entities, no external references), noting each
    element's line, `skipped` lines (blank lines before the declaration) added."""

    def __init__(self, skipped: int = 0):
        super().__init__(target=StdElementTree.TreeBuilder(element_factory=_Element))
        self.skipped = skipped

    def _start(self, tag, attr_list):
        element = super()._start(tag, attr_list)
        element.line = self.parser.CurrentLineNumber + self.skipped
        return element


def line_of(element) -> int | None:
    """The line an element read by `read_xml` starts on (None for none)."""
    return getattr(element, "line", None)


def read_xml(path: Path, what: str):
    """The root element of an untrusted XML file (an SDF, a model.config, a
    world), parsed by defusedxml within MAX_XML_BYTES, each element with its
    `line` in the file; a byte-order mark and whitespace before the XML
    declaration are skipped, as Gazebo's parser skips them; anything else
    is a one-line WorkbookError (with the line where the parser stopped)."""
    regular_file(path, what, MAX_XML_BYTES)
    data = path.read_bytes()
    body = data.removeprefix(b"\xef\xbb\xbf").lstrip(b" \t\r\n")
    parser = _LineParser(skipped=data[:len(data) - len(body)].count(b"\n"))
    try:
        parser.feed(body)
        return parser.close()
    except StdElementTree.ParseError as exc:
        raise WorkbookError(f"not a readable {what} (ParseError)", file=path,
                            line=exc.position[0] + parser.skipped) from None
    except Exception as exc:  # defusedxml refusing entities or external references
        raise WorkbookError(f"not a readable {what} ({type(exc).__name__})", file=path,
                            line=getattr(getattr(parser, "parser", None), "CurrentLineNumber", None)) from None


def floats(element, n, where, path, parent=None):
    """The `n` finite numbers of an element's text (`element` None: missing,
    refused at the line of `parent`)."""
    text = getattr(element, "text", None)
    try:
        values = [float(v) for v in (text or "").split()]
    except ValueError:
        values = []
    if len(values) != n or not np.isfinite(values).all():
        raise WorkbookError(f"expected {n} numbers, got {text!r}", file=path, field=where,
                            line=line_of(element if element is not None else parent))
    return values


def pose_matrix(pose, path, where) -> np.ndarray:
    """(4, 4) transform of a <pose> element: x y z roll pitch yaw (radians,
    or degrees with SDF 1.9's degrees="true"), or x y z and a quaternion
    x y z w with rotation_format="quat_xyzw"."""
    if (pose.get("rotation_format") or "").strip() == "quat_xyzw":
        x, y, z, *quat = floats(pose, 7, where, path)
        if np.linalg.norm(quat) < 1e-9:
            raise WorkbookError("expected a quaternion that is not zero", file=path, field=where, line=line_of(pose))
        return make_transform(Rotation.from_quat(quat).as_matrix(), [x, y, z])
    x, y, z, *angles = floats(pose, 6, where, path)
    if (pose.get("degrees") or "").strip().lower() in ("true", "1"):
        angles = np.radians(angles)
    return make_transform(rpy_matrix(*angles), [x, y, z])


def element_pose(element, path, where) -> np.ndarray:
    """(4, 4) transform of an SDF element's <pose>, identity if none."""
    pose = element.find("pose") if element is not None else None
    return np.eye(4) if pose is None else pose_matrix(pose, path, f"{where}.pose")


def resolve_uri(element, folder: Path, sdf: Path, field: str = "visual.geometry.mesh.uri", roots=(),
                root: Path | None = None) -> Path:
    """A <uri> element's file: model://NAME/rest is the folder NAME beside `folder` (or in one of `roots`,
    the model paths of a world); a plain path is relative to `folder`; either way (and file://) it must lie
    inside `root` (default: the folder that holds `folder`) or one of `roots` (`inside`)."""
    uri = (element.text or "").strip()
    bases = [Path(root) if root is not None else folder.parent, *map(Path, roots)]
    if uri.startswith("model://"):
        name, _, rest = uri[len("model://"):].partition("/")
        candidates = [folder / rest] if name == folder.name else []
        candidates += [base / name / rest for base in bases]
        path = next((p for p in candidates if p.is_file()), candidates[0])
    elif uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = folder / uri
    if not path.is_file():
        raise WorkbookError(f"the file {uri!r} is not there ({path})", file=sdf, field=field, line=line_of(element))
    for base in bases:
        if Path(path).resolve().is_relative_to(base.resolve()):
            return Path(path).resolve()
    return inside(path, bases[0], sdf, field, line_of(element))


def newest_sdf(config_root, folder: Path, config: Path) -> Path | None:
    """The SDF a model.config names with the highest `version` among those
    present in the folder, as Gazebo picks it (a config may name one SDF
    per format version, oldest first, and name files that are not there);
    None if it names none that is there."""
    named = []
    for element in config_root.findall("sdf"):
        version = (element.get("version") or "0").strip()
        if element.text and element.text.strip() and (folder / element.text.strip()).is_file():
            inside(folder / element.text.strip(), folder, config, "sdf", line_of(element))
            try:
                key = tuple(int(v) for v in version.split("."))
            except ValueError:
                raise WorkbookError(f"expected a version like 1.5, got {version!r}", file=config,
                                    field="sdf.version", line=line_of(element)) from None
            named.append((key, element.text.strip()))
    return folder / max(named)[1] if named else None


def sdf_link(folder: Path):
    """(model.sdf path, its <model> element or None, its first <link> element) of a Gazebo model folder."""
    config = folder / "model.config"
    sdf = folder / "model.sdf"
    if config.is_file():
        sdf = newest_sdf(read_xml(config, "model.config"), folder, config) or sdf
    if not sdf.is_file():
        raise WorkbookError("not a Gazebo model folder: no model.sdf (or the SDF model.config names)", file=folder)
    root = read_xml(sdf, "SDF")
    link = root.find(".//link")
    if link is None:
        raise WorkbookError("expected a <model> with a <link>", file=sdf, field="model.link", line=line_of(root))
    return sdf, root.find(".//model"), link


@dataclass(frozen=True)
class Geometry:
    """An SDF <geometry>: `kind` box, cylinder, sphere or mesh; `size` (3,)
    extents in metres for a primitive (a cylinder's or sphere's x, y:
    its diameter), None for a mesh; `pose` (4, 4) its element's pose in the
    link frame; `element` the <box>/<cylinder>/<sphere>/<mesh> element."""

    kind: str
    size: tuple | None
    pose: np.ndarray
    element: object


def geometry_of(element, sdf: Path, where: str) -> Geometry | None:
    """The geometry of a <visual> or <collision> `element`, None if it has
    none of box, cylinder, sphere or mesh (e.g. a plane, a heightmap)."""
    geometry = element.find("geometry") if element is not None else None
    shape = next((g for g in geometry if g.tag in GEOMETRIES), None) if geometry is not None else None
    if shape is None:
        return None
    field = f"{where}.{shape.tag}"
    if shape.tag == "box":
        size = floats(shape.find("size"), 3, f"{field}.size", sdf, shape)
    elif shape.tag == "mesh":
        size = None
    else:
        radius = floats(shape.find("radius"), 1, f"{field}.radius", sdf, shape)[0]
        length = 2 * radius
        if shape.tag == "cylinder":
            length = floats(shape.find("length"), 1, f"{field}.length", sdf, shape)[0]
        size = [2 * radius, 2 * radius, length]
    if size is not None and not all(0 < s <= 10 for s in size):
        raise WorkbookError(f"expected sizes in (0, 10] metres, got {size}", file=sdf, field=field, line=line_of(shape))
    return Geometry(shape.tag, tuple(size) if size else None, element_pose(element, sdf, where), shape)


def link_collision(link, sdf: Path, offset: np.ndarray) -> tuple:
    """(catalogue `collision` value, what the report says) from the link's
    first <collision>: a box or cylinder moved into the object's frame
    (`offset`: the object's origin in the link frame), else 'hull'."""
    geometry = geometry_of(link.find("collision"), sdf, "collision")
    if geometry is None:
        return "hull", "hull (the SDF gives no collision)"
    if geometry.kind not in ("box", "cylinder"):
        return "hull", f"hull (the SDF's collision is a {geometry.kind})"
    position = geometry.pose[:3, 3] - offset
    rpy = Rotation.from_matrix(geometry.pose[:3, :3]).as_euler("xyz")
    pose = [round(float(v), 6) for v in (*position, *rpy)]
    return ({geometry.kind: {"size": [round(float(v), 6) for v in geometry.size], "pose": pose}},
            f"{geometry.kind} from the SDF")


def link_visuals(link, sdf: Path) -> list:
    """[(visual element, Geometry)] of the link's visuals that have a box,
    cylinder, sphere or mesh; refused if there is none."""
    visuals = link.findall("visual")
    found = [(v, g) for i, v in enumerate(visuals) if (g := geometry_of(v, sdf, f"link.visual[{i}]")) is not None]
    if not found:
        raise WorkbookError("expected a <visual> with a <mesh>, <box>, <cylinder> or <sphere>", file=sdf,
                            field="link.visual", line=line_of(visuals[0] if visuals else link))
    return found


def centre_of_mass(link, sdf: Path):
    """(3,) the link's <inertial><pose> position (its centre of mass) in the
    link frame, or None if the SDF gives none. Its rotation only turns the
    inertia tensor, which the workbook leaves to PyBullet."""
    inertial = link.find("inertial")
    if inertial is None or inertial.find("pose") is None:
        return None
    return element_pose(inertial, sdf, "link.inertial")[:3, 3]


def is_static(model) -> bool:
    """True if a <model> says <static>true</static> (Gazebo never moves it)."""
    element = model.find("static") if model is not None else None
    return element is not None and (element.text or "").strip().lower() in ("true", "1")


def ignored(model, link) -> list:
    """What the import does not use, as 'model.plugin gripper (libgrip.so)'
    or 'link.velocity_decay' lines, in file order: plugins, links after the
    first, and the elements of the model, its first link and that link's
    visuals and collisions that the import does not read."""
    lines = []
    for parent, where in ((model, "model"), (link, "link")):
        if parent is None:
            continue
        for child in parent:
            if child.tag == "plugin":
                lines.append(f"{where}.plugin {child.get('name', '?')} ({child.get('filename', '?')})")
            elif child.tag == "link" and child is not link:
                lines.append(f"model.link {child.get('name', '?')} (only the first link is read)")
            elif isinstance(child.tag, str) and child.tag not in _READ[where]:
                lines.append(f"{where}.{child.tag}")
        if where == "link":
            for kind in ("visual", "collision"):
                lines += [f"link.{kind}.{c.tag}" for e in parent.findall(kind) for c in e if c.tag not in _READ[kind]]
    return list(dict.fromkeys(lines))


# The colours of the Gazebo material scripts' common names (gazebo.material), RGB in [0, 1].
GAZEBO_COLOURS = {"Red": (0.8, 0.05, 0.05), "Green": (0.05, 0.7, 0.1), "Blue": (0.05, 0.1, 0.8),
                  "Yellow": (0.9, 0.85, 0.05), "Orange": (0.95, 0.5, 0.05), "Purple": (0.5, 0.1, 0.6),
                  "Turquoise": (0.1, 0.7, 0.7), "White": (0.95, 0.95, 0.95), "Grey": (0.5, 0.5, 0.5),
                  "DarkGrey": (0.25, 0.25, 0.25), "Black": (0.05, 0.05, 0.05), "Wood": (0.6, 0.4, 0.2)}


def visual_colour(visual, sdf: Path):
    """(RGB in [0, 1], where it came from) of a <visual>'s <material>: its
    <diffuse>, else a Gazebo/NAME script of a known colour; None if neither."""
    material = visual.find("material")
    if material is None:
        return None
    diffuse = material.find("diffuse")
    if diffuse is not None:
        values = (diffuse.text or "").split()
        rgb = floats(diffuse, len(values) if len(values) in (3, 4) else 4, "visual.material.diffuse", sdf)[:3]
        return tuple(float(np.clip(v, 0, 1)) for v in rgb), "material.diffuse"
    name = (material.findtext("script/name") or "").strip()
    colour = GAZEBO_COLOURS.get(name.removeprefix("Gazebo/").removesuffix("Transparent"))
    return (colour, f"material script {name}") if colour else None
