"""Whether a model card's library versions let its model load here as it was trained.

A card records the versions of the libraries it was trained under
(training.library_versions). Three of them decide how the stored model comes
back: scikit-learn rebuilds the estimators from their stored attributes,
skops reads its own archive format, NumPy the arrays in it. `check_versions`
compares the card's with the running ones: the same major.minor loads (a
patch release apart, with a warning); another major or minor version is
refused with the line that says how to retrain, unless KNOWN_COMPATIBLE
says why that difference does not change a loaded model (then a warning).
"""
from __future__ import annotations

import re
import warnings

import numpy as np
import skops
import sklearn

from ..base import WorkbookError, WorkbookWarning, excerpt

# The libraries compared, and the versions running here.
RUNNING = {"scikit-learn": sklearn.__version__, "numpy": np.__version__, "skops": skops.__version__}

# Differences of minor version (same major) known not to change a loaded model, and why.
# scikit-learn: none; its documentation supports loading a model only under the version that saved it.
# skops: none; in its 0.x series a minor release may change the archive's format.
KNOWN_COMPATIBLE = {
    "numpy": "the model's arrays are stored as .npy files, which every NumPy of one major version reads alike, "
             "and the estimators are rebuilt by the running scikit-learn",
}

_VERSION = re.compile(r"(\d{1,6})\.(\d{1,6})(?:\.(\d{1,6}))?")


def _parts(text: str) -> tuple | None:
    """(major, minor, patch) of a version string like '1.9.1' or '2.4.0rc1' (patch 0 if absent); None if it is not one."""
    m = _VERSION.match(text)
    return (int(m[1]), int(m[2]), int(m[3] or 0)) if m else None


def check_versions(card: dict, cpath, model_path) -> None:
    """Refuse (WorkbookError naming the card and `versions.LIBRARY`) a card
    that does not record RUNNING's libraries, or whose model was trained
    under another major or minor version of one, unless KNOWN_COMPATIBLE
    holds that difference; warn (WorkbookWarning) when it loads anyway
    under another version."""
    retrain = f"retrain it here (`python -m workbook capture`, then `python -m workbook train --out {model_path}`)"
    versions = card.get("versions")
    if not isinstance(versions, dict):
        raise WorkbookError(f"missing: the card does not say which library versions trained the model; {retrain}",
                            file=cpath, field="versions")
    for library, running in RUNNING.items():
        trained = versions.get(library)
        was = _parts(trained) if isinstance(trained, str) else None
        if was is None:
            raise WorkbookError(f"expected the version the model was trained under, got {excerpt(trained)}; {retrain}",
                                file=cpath, field=f"versions.{library}")
        now = _parts(running)
        if was == now or now is None:
            continue
        said = f"the model was trained under {library} {'.'.join(map(str, was))} and this is {running}"
        if was[:2] == now[:2]:
            warnings.warn(WorkbookWarning(f"{cpath}: {said} (another patch release; loaded)"), stacklevel=4)
        elif was[0] == now[0] and library in KNOWN_COMPATIBLE:
            warnings.warn(WorkbookWarning(f"{cpath}: {said}; loaded, as {KNOWN_COMPATIBLE[library]}"), stacklevel=4)
        else:
            raise WorkbookError(f"{said}: a model may not load under another major or minor version as it was "
                                f"trained; {retrain}", file=cpath, field=f"versions.{library}")
