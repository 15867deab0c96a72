"""One error type for everything a user can get wrong.

Every message names the file (when there is one), the field or value, and
what was expected, on one line, so the CLI can print it and exit non-zero.
"""
from __future__ import annotations


class WorkbookError(ValueError):
    """Bad input: a file, a field or a parameter that is not what was expected."""

    def __init__(self, message: str, *, file: str | None = None,
                 field: str | None = None, line: int | None = None):
        self.file = str(file) if file is not None else None
        self.field = field
        self.line = line
        where = ""
        if self.file:
            where = self.file + (f":{line}" if line else "")
        if field:
            where = f"{where}: {field}" if where else field
        super().__init__(f"{where}: {message}" if where else message)
