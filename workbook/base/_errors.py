"""One error type for everything a user can get wrong.

Every message names the file (when there is one), the line, the field or
value, and what was expected, on one line, so the CLI can print it and exit
with status 2: ``<file>:<line>: <field>: <problem>``. A bad value is quoted
only as a short excerpt (`excerpt`), whatever its size.
"""
from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import re
import sys

EXCERPT = 60          # characters of a bad value quoted in a message
MESSAGE_LIMIT = 600   # characters of a whole message, as a last guard

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def one_line(text: str) -> str:
    """`text` with every line break and control character escaped (a newline
    becomes the two characters backslash n), so it prints as one line."""
    return _CONTROL.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), str(text))


def excerpt(value, limit: int = EXCERPT) -> str:
    """repr(value), cut to about `limit` characters ("... (N characters)" says
    how long it was). Containers are described, not printed, when their repr
    would be long; repr is never called on a huge container."""
    if isinstance(value, (list, tuple, dict, set)) and len(value) > limit:
        return f"a {type(value).__name__} of {len(value)} entries"
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"a whole number of about {int(value.bit_length() * 0.30103)} digits"
    if isinstance(value, str) and len(value) > 4 * limit:
        value = value[:limit] + "..."   # repr of a long string would copy all of it first
    try:
        text = repr(value)
    except Exception:  # a repr that fails or recurses: say what it is instead
        return f"a {type(value).__name__}"
    text = one_line(text)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class WorkbookError(ValueError):
    """Bad input: a file, a field or a parameter that is not what was expected."""

    def __init__(self, message: str, *, file: str | None = None,
                 field: str | None = None, line: int | None = None):
        self.file = one_line(file) if file is not None else None
        self.field = one_line(field) if field is not None else None
        self.line = line
        where = ""
        if self.file:
            where = self.file + (f":{line}" if line else "")
        if self.field:
            where = f"{where}: {self.field}" if where else self.field
        text = one_line(f"{where}: {message}" if where else message)
        if len(text) > MESSAGE_LIMIT:
            text = text[:MESSAGE_LIMIT] + "..."
        super().__init__(text)


class WorkbookWarning(UserWarning):
    """Something the user should know that is not an error: the CLI prints
    each one as a line `warning: ...` on stderr (and lists it in --json)."""


def quiet_import(module: str):
    """Import `module` with what it prints at the file-descriptor level while
    loading dropped (PyBullet prints a build-time banner on stderr), so that
    an error stays the only line on stderr. Returns the module."""
    if module in sys.modules:
        return sys.modules[module]
    with contextlib.suppress(Exception):
        sys.stderr.flush()
        sys.stdout.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        return importlib.import_module(module)
    finally:
        with contextlib.suppress(Exception):
            ctypes.CDLL(None).fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [devnull]:
            os.close(fd)
