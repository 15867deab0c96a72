"""Where the workbook's own files are: the built-in `data/` and `models/`.

In the repository they sit at the top level, beside the `workbook/` package.
The wheel carries them inside the package, as `workbook/data` and
`workbook/models` (see `[tool.setuptools.package-dir]` in pyproject.toml), so
an installed package finds them through `importlib.resources`; a checkout
(run from the source tree, or installed editable, where the mapping points
back at the checkout) finds them beside the package.

    resource_dir("data") / "catalogue.yaml"

A user's own files come in through the command line (`--catalogue`,
`--world`, `--model`) and never through here.
"""
from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from ._errors import WorkbookError

KINDS = ("data", "models")


def resource_dir(kind: str) -> Path:
    """The folder of the built-in `kind` ("data" or "models") as a real path
    on disk (PyBullet and skops open files by name): the installed package's
    `workbook/<kind>` if there is one, else the checkout's `<kind>/` beside
    the package. Raises LookupError if neither exists."""
    if kind not in KINDS:
        raise WorkbookError(f"expected one of {KINDS}, got {kind!r}", field="kind")
    installed = files("workbook").joinpath(kind)
    if isinstance(installed, Path) and installed.is_dir():
        return installed.resolve()
    checkout = Path(__file__).resolve().parents[2] / kind
    if checkout.is_dir():
        return checkout
    raise LookupError(f"the workbook's {kind}/ folder is neither in the installed package ({installed}) "
                      f"nor beside it ({checkout}); reinstall the package")


# The built-in catalogue and model: what a command uses when no --catalogue or
# --model is given (a worker on another machine finds them in its own install).
DEFAULT_CATALOGUE = resource_dir("data") / "catalogue.yaml"
DEFAULT_MODEL = resource_dir("models") / "default.skops"
