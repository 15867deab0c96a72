"""Worlds, furniture, drop boxes and pick lists, read from `data/`.

Everything here is plain data: the YAML files are validated and turned into
dataclasses; `workbook.scene` builds them in PyBullet. Units are metres and
radians in the world frame (z up, x forward from the robot, y to its left).

Worlds and pick lists name objects; the catalogue says what they are. An
unknown name is an error that names the file and the line.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .catalogue import DATA_DIR, Catalogue, _colour, _Ctx, _number, _vector
from .errors import WorkbookError
from .yamlio import load_yaml

LAYOUT_FILE = DATA_DIR / "layout.yaml"
BOXES_FILE = DATA_DIR / "dropbox.yaml"
WORLD_NAMES = ("1", "2", "3", "challenge")


@dataclass(frozen=True)
class Table:
    """A table: top surface at z = `height`, footprint `size` (x, y) centred
    at `centre` (x, y), turned by `yaw`."""

    name: str
    centre: tuple
    size: tuple
    height: float
    yaw: float = 0.0

    def contains_xy(self, xy) -> bool:
        """Whether the point (x, y) (metres, world frame) lies over the top."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        dx, dy = xy[0] - self.centre[0], xy[1] - self.centre[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        return bool(abs(u) <= self.size[0] / 2 and abs(v) <= self.size[1] / 2)


@dataclass(frozen=True)
class DropBox:
    """An open box. `position` (x, y, z) is the centre of its opening, `size`
    its outer extents; it stands on whatever is below it."""

    name: str
    arm: str
    group: str
    colour: tuple
    position: tuple
    size: tuple
    wall: float = 0.01


@dataclass(frozen=True)
class RobotMount:
    """The PR2's base and torso figures, and its torso joint position (m),
    from which the camera's pose follows (see `workbook.camera.camera_pose`)."""

    base_size: tuple = (0.65, 0.65, 0.29)
    base_link_z: float = 0.051
    torso_origin: tuple = (-0.05, 0.0, 0.939)
    torso_lift: float = 0.01


@dataclass(frozen=True)
class CameraSpec:
    """The RGB-D camera: mount offset from the torso link (m), pitch down
    (rad), image size (px), horizontal field of view (rad), depth range (m)."""

    mount: tuple = (0.065, 0.0, 0.4)
    pitch: float = 0.75
    width: int = 640
    height: int = 480
    hfov: float = 1.5
    near: float = 0.5
    far: float = 4.5


@dataclass(frozen=True)
class Placement:
    """An object in a world: its name and pose (x, y, z, yaw, roll, pitch)."""

    name: str
    pose: tuple
    distractor: bool = False
    line: int | None = None

    @property
    def position(self) -> np.ndarray:
        return np.array(self.pose[:3])

    @property
    def yaw(self) -> float:
        return float(self.pose[3])


@dataclass
class World:
    name: str
    test_scene_num: int
    path: Path
    objects: list
    tables: dict
    boxes: list
    robot: RobotMount
    camera: CameraSpec
    distractors: Path | None = None

    def names(self, include_distractors: bool = False) -> list:
        return [p.name for p in self.objects if include_distractors or not p.distractor]

    def check_names(self, catalogue: Catalogue, distractors: Catalogue | None = None):
        """Every object the world places must be in the catalogue (or, for a
        distractor, in the world's distractor catalogue)."""
        for p in self.objects:
            source = distractors if p.distractor else catalogue
            if source is None or p.name not in source:
                where = "distractor catalogue" if p.distractor else f"catalogue {catalogue.path}"
                known = ", ".join(sorted(source.names)) if source is not None else "none"
                raise WorkbookError(f"unknown object {p.name!r}: not in the {where} (it has: {known})",
                                    file=self.path, line=p.line, field="objects")


@dataclass(frozen=True)
class PickItem:
    name: str
    group: str
    line: int | None = None


@dataclass
class PickList:
    test_scene_num: int
    items: list
    path: Path

    def check_names(self, catalogue: Catalogue):
        for item in self.items:
            if item.name not in catalogue:
                raise WorkbookError(
                    f"unknown object {item.name!r}: not in catalogue {catalogue.path} "
                    f"(it has: {', '.join(sorted(catalogue.names))})",
                    file=self.path, line=item.line, field="object_list")


def _mapping(ctx, data, what):
    if not isinstance(data, dict):
        raise WorkbookError(f"expected a mapping with {what}", file=ctx.path)
    return data


def _parse_tables(ctx, tables, where="tables") -> dict:
    if not isinstance(tables, dict) or not tables:
        raise WorkbookError("expected a mapping of table name: {centre, size, height}",
                            file=ctx.path, field=where)
    out = {}
    for name, t in tables.items():
        w = f"{where}.{name}"
        if not isinstance(t, dict):
            ctx.fail(tables, name, w, "expected a mapping with centre, size and height")
        out[name] = Table(name=name, centre=_vector(ctx, t, "centre", w, n=2),
                          size=_vector(ctx, t, "size", w, n=2, positive=True),
                          height=_number(ctx, t, "height", w, positive=True),
                          yaw=_number(ctx, t, "yaw", w, default=0.0))
    return out


def _parse_boxes(ctx, boxes, where="boxes") -> list:
    if not isinstance(boxes, list) or not boxes:
        raise WorkbookError("expected a list of drop boxes", file=ctx.path, field=where)
    out = []
    for i, b in enumerate(boxes):
        w = f"{where}[{i}]"
        if not isinstance(b, dict):
            raise WorkbookError("expected a mapping", file=ctx.path, field=w)
        for key in ("name", "arm", "group"):
            if not isinstance(b.get(key), str):
                ctx.fail(b, key if key in b else None, f"{w}.{key}", "expected a name")
        if b["arm"] not in ("left", "right"):
            ctx.fail(b, "arm", f"{w}.arm", f"expected left or right, got {b['arm']!r}")
        out.append(DropBox(name=b["name"], arm=b["arm"], group=b["group"],
                           colour=_colour(ctx, b, "colour", f"{w}.colour", b.get("colour")),
                           position=_vector(ctx, b, "position", w),
                           size=_vector(ctx, b, "size", w, positive=True),
                           wall=_number(ctx, b, "wall", w, default=0.01, positive=True)))
    groups = [b.group for b in out]
    if len(set(groups)) != len(groups):
        raise WorkbookError(f"two boxes share a group: {groups}", file=ctx.path, field=where)
    return out


def load_boxes(path=None) -> list:
    """The drop boxes (default: `data/dropbox.yaml`)."""
    path = Path(path) if path is not None else BOXES_FILE
    ctx = _Ctx(path)
    data = _mapping(ctx, load_yaml(path), "a 'boxes' list")
    return _parse_boxes(ctx, data.get("boxes"))


def load_layout(path=None):
    """Tables, robot mount and camera (default: `data/layout.yaml`)."""
    path = Path(path) if path is not None else LAYOUT_FILE
    ctx = _Ctx(path)
    data = _mapping(ctx, load_yaml(path), "tables, robot and camera")
    tables = _parse_tables(ctx, data.get("tables"))
    r = data.get("robot", {}) or {}
    d = RobotMount()
    robot = RobotMount(base_size=_vector(ctx, r, "base_size", "robot", positive=True, default=d.base_size),
                       base_link_z=_number(ctx, r, "base_link_z", "robot", default=d.base_link_z),
                       torso_origin=_vector(ctx, r, "torso_origin", "robot", default=d.torso_origin),
                       torso_lift=_number(ctx, r, "torso_lift", "robot", default=d.torso_lift))
    c = data.get("camera", {}) or {}
    dc = CameraSpec()
    camera = CameraSpec(mount=_vector(ctx, c, "mount", "camera", default=dc.mount),
                        pitch=_number(ctx, c, "pitch", "camera", default=dc.pitch),
                        width=int(_number(ctx, c, "width", "camera", default=dc.width, positive=True)),
                        height=int(_number(ctx, c, "height", "camera", default=dc.height, positive=True)),
                        hfov=_number(ctx, c, "hfov", "camera", default=dc.hfov, positive=True),
                        near=_number(ctx, c, "near", "camera", default=dc.near, positive=True),
                        far=_number(ctx, c, "far", "camera", default=dc.far, positive=True))
    if camera.far <= camera.near:
        ctx.fail(c, "far", "camera.far", f"expected more than camera.near ({camera.near}), got {camera.far}")
    return tables, robot, camera


def world_path(world) -> Path:
    """The file of a built-in world (1, 2, 3 or 'challenge'), or `world` itself
    if it is a path to a YAML file."""
    key = str(world)
    if key in WORLD_NAMES:
        return DATA_DIR / "worlds" / (f"world{key}.yaml" if key.isdigit() else f"{key}.yaml")
    path = Path(key)
    if path.suffix in (".yaml", ".yml"):
        return path
    raise WorkbookError(f"unknown world {world!r}: expected 1, 2, 3, challenge or a .yaml file")


def load_world(world, layout=None, boxes=None) -> World:
    """Read a world: its objects and poses, with the default furniture and
    boxes unless the world file gives its own `tables` and `boxes`."""
    path = world_path(world)
    ctx = _Ctx(path)
    data = _mapping(ctx, load_yaml(path), "name, test_scene_num and objects")
    tables, robot, camera = load_layout(layout)
    if "tables" in data:
        tables = _parse_tables(ctx, data["tables"])
    box_list = _parse_boxes(ctx, data["boxes"]) if "boxes" in data else load_boxes(boxes)
    num = data.get("test_scene_num")
    if isinstance(num, bool) or not isinstance(num, int):
        ctx.fail(data, "test_scene_num" if "test_scene_num" in data else None, "test_scene_num",
                 f"expected a whole number, got {num!r}")
    objects = data.get("objects")
    if not isinstance(objects, list):
        ctx.fail(data, "objects" if "objects" in data else None, "objects",
                 "expected a list of {name, pose}")
    placements = []
    for i, o in enumerate(objects):
        w = f"objects[{i}]"
        if not isinstance(o, dict) or not isinstance(o.get("name"), str):
            raise WorkbookError("expected {name: ..., pose: [x, y, z, yaw]}", file=path, field=w)
        pose = o.get("pose")
        ok = isinstance(pose, list) and len(pose) in (4, 6) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in pose)
        if not ok:
            ctx.fail(o, "pose" if "pose" in o else None, f"{w}.pose",
                     f"expected [x, y, z, yaw] or [x, y, z, yaw, roll, pitch], got {pose!r}")
        pose = [float(v) for v in pose] + [0.0] * (6 - len(pose))
        placements.append(Placement(name=o["name"], pose=tuple(pose),
                                    distractor=bool(o.get("distractor", False)), line=o.line()))
    names = [p.name for p in placements]
    if len(set(names)) != len(names):
        raise WorkbookError(f"an object is placed twice: {names}", file=path, field="objects")
    distractors = None
    if "distractors" in data:
        distractors = (path.parent / str(data["distractors"])).resolve()
    return World(name=str(data.get("name", path.stem)), test_scene_num=num, path=path,
                 objects=placements, tables=tables, boxes=box_list, robot=robot, camera=camera,
                 distractors=distractors)


def pick_list_path(world) -> Path:
    key = str(world)
    num = {"challenge": "4"}.get(key, key)
    if num in ("1", "2", "3", "4"):
        return DATA_DIR / "pick_lists" / f"pick_list_{num}.yaml"
    return Path(key)


def load_pick_list(world, catalogue: Catalogue | None = None, groups=None) -> PickList:
    """A world's pick list (1, 2, 3, 'challenge' or a path). With a catalogue,
    unknown names are an error; with `groups`, so is an unknown group."""
    path = pick_list_path(world)
    ctx = _Ctx(path)
    data = _mapping(ctx, load_yaml(path), "test_scene_num and object_list")
    items = data.get("object_list")
    if not isinstance(items, list):
        ctx.fail(data, "object_list" if "object_list" in data else None, "object_list",
                 "expected a list of {name, group}")
    out = []
    for i, it in enumerate(items):
        w = f"object_list[{i}]"
        if not isinstance(it, dict) or not isinstance(it.get("name"), str) or not isinstance(it.get("group"), str):
            line = it.line() if isinstance(it, dict) else data.line("object_list")
            raise WorkbookError("expected {name: ..., group: ...}", file=path, field=w, line=line)
        if groups is not None and it["group"] not in groups:
            ctx.fail(it, "group", f"{w}.group", f"expected one of {', '.join(groups)}, got {it['group']!r}")
        out.append(PickItem(name=it["name"], group=it["group"], line=it.line()))
    pick_list = PickList(test_scene_num=data.get("test_scene_num"), items=out, path=path)
    if catalogue is not None:
        pick_list.check_names(catalogue)
    return pick_list
