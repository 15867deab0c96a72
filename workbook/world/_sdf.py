"""Reading a Gazebo model folder's SDF: which SDF (model.config), the first
link's mass, its visual mesh, its collision geometry and its centre of mass,
each checked, a problem refused in one line naming the file, the line and
the field (the parser notes each element's line: `line_of`).

Poses are SDF's (x y z roll pitch yaw, metres and radians, in the link's
frame); `workbook.jobs` moves them into the object's frame (the centre
of the mesh's footprint at its lowest point), given as `offset`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import xml.etree.ElementTree as StdElementTree
from defusedxml import ElementTree
from scipy.spatial.transform import Rotation

from ..base import WorkbookError, regular_file
from ..geometry import make_transform, rpy_matrix

MAX_XML_BYTES = 5_000_000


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
    """defusedxml's parser (no entities, no external references), noting each element's line."""

    def __init__(self):
        super().__init__(target=StdElementTree.TreeBuilder(element_factory=_Element))

    def _start(self, tag, attr_list):
        element = super()._start(tag, attr_list)
        element.line = self.parser.CurrentLineNumber
        return element


def line_of(element) -> int | None:
    """The line an element read by `read_xml` starts on (None for none)."""
    return getattr(element, "line", None)


def read_xml(path: Path, what: str):
    """The root element of an untrusted XML file (an SDF, a model.config), parsed
    by defusedxml within MAX_XML_BYTES, each element with its `line`; anything
    else is a one-line WorkbookError (with the line where the parser stopped)."""
    regular_file(path, what, MAX_XML_BYTES)
    parser = _LineParser()
    try:
        parser.feed(path.read_bytes())
        return parser.close()
    except StdElementTree.ParseError as exc:
        raise WorkbookError(f"not a readable {what} (ParseError)", file=path, line=exc.position[0]) from None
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


def element_pose(element, path, where) -> np.ndarray:
    """(4, 4) transform of an SDF element's <pose> (x y z roll pitch yaw), identity if none."""
    pose = element.find("pose") if element is not None else None
    if pose is None:
        return np.eye(4)
    x, y, z, r, p, yw = floats(pose, 6, f"{where}.pose", path)
    return make_transform(rpy_matrix(r, p, yw), [x, y, z])


def resolve_uri(element, folder: Path, sdf: Path) -> Path:
    """A mesh <uri> element's path: model://NAME/rest is the folder NAME beside `folder`; a plain path is
    relative to `folder`; either way (and file://) it must lie inside the folder that holds `folder` (`inside`)."""
    uri = (element.text or "").strip()
    if uri.startswith("model://"):
        name, _, rest = uri[len("model://"):].partition("/")
        path = (folder.parent / name / rest) if name != folder.name else folder / rest
    elif uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = folder / uri
    if not path.is_file():
        raise WorkbookError(f"the mesh {uri!r} is not there ({path})", file=sdf, field="visual.geometry.mesh.uri",
                            line=line_of(element))
    return inside(path, folder.parent, sdf, "visual.geometry.mesh.uri", line_of(element))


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


def link_collision(link, sdf: Path, offset: np.ndarray) -> tuple:
    """(catalogue `collision` value, what the report says) from the link's
    first <collision>: a box or cylinder moved into the object's frame
    (`offset`: the object's origin in the link frame), else 'hull'."""
    element = link.find("collision")
    geometry = element.find("geometry") if element is not None else None
    if geometry is None:
        return "hull", "hull (the SDF gives no collision)"
    T = element_pose(element, sdf, "collision")
    box, cylinder = geometry.find("box"), geometry.find("cylinder")
    if box is not None:
        kind, size = "box", floats(box.find("size"), 3, "collision.box.size", sdf, box)
    elif cylinder is not None:
        radius = floats(cylinder.find("radius"), 1, "collision.cylinder.radius", sdf, cylinder)[0]
        length = floats(cylinder.find("length"), 1, "collision.cylinder.length", sdf, cylinder)[0]
        kind, size = "cylinder", [2 * radius, 2 * radius, length]
    else:
        return "hull", f"hull (the SDF's collision is a {geometry[0].tag if len(geometry) else 'nothing'})"
    position = T[:3, 3] - offset
    rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz")
    pose = [round(float(v), 6) for v in (*position, *rpy)]
    return {kind: {"size": [round(float(v), 6) for v in size], "pose": pose}}, f"{kind} from the SDF"


def mesh_visual(link, sdf: Path):
    """The link's first <visual> with a <mesh><uri>; a link drawn only by SDF
    primitives (box, cylinder, sphere) is refused, saying what to write instead."""
    visuals = link.findall("visual")
    visual = next((v for v in visuals if v.find("geometry/mesh/uri") is not None), None)
    if visual is not None:
        return visual
    geometries = [v.find("geometry") for v in visuals]
    shapes = [shape for g in geometries if g is not None for shape in g]
    if shapes:
        raise WorkbookError(f"the visual is an SDF <{shapes[0].tag}>, not a mesh: import-models converts textured "
                            f"meshes; write a catalogue entry with shape: box or cylinder and a texture recipe instead",
                            file=sdf, field="link.visual.geometry", line=line_of(shapes[0]))
    raise WorkbookError("expected a <visual> with a <mesh><uri>", file=sdf, field="link.visual",
                        line=line_of(visuals[0] if visuals else link))


def centre_of_mass(link, sdf: Path, offset: np.ndarray, vertices: np.ndarray):
    """The link's <inertial><pose> position (its centre of mass) in the
    object's frame (`offset`: the object's origin in the link frame), as a
    list of 3 metres, or None if the SDF gives none. Its rotation only turns
    the inertia tensor, which the workbook leaves to PyBullet. A centre of
    mass outside the mesh's bounding box is refused."""
    inertial = link.find("inertial")
    if inertial is None or inertial.find("pose") is None:
        return None
    com = element_pose(inertial, sdf, "link.inertial")[:3, 3]
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    if np.any(com < lo - 1e-6) or np.any(com > hi + 1e-6):
        raise WorkbookError(f"the centre of mass {com.round(4).tolist()} m lies outside the mesh (from "
                            f"{lo.round(4).tolist()} to {hi.round(4).tolist()} m, link frame)",
                            file=sdf, field="link.inertial.pose", line=line_of(inertial.find("pose")))
    return [round(float(v), 6) for v in com - offset]
