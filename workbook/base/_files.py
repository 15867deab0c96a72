"""Files in, checked at the boundary; YAML with line numbers; files out atomically.

Every file the workbook reads may come from someone else, so reading checks
it before anything is parsed: the path (no NUL, no over-long name), the kind
of file (a regular file: a FIFO, a device or a folder given as a file is
refused without being opened for reading, so nothing blocks), its size, and,
for text, UTF-8 without control characters.

`load_yaml` returns plain dicts and lists, but every mapping remembers the
line of each of its keys (`LineDict.line(key)`), so a validation error can say
"data/catalogue.yaml:12: objects.soap.size: ...". It bounds what a YAML file
may ask for: nesting depth, the size of the document once its aliases are
expanded, and the length of a number; a number in exponent form (``-2e-05``)
is read as a number (YAML 1.2's rule, not PyYAML's 1.1 one that needs a dot).
"""
from __future__ import annotations

import errno
import json
import os
import re
import stat
import tempfile
from pathlib import Path
from typing import Any, Callable

import yaml

from ._errors import WorkbookError, excerpt

MAX_YAML_BYTES = 1_000_000      # a catalogue, world or requests file is a few kB
MAX_DEPTH = 32                  # nesting levels of a YAML document
MAX_NODES = 100_000             # values in a YAML document, counting each alias as what it expands to
MAX_NUMBER_DIGITS = 40          # characters of one number in YAML
MAX_NAME = 255                  # bytes of one path component (the usual file-system limit)


# --- reading files ------------------------------------------------------------------------

def _short(text: str, limit: int = 100) -> str:
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def checked_path(path, what: str = "file", field: str | None = None) -> Path:
    """`path` as a Path, refused (WorkbookError) if it holds a NUL or a
    component longer than the file system allows."""
    text = os.fspath(path) if isinstance(path, os.PathLike) else path
    if not isinstance(text, str):
        raise WorkbookError(f"expected a path for the {what}, got {excerpt(text)}", field=field)
    if "\x00" in text:
        raise WorkbookError(f"the {what} path holds a NUL character", file=_short(text), field=field)
    if not text:
        raise WorkbookError(f"expected a path for the {what}, got an empty one", field=field)
    if any(len(part.encode("utf-8", "surrogateescape")) > MAX_NAME for part in Path(text).parts):
        raise WorkbookError(f"a name in the {what} path is longer than {MAX_NAME} bytes",
                            file=_short(text), field=field)
    return Path(text)


def regular_file(path, what: str = "file", limit: int | None = None) -> tuple[Path, int]:
    """(path, size in bytes) of an existing regular file no larger than `limit`
    bytes; anything else is a WorkbookError naming the file. Only stats: a
    FIFO or device is refused before it is opened."""
    path = checked_path(path, what)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise WorkbookError("file not found", file=path) from None
    except OSError as exc:
        raise WorkbookError(f"cannot read ({exc.strerror or exc})", file=path) from None
    if stat.S_ISDIR(info.st_mode):
        raise WorkbookError(f"expected a {what}, got a folder", file=path)
    if not stat.S_ISREG(info.st_mode):
        raise WorkbookError(f"expected a regular {what}, got a FIFO, socket or device", file=path)
    if limit is not None and info.st_size > limit:
        raise WorkbookError(f"too large: {info.st_size} bytes, at most {limit} expected", file=path)
    return path, info.st_size


def read_bytes(path, what: str = "file", limit: int = MAX_YAML_BYTES, start: int = 0, count: int | None = None) -> bytes:
    """The bytes of a regular file of at most `limit` bytes (or `count` bytes
    from `start` only). Opened without blocking, and checked again once open,
    so a file swapped for a FIFO cannot hang the reader."""
    path, _ = regular_file(path, what, limit)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise WorkbookError(f"cannot read ({exc.strerror or exc})", file=path) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_size > limit:
            raise WorkbookError(f"expected a regular {what} of at most {limit} bytes", file=path)
        with os.fdopen(fd, "rb", closefd=False) as f:
            f.seek(start)
            return f.read(limit + 1 if count is None else count)
    except OSError as exc:
        raise WorkbookError(f"cannot read ({exc.strerror or exc})", file=path) from None
    finally:
        os.close(fd)


# Characters YAML allows in a document (its "printable" set), as PyYAML checks them.
_NOT_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010FFFF]")


def read_text(path, what: str = "file", limit: int = MAX_YAML_BYTES) -> str:
    """The text of a UTF-8 file (see `read_bytes`); bytes that are not UTF-8
    or a control character are a WorkbookError naming the file and line."""
    data = read_bytes(path, what, limit)
    path = Path(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise WorkbookError(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
                            file=path, line=line) from None
    bad = _NOT_PRINTABLE.search(text)
    if bad:
        line = text.count("\n", 0, bad.start()) + 1
        raise WorkbookError(f"holds the control character U+{ord(bad.group()):04X}, which text files may not",
                            file=path, line=line)
    return text.removeprefix("\ufeff")


def read_json(path, what: str = "JSON file", limit: int = MAX_YAML_BYTES, problem: str = "") -> Any:
    """The JSON value of a UTF-8 file (read as `read_text` reads it); text
    that is not JSON is a WorkbookError naming the file and line, its
    message starting with `problem` (e.g. "the model card is not valid: ")."""
    path = Path(path)
    text = read_text(path, what, limit)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise WorkbookError(f"{problem}not JSON ({exc.msg})", file=path, line=exc.lineno) from None
    except RecursionError:
        raise WorkbookError(f"{problem}not JSON (nested too deep)", file=path) from None


# --- YAML ---------------------------------------------------------------------------------

class LineDict(dict):
    """A dict that knows the source line of each key (1-based)."""

    lines: dict
    start_line: int | None = None

    def line(self, key: Any = None) -> int | None:
        if key is None:
            return self.start_line
        try:
            return getattr(self, "lines", {}).get(key, self.start_line)
        except TypeError:   # an unhashable key has no line
            return self.start_line


class _Loader(yaml.SafeLoader):
    """SafeLoader with bounds (depth, expanded size, number length), line
    numbers on mappings, and YAML 1.2's exponent floats."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._sizes = {}   # id(node) -> values it holds once aliases are expanded

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            target = self.anchors.get(event.anchor)
            if target is not None and id(target) not in self._sizes:
                raise yaml.composer.ComposerError(None, None, f"the alias *{excerpt(event.anchor)[1:-1]} refers to "
                                                  "a collection it is inside of", event.start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.composer.ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels",
                                                  self.peek_event().start_mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            children = []
        size = 1 + sum(self._sizes.get(id(c), 1) for c in children)
        if size > MAX_NODES:
            raise yaml.composer.ComposerError(None, None, f"holds more than {MAX_NODES} values once its aliases "
                                              "are expanded", node.start_mark)
        self._sizes[id(node)] = size
        return node

    def construct_yaml_int(self, node):
        if len(node.value) > MAX_NUMBER_DIGITS:
            raise yaml.constructor.ConstructorError(None, None, f"a number of {len(node.value)} characters; "
                                                    f"at most {MAX_NUMBER_DIGITS} expected", node.start_mark)
        return super().construct_yaml_int(node)

    def construct_yaml_float(self, node):
        if len(node.value) > MAX_NUMBER_DIGITS:
            raise yaml.constructor.ConstructorError(None, None, f"a number of {len(node.value)} characters; "
                                                    f"at most {MAX_NUMBER_DIGITS} expected", node.start_mark)
        return super().construct_yaml_float(node)


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)
    out = LineDict()
    out.lines = {}
    out.start_line = node.start_mark.line + 1
    for key_node, value_node in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(None, None, "a mapping key must be a plain value, "
                                                    "not a list or a mapping", key_node.start_mark)
        key = loader.construct_object(key_node, deep=True)
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {excerpt(key)}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                              re.compile(r"^[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                              list("-+0123456789."))


def parse_yaml(text: str, path) -> Any:
    """Parse YAML `text` (read from `path`, named in errors)."""
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        problem = exc.problem or exc.context or "not valid YAML"
        raise WorkbookError(f"malformed YAML: {problem}", file=path, line=line) from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, max(exc.position, 0)) + 1
        raise WorkbookError(f"malformed YAML: {exc.reason}", file=path, line=line) from None
    except yaml.YAMLError as exc:
        raise WorkbookError(f"malformed YAML: {exc}", file=path) from None
    except RecursionError:   # a guard: the depth bound stops this first
        raise WorkbookError(f"malformed YAML: nested too deep", file=path) from None


def load_yaml(path: str | os.PathLike) -> Any:
    """Parse a YAML file; a missing, unreadable, oversized or malformed file
    raises WorkbookError naming the file and the line."""
    path = checked_path(path, "YAML file")
    return parse_yaml(read_text(path, "YAML file"), path)


# --- writing files ------------------------------------------------------------------------

def check_out_dir(path, field: str, _shown: Path | None = None) -> Path:
    """Refuse (WorkbookError naming `field`) an output folder that cannot be
    written: it or a parent is a file, or the nearest existing folder is not
    writable. Creates nothing, so a command can check all its outputs before
    it writes any."""
    path = checked_path(path, "output folder", field)
    shown = _shown or path   # the path the user gave, named in messages
    probe = path.absolute()
    while True:
        try:
            info = os.stat(probe)
        except OSError as exc:
            if exc.errno not in (errno.ENOENT, errno.ENOTDIR):
                raise WorkbookError(f"cannot use this folder ({exc.strerror or exc})", file=path, field=field) from None
            if probe.parent == probe:
                break
            probe = probe.parent   # not there (or under a file): look at what holds it
            continue
        if not stat.S_ISDIR(info.st_mode):
            what = "this is a file" if probe == shown.absolute() else f"this is under {probe}, which is a file"
            raise WorkbookError(f"expected a {'folder' if _shown is None else 'file path'}; {what}",
                                file=shown, field=field)
        if not os.access(probe, os.W_OK | os.X_OK):
            raise WorkbookError(f"cannot write here: {probe} is read-only", file=shown, field=field)
        break
    return path


def check_out_file(path, field: str, suffixes: tuple | None = None) -> Path:
    """Refuse an output file that cannot be written (see `check_out_dir`), is
    a folder, or does not end in one of `suffixes` (e.g. (".png",))."""
    path = checked_path(path, "output file", field)
    if suffixes and path.suffix.lower() not in suffixes:
        raise WorkbookError(f"expected a file name ending in {' or '.join(suffixes)}, got {excerpt(path.name)}",
                            file=path, field=field)
    if path.is_dir():
        raise WorkbookError("expected a file name, got a folder", file=path, field=field)
    check_out_dir(path.parent, field, _shown=path)
    return path


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call `write(tmp_path)` on a temporary file beside `path`, then rename it
    over `path`. Nothing half-written is left behind if `write` fails; a
    folder that cannot be written is a WorkbookError naming the file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem[:40]}.", suffix=path.suffix)
    except OSError as exc:
        raise WorkbookError(f"cannot write ({exc.strerror or exc})", file=path) from None
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private; give them the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise WorkbookError(f"cannot write ({exc.strerror or exc})", file=path) from None
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
