"""Placements: the objects a world file puts on its tables, with instance names.

A world may place one catalogue object more than once. Each placement is an
*instance*, named after its object: the first `soap`, the next `soap#2`,
`soap#3` (a world file may also write `soap#2` itself). `object_of` gives an
instance's catalogue object. Poses are metres and radians in the world frame.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .catalogue import MAX_ANGLE
from .errors import WorkbookError, excerpt
from .fields import is_number

MAX_REACH = 20.0            # |x|, |y| of anything placed in the world (metres)
MAX_HEIGHT = 5.0            # z of anything placed, and a table's height (metres)
MAX_PLACED = 100            # objects in one world, items in one pick list
INSTANCE = re.compile(r"([A-Za-z0-9_]{1,64})(?:#([1-9][0-9]{0,2}))?")   # soap, soap#2 (up to #999)
INSTANCE_RULE = "an object name (letters, digits and _, 1 to 64) or an instance of one, e.g. soap#2"


def object_of(instance: str) -> str:
    """The catalogue object of an instance name: 'soap#2' -> 'soap', 'soap' -> 'soap'."""
    return str(instance).split("#", 1)[0]


def instance_name(name: str, k: int) -> str:
    """The k-th instance (1, 2, ...) of object `name`: 'soap', 'soap#2', ..."""
    return name if k == 1 else f"{name}#{k}"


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


def parse_placements(ctx, data, objects) -> list:
    """The world file's `objects` as Placements with instance names: a plain
    name is its object's first free instance (soap, soap#2, ...) in file
    order, after the names the file writes out itself (soap#3); an instance
    named twice is an error on the second one's line."""
    explicit = {o["name"] for o in objects if isinstance(o, dict) and isinstance(o.get("name"), str)
                and "#" in o["name"]}
    taken, out = set(), []
    for i, o in enumerate(objects):
        w = f"objects[{i}]"
        match = INSTANCE.fullmatch(o.get("name")) if isinstance(o, dict) and isinstance(o.get("name"), str) else None
        if match is None or match.group(2) == "1":
            line = o.line() if isinstance(o, dict) else data.line("objects")
            raise WorkbookError(f"expected {{name: ..., pose: [x, y, z, yaw]}} with a name ({INSTANCE_RULE}; "
                                "not #1: the first instance is the plain name)", file=ctx.path, field=w, line=line)
        distractor = o.get("distractor", False)
        if not isinstance(distractor, bool):
            ctx.fail(o, "distractor", f"{w}.distractor", f"expected true or false, got {excerpt(distractor)}")
        name = o["name"]
        if match.group(2) is None:   # a plain name: the first instance no entry has taken or writes out
            name = next(instance_name(name, k) for k in range(1, 2 * MAX_PLACED + 2)
                        if instance_name(name, k) not in taken | explicit)
        if name in taken:
            ctx.fail(o, "name", f"{w}.name", f"{name!r} is placed twice (name further instances of one object "
                     f"{match.group(1)}#2, {match.group(1)}#3, ... or just {match.group(1)} again)")
        taken.add(name)
        out.append(Placement(name=name, pose=_pose(ctx, o, w), distractor=distractor, line=o.line()))
    return out
