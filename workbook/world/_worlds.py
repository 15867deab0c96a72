"""Worlds, furniture, drop boxes and pick lists, read from `data/`.

Everything here is plain data: the YAML files are validated and turned into
dataclasses; `workbook.sim` builds them in PyBullet. Units are metres and
radians in the world frame (z up, x forward from the robot, y to its left).

Worlds and pick lists name objects; the catalogue says what they are. An
unknown name is an error that names the file and the line. A world may place
one catalogue object more than once: each placement is an *instance*, named
after its object, the first `soap`, the next `soap#2`, `soap#3` (a world file
may also write `soap#2` itself); `object_of` gives an instance's object. A
pick list may name an object more than once: one request per item.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._catalogue import DATA_DIR, MAX_ANGLE, Catalogue
from ..base import (NAME_RULE, FileContext, instance_names, is_number, object_of, parse_colour, parse_mapping,
    parse_number, parse_section, parse_vector, parse_whole, valid_name, WorkbookError, excerpt, checked_path,
    load_yaml, regular_file)

LAYOUT_FILE = DATA_DIR / "layout.yaml"
BOXES_FILE = DATA_DIR / "dropbox.yaml"
WORLD_NAMES = ("1", "2", "3", "challenge")
PICK_LISTS = (1, 2, 3, 4)   # the test_scene_num of the built-in pick lists (4: the challenge world)

# Bounds on what a world, layout or box file may say (metres, radians).
MAX_REACH = 20.0            # |x|, |y| of anything placed in the world
MAX_HEIGHT = 5.0            # z of anything placed, and a table's height
MAX_FURNITURE = 20.0        # a table's or a drop box's extent
MAX_PLACED = 100            # objects in one world, items in one pick list
MAX_BOXES = 8
MAX_TABLES = 16
MAX_SCENE_NUM = 10 ** 6
WORLD_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}")   # it becomes part of file names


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
    from which the camera's pose follows (see `workbook.sim.camera_pose`)."""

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
    """An object in a world: its instance name (its catalogue object's name,
    or `object#k` for the k-th one of several) and pose (x, y, z metres,
    yaw, roll, pitch radians)."""

    name: str
    pose: tuple
    distractor: bool = False
    line: int | None = None

    @property
    def object(self) -> str:
        """The catalogue object this placement is an instance of."""
        return object_of(self.name)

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
    scene_num_line: int | None = None   # the line of test_scene_num in the world file

    def names(self, include_distractors: bool = False) -> list:
        """The instance names of the placements (see Placement)."""
        return [p.name for p in self.objects if include_distractors or not p.distractor]

    def check_names(self, catalogue: Catalogue, distractors: Catalogue | None = None):
        """Every object the world places must be in the catalogue (or, for a
        distractor, in the world's distractor catalogue)."""
        for p in self.objects:
            source = distractors if p.distractor else catalogue
            if source is None or p.object not in source:
                where = "distractor catalogue" if p.distractor else f"catalogue {catalogue.path}"
                known = ", ".join(sorted(source.names)) if source is not None else "none"
                raise WorkbookError(f"unknown object {p.object!r}: not in the {where} (it has: {known})",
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


def _parse_tables(ctx, tables, where="tables") -> dict:
    if not isinstance(tables, dict) or not tables or len(tables) > MAX_TABLES:
        raise WorkbookError(f"expected a mapping of 1 to {MAX_TABLES} table name: {{centre, size, height}}",
                            file=ctx.path, field=where)
    out = {}
    for name, t in tables.items():
        if not valid_name(name):
            ctx.fail(tables, name, f"{where}.{excerpt(name)}", f"table {NAME_RULE}")
        w = f"{where}.{name}"
        if not isinstance(t, dict):
            ctx.fail(tables, name, w, "expected a mapping with centre, size and height")
        out[name] = Table(name=name, centre=parse_vector(ctx, t, "centre", w, n=2, low=-MAX_REACH, high=MAX_REACH),
                          size=parse_vector(ctx, t, "size", w, n=2, positive=True, high=MAX_FURNITURE),
                          height=parse_number(ctx, t, "height", w, positive=True, high=MAX_HEIGHT),
                          yaw=parse_number(ctx, t, "yaw", w, default=0.0, low=-MAX_ANGLE, high=MAX_ANGLE))
    return out


def _parse_boxes(ctx, boxes, where="boxes") -> list:
    if not isinstance(boxes, list) or not boxes or len(boxes) > MAX_BOXES:
        raise WorkbookError(f"expected a list of 1 to {MAX_BOXES} drop boxes", file=ctx.path, field=where)
    out = []
    for i, b in enumerate(boxes):
        w = f"{where}[{i}]"
        if not isinstance(b, dict):
            raise WorkbookError("expected a mapping", file=ctx.path, field=w)
        for key in ("name", "arm", "group"):
            if not valid_name(b.get(key)):
                ctx.fail(b, key if key in b else None, f"{w}.{key}",
                         f"expected a name ({NAME_RULE}), got {excerpt(b.get(key))}")
        if b["arm"] not in ("left", "right"):
            ctx.fail(b, "arm", f"{w}.arm", f"expected left or right, got {excerpt(b['arm'])}")
        position = parse_vector(ctx, b, "position", w, low=-MAX_REACH, high=MAX_REACH)
        if not 0 <= position[2] <= MAX_HEIGHT:
            ctx.fail(b, "position", f"{w}.position", f"expected a height (z) in [0, {MAX_HEIGHT}] m, got {position[2]}")
        size = parse_vector(ctx, b, "size", w, positive=True, high=MAX_FURNITURE)
        wall = parse_number(ctx, b, "wall", w, default=0.01, positive=True)
        if wall >= min(size[:2]) / 2:
            ctx.fail(b, "wall", f"{w}.wall", f"expected a wall thinner than half the box ({min(size[:2]) / 2:g} m), "
                     f"got {wall:g}")
        out.append(DropBox(name=b["name"], arm=b["arm"], group=b["group"],
                           colour=parse_colour(ctx, b, "colour", f"{w}.colour", b.get("colour")),
                           position=position, size=size, wall=wall))
    groups = [b.group for b in out]
    if len(set(groups)) != len(groups):
        raise WorkbookError(f"two boxes share a group: {groups}", file=ctx.path, field=where)
    return out


def load_boxes(path=None) -> list:
    """The drop boxes (default: `data/dropbox.yaml`)."""
    path = checked_path(path, "box file") if path is not None else BOXES_FILE
    ctx = FileContext(path)
    data = parse_mapping(ctx, load_yaml(path), "a 'boxes' list")
    return _parse_boxes(ctx, data.get("boxes"))


def load_layout(path=None):
    """Tables, robot mount and camera (default: `data/layout.yaml`)."""
    path = checked_path(path, "layout file") if path is not None else LAYOUT_FILE
    ctx = FileContext(path)
    data = parse_mapping(ctx, load_yaml(path), "tables, robot and camera")
    tables = _parse_tables(ctx, data.get("tables"))
    r = parse_section(ctx, data, "robot", "robot figures")
    d = RobotMount()
    robot = RobotMount(base_size=parse_vector(ctx, r, "base_size", "robot", positive=True, default=d.base_size,
                                         high=MAX_FURNITURE),
                       base_link_z=parse_number(ctx, r, "base_link_z", "robot", default=d.base_link_z, low=0, high=1),
                       torso_origin=parse_vector(ctx, r, "torso_origin", "robot", default=d.torso_origin, low=-2, high=2),
                       torso_lift=parse_number(ctx, r, "torso_lift", "robot", default=d.torso_lift, low=0.0, high=0.33))
    c = parse_section(ctx, data, "camera", "camera figures")
    dc = CameraSpec()
    camera = CameraSpec(mount=parse_vector(ctx, c, "mount", "camera", default=dc.mount, low=-2, high=2),
                        pitch=parse_number(ctx, c, "pitch", "camera", default=dc.pitch, low=-MAX_ANGLE, high=MAX_ANGLE),
                        width=parse_whole(ctx, c, "width", "camera", dc.width, 16, 4096),
                        height=parse_whole(ctx, c, "height", "camera", dc.height, 16, 4096),
                        hfov=parse_number(ctx, c, "hfov", "camera", default=dc.hfov, positive=True, high=3.1),
                        near=parse_number(ctx, c, "near", "camera", default=dc.near, positive=True, high=100),
                        far=parse_number(ctx, c, "far", "camera", default=dc.far, positive=True, high=100))
    if camera.far <= camera.near:
        ctx.fail(c, "far", "camera.far", f"expected more than camera.near ({camera.near}), got {camera.far}")
    return tables, robot, camera


def world_path(world) -> Path:
    """The file of a built-in world (1, 2, 3 or 'challenge'), or `world` itself
    if it is a path to a YAML file."""
    key = str(world)
    if key in WORLD_NAMES:
        return DATA_DIR / "worlds" / (f"world{key}.yaml" if key.isdigit() else f"{key}.yaml")
    path = checked_path(key, "world file")
    if path.suffix in (".yaml", ".yml"):
        return path
    raise WorkbookError(f"unknown world {excerpt(key)}: expected 1, 2, 3, challenge or a .yaml file", field="world")


def _pose(ctx, o, w) -> tuple:
    pose = o.get("pose")
    if not (isinstance(pose, list) and len(pose) in (4, 6) and all(is_number(v) for v in pose)):
        ctx.fail(o, "pose" if "pose" in o else None, f"{w}.pose",
                 f"expected [x, y, z, yaw] or [x, y, z, yaw, roll, pitch], got {excerpt(pose)}")
    x, y, z, *angles = pose
    if abs(x) > MAX_REACH or abs(y) > MAX_REACH or not -1.0 <= z <= MAX_HEIGHT:
        ctx.fail(o, "pose", f"{w}.pose", f"expected |x|, |y| <= {MAX_REACH} m and z in [-1, {MAX_HEIGHT}] m, "
                 f"got {excerpt(pose)}")
    if any(abs(a) > MAX_ANGLE for a in angles):
        ctx.fail(o, "pose", f"{w}.pose", f"expected angles within +-{MAX_ANGLE} rad, got {excerpt(pose)}")
    return tuple(float(v) for v in pose) + (0.0,) * (6 - len(pose))


def load_world(world, layout=None, boxes=None) -> World:
    """Read a world: its objects and poses, with the default furniture and
    boxes unless the world file gives its own `tables` and `boxes`. Its
    `name` (default: the file's stem) must be a plain name, since output
    files are named after it."""
    path = world_path(world)
    ctx = FileContext(path)
    data = parse_mapping(ctx, load_yaml(path), "name, test_scene_num and objects")
    tables, robot, camera = load_layout(layout)
    if "tables" in data:
        tables = _parse_tables(ctx, data["tables"])
    box_list = _parse_boxes(ctx, data["boxes"]) if "boxes" in data else load_boxes(boxes)
    # Output files are named after the world: a name given must be a plain one; the file's own
    # name, the default, is made one (other characters become _).
    name = data.get("name", re.sub(r"[^A-Za-z0-9_.-]", "_", path.stem)[:64].lstrip(".") or "world")
    if not (isinstance(name, str) and WORLD_NAME.fullmatch(name)):
        ctx.fail(data, "name", "name", "expected a world name of 1 to 64 letters, digits, _, - and . (not "
                 f"first), as output files are named after it; got {excerpt(name)}")
    num = data.get("test_scene_num")
    if isinstance(num, bool) or not isinstance(num, int) or not 0 <= num <= MAX_SCENE_NUM:
        ctx.fail(data, "test_scene_num" if "test_scene_num" in data else None, "test_scene_num",
                 f"expected a whole number in [0, {MAX_SCENE_NUM}], got {excerpt(num)}")
    objects = data.get("objects")
    if not isinstance(objects, list) or len(objects) > MAX_PLACED:
        ctx.fail(data, "objects" if "objects" in data else None, "objects",
                 f"expected a list of at most {MAX_PLACED} {{name, pose}}, got {excerpt(objects)}")
    placements = []
    for i, (o, instance) in enumerate(zip(objects, instance_names(ctx, data, objects))):
        distractor = o.get("distractor", False)
        if not isinstance(distractor, bool):
            ctx.fail(o, "distractor", f"objects[{i}].distractor", f"expected true or false, got {excerpt(distractor)}")
        placements.append(Placement(name=instance, pose=_pose(ctx, o, f"objects[{i}]"), distractor=distractor,
                                    line=o.line()))
    distractors = None
    if "distractors" in data:
        value = data["distractors"]
        if not isinstance(value, str) or not value:
            ctx.fail(data, "distractors", "distractors", f"expected a catalogue file path, got {excerpt(value)}")
        try:
            distractors = (path.parent / checked_path(value, "distractor catalogue")).resolve()
            regular_file(distractors, "distractor catalogue")
        except WorkbookError as exc:
            ctx.fail(data, "distractors", "distractors", str(exc))
    return World(name=name, test_scene_num=num, path=path,
                 objects=placements, tables=tables, boxes=box_list, robot=robot, camera=camera,
                 distractors=distractors, scene_num_line=data.line("test_scene_num"))


def pick_list_path(world) -> Path:
    """The built-in pick list of 1, 2, 3 or 'challenge' (or of test scene
    1 to 4), or `world` itself if it is a path to a YAML file."""
    key = str(world)
    num = {"challenge": "4"}.get(key, key)
    if num in ("1", "2", "3", "4"):
        return DATA_DIR / "pick_lists" / f"pick_list_{num}.yaml"
    path = checked_path(key, "pick list")
    if path.suffix in (".yaml", ".yml"):
        return path
    raise WorkbookError(f"no built-in pick list {excerpt(key)}: expected 1, 2, 3, challenge or a .yaml file")


def world_pick_list(world: World, catalogue: Catalogue | None = None, pick_list=None) -> "PickList":
    """The pick list for `world`: `pick_list` (a path) if given, else the
    built-in one of its test_scene_num; checked against the catalogue and
    the world's box groups. A world whose test_scene_num has no built-in
    list is an error naming the world file's line."""
    groups = [b.group for b in world.boxes]
    if pick_list is not None:
        return load_pick_list(pick_list, catalogue, groups=groups)
    if world.test_scene_num not in PICK_LISTS:
        raise WorkbookError(f"there is no built-in pick list for test scene {world.test_scene_num} (only for "
                            f"{', '.join(map(str, PICK_LISTS))}); give one with --pick-list",
                            file=world.path, line=world.scene_num_line, field="test_scene_num")
    return load_pick_list(world.test_scene_num, catalogue, groups=groups)


def load_pick_list(world, catalogue: Catalogue | None = None, groups=None) -> PickList:
    """A world's pick list (1, 2, 3, 'challenge' or a path). With a catalogue,
    unknown names are an error; with `groups`, so is an unknown group. An
    object may be listed more than once (a world with two soaps): each item
    asks for one more of it."""
    path = pick_list_path(world)
    ctx = FileContext(path)
    data = parse_mapping(ctx, load_yaml(path), "test_scene_num and object_list")
    items = data.get("object_list")
    if not isinstance(items, list) or len(items) > MAX_PLACED:
        ctx.fail(data, "object_list" if "object_list" in data else None, "object_list",
                 f"expected a list of at most {MAX_PLACED} {{name, group}}, got {excerpt(items)}")
    num = data.get("test_scene_num")
    if num is not None and (isinstance(num, bool) or not isinstance(num, int) or not 0 <= num <= MAX_SCENE_NUM):
        ctx.fail(data, "test_scene_num", "test_scene_num", f"expected a whole number in [0, {MAX_SCENE_NUM}], "
                 f"got {excerpt(num)}")
    out = []
    for i, it in enumerate(items):
        w = f"object_list[{i}]"
        if not isinstance(it, dict) or not valid_name(it.get("name")) or not valid_name(it.get("group")):
            line = it.line() if isinstance(it, dict) else data.line("object_list")
            raise WorkbookError(f"expected {{name: ..., group: ...}} with names ({NAME_RULE})", file=path,
                                field=w, line=line)
        if groups is not None and it["group"] not in groups:
            ctx.fail(it, "group", f"{w}.group", f"expected one of {', '.join(groups)}, got {excerpt(it['group'])}")
        out.append(PickItem(name=it["name"], group=it["group"], line=it.line()))
    pick_list = PickList(test_scene_num=num, items=out, path=path)
    if catalogue is not None:
        pick_list.check_names(catalogue)
    return pick_list
