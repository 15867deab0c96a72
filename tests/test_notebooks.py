"""Notebooks are committed without outputs; exercise stubs are tagged so nbval runs through."""
import json
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found"


CHECK = "# NBVAL_CHECK_OUTPUT"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_with_outputs_stripped(path):
    """No outputs, except the printed text of the cells nbval compares
    (`# NBVAL_CHECK_OUTPUT`), which it needs as the reference.
    `make strip` (.ci/strip_notebooks.py) does this."""
    nb = json.loads(path.read_text())
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        if CHECK in "".join(cell["source"]):
            assert cell["outputs"], f"{path.name} cell {i} is checked by nbval but has no reference output"
            assert all(o["output_type"] == "stream" for o in cell["outputs"]), \
                f"{path.name} cell {i}: a checked cell keeps printed text only"
        else:
            assert cell.get("outputs") == [], f"{path.name} cell {i} has outputs"
            assert cell.get("execution_count") is None, f"{path.name} cell {i} has an execution count"
    assert "widgets" not in nb.get("metadata", {}), f"{path.name} carries widget state"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_stubs_raise_and_their_graders_are_tagged(path):
    """An exercise stub raises NotImplementedError; the cell that grades it
    is tagged raises-exception, so nbval runs through the notebook."""
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    stubs = set()
    for cell in code:
        source = "".join(cell["source"])
        if "raise NotImplementedError" in source:
            stubs |= set(re.findall(r"^def (\w+)\(", source, flags=re.M))
    for cell in code:
        source = "".join(cell["source"])
        for stub in re.findall(r"grade_\w+\((\w+)", source):
            if stub in stubs:
                assert "raises-exception" in cell.get("metadata", {}).get("tags", []), \
                    f"{path.name}: the cell grading {stub} is not tagged raises-exception"
