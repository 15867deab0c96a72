"""Checked fields of the workbook's YAML files (catalogue, worlds, pick
lists): numbers, vectors, colours, names and sections, each refused with a
WorkbookError naming the file, the field and its line (`FileContext`)."""
from __future__ import annotations

import math
import re
from pathlib import Path

from ._errors import WorkbookError, excerpt
from ._files import LineDict

NAME = re.compile(r"[A-Za-z0-9_]{1,64}")
NAME_RULE = "names are 1 to 64 letters, digits and _"
HEX_COLOUR = re.compile(r"#[0-9a-fA-F]{6}")
INSTANCE = re.compile(r"([A-Za-z0-9_]{1,64})(?:#([1-9][0-9]{0,2}))?")   # soap, soap#2 (up to #999)
INSTANCE_RULE = "an object name (1 to 64 letters, digits and _) or an instance of one, e.g. soap#2"


class FileContext:
    """Where we are in the file, for error messages."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, mapping, key, field_name: str, message: str):
        line = mapping.line(key) if isinstance(mapping, LineDict) else None
        raise WorkbookError(message, file=self.path, field=field_name, line=line)


def is_number(value) -> bool:
    """True for a finite int or float that is not a bool (an int too large
    for a float is not a number here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def valid_name(value) -> bool:
    """True for a str of 1 to 64 letters, digits and _ (the whole string: no
    trailing newline slips through)."""
    return isinstance(value, str) and NAME.fullmatch(value) is not None


def object_of(instance) -> str:
    """The catalogue object of an instance name: 'soap#2' -> 'soap', 'soap' -> 'soap'."""
    return str(instance).split("#", 1)[0]


def instance_name(name: str, k: int) -> str:
    """The k-th instance (1, 2, ...) of object `name`: 'soap', 'soap#2', ..."""
    return name if k == 1 else f"{name}#{k}"


def instance_names(ctx, data, objects) -> list:
    """The instance name of each entry of a world's `objects` list (a list of
    mappings with a `name`): a plain name becomes its object's first free
    instance (soap, soap#2, ...) in file order, after the names the file
    writes out itself (soap#3); an instance named twice, a malformed name or
    #1 (the first instance is the plain name) is an error on its line."""
    explicit = {o["name"] for o in objects if isinstance(o, dict) and isinstance(o.get("name"), str)
                and "#" in o["name"]}
    taken, out = set(), []
    for i, o in enumerate(objects):
        match = INSTANCE.fullmatch(o["name"]) if isinstance(o, dict) and isinstance(o.get("name"), str) else None
        if match is None or match.group(2) == "1":
            line = o.line() if isinstance(o, LineDict) else data.line("objects")
            raise WorkbookError(f"expected {{name: ..., pose: [x, y, z, yaw]}} with a name ({INSTANCE_RULE}; "
                                "not #1: the first instance is the plain name)", file=ctx.path, field=f"objects[{i}]",
                                line=line)
        name = o["name"]
        if match.group(2) is None:   # a plain name: the first instance no entry has taken or writes out
            name = next(instance_name(name, k) for k in range(1, len(objects) + len(explicit) + 2)
                        if instance_name(name, k) not in taken | explicit)
        if name in taken:
            ctx.fail(o, "name", f"objects[{i}].name", f"{name!r} is placed twice (name further instances of one "
                     f"object {match.group(1)}#2, {match.group(1)}#3, ... or just {match.group(1)} again)")
        taken.add(name)
        out.append(name)
    return out


def _in_range(ctx, d, key, field_name, value, low, high, positive, nonneg, unit=""):
    if positive and value <= 0:
        ctx.fail(d, key, field_name, f"expected a positive number{unit}, got {excerpt(value)}")
    if nonneg and value < 0:
        ctx.fail(d, key, field_name, f"expected a number >= 0{unit}, got {excerpt(value)}")
    if low is not None and value < low:
        ctx.fail(d, key, field_name, f"expected at least {low:g}{unit}, got {excerpt(value)}")
    if high is not None and value > high:
        ctx.fail(d, key, field_name, f"expected at most {high:g}{unit}, got {excerpt(value)}")


def parse_number(ctx, d, key, where, *, default=None, positive=False, nonneg=False, low=None, high=None):
    """`d[key]` as a checked float (`default` if absent; none: an error naming `where`.key and its line)."""
    if key not in d:
        if default is None:
            ctx.fail(d, None, f"{where}.{key}", "missing; expected a number")
        return float(default)
    value = d[key]
    if not is_number(value):
        ctx.fail(d, key, f"{where}.{key}", f"expected a number, got {excerpt(value)}")
    _in_range(ctx, d, key, f"{where}.{key}", value, low, high, positive, nonneg)
    return float(value)


def parse_vector(ctx, d, key, where, n=3, *, positive=False, default=None, low=None, high=None):
    """`d[key]` as a tuple of `n` checked floats (a single number counts thrice for a `scale`)."""
    if key not in d:
        if default is None:
            ctx.fail(d, None, f"{where}.{key}", f"missing; expected a list of {n} numbers")
        return tuple(float(v) for v in default)
    value = d[key]
    if is_number(value) and n == 3 and key == "scale":
        value = [value] * 3
    ok = isinstance(value, list) and len(value) == n and all(is_number(v) for v in value)
    if not ok:
        ctx.fail(d, key, f"{where}.{key}", f"expected a list of {n} numbers, got {excerpt(value)}")
    if positive and any(v <= 0 for v in value):
        ctx.fail(d, key, f"{where}.{key}", f"expected positive sizes in metres, got {excerpt(value)}")
    for v in value:
        _in_range(ctx, d, key, f"{where}.{key}", v, low, high, False, False)
    return tuple(float(v) for v in value)


def parse_colour(ctx, container, key, where, value):
    """A colour '#rrggbb' as an (r, g, b) tuple in [0, 1]; anything else fails at `container[key]`."""
    if not (isinstance(value, str) and HEX_COLOUR.fullmatch(value)):
        ctx.fail(container, key, where, f"expected a colour like '#a1b2c3', got {excerpt(value)}")
    return tuple(int(value[i:i + 2], 16) / 255.0 for i in (1, 3, 5))


def parse_mapping(ctx, data, what):
    """`data` itself, if it is a mapping (a file's top level); `what` says what it should hold."""
    if not isinstance(data, dict):
        raise WorkbookError(f"expected a mapping with {what}", file=ctx.path)
    return data


def parse_section(ctx, data, key, what):
    """The mapping `data[key]` (an empty one if missing or null)."""
    value = data.get(key, {})
    if value is None:
        return {}
    if not isinstance(value, dict):
        ctx.fail(data, key, key, f"expected a mapping of {what}, got {excerpt(value)}")
    return value


def parse_whole(ctx, d, key, where, default, low, high) -> int:
    """`d[key]` (or `default`) as an int in [low, high], checked like `parse_number`."""
    value = d.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        ctx.fail(d, key, f"{where}.{key}", f"expected a whole number in [{low}, {high}], got {excerpt(value)}")
    return int(value)
