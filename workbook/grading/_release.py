"""The learners' copy of the workbook: the checkout without the reference solutions, and a note of what was left out.

`release(out_dir)` copies every file git tracks in the checkout except
`workbook/exercises/solutions.py`; in the notebooks, each exercise's solution
cell that holds an answer (anything but a stub raising NotImplementedError)
becomes a stub again, code between nbgrader's `### BEGIN SOLUTION` and
`### END SOLUTION` markers is replaced by `raise NotImplementedError()`, and
outputs are cleared. `LEFT_OUT.txt` in `out_dir` lists what was left out.
"""
from __future__ import annotations

import ast
import re
import shutil
import subprocess
from pathlib import Path

from ..base import WorkbookError
from ..exercises import EXERCISES
from ._child import solution_cells

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = "workbook/exercises/solutions.py"
_MARKED = re.compile(r"^([ \t]*)### BEGIN SOLUTION.*?^[ \t]*### END SOLUTION[^\n]*$", re.M | re.S)


def _tracked(root: Path) -> list:
    try:
        out = subprocess.run(["git", "-C", str(root), "ls-files", "-z"], capture_output=True, check=True,
                             timeout=60).stdout.decode()
    except (OSError, subprocess.SubprocessError):
        raise WorkbookError("release copies a git checkout of the workbook: run it from one",
                            file=str(root)) from None
    return sorted(p for p in out.split("\0") if p)


def stub_source(source: str, function: str) -> str:
    """A stub for `function` keeping the cell's imports and the function's
    signature: the body raises NotImplementedError."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        tree = None
    keep, signature = [], f"def {function}(*args):"
    for node in tree.body if tree else []:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            keep.append(ast.get_source_segment(source, node))
        elif isinstance(node, ast.FunctionDef) and node.name == function:
            signature = f"def {function}({ast.unparse(node.args)}):"
    head = "\n".join(keep) + "\n\n\n" if keep else ""
    return f'{head}{signature}\n    # Your code here.\n    raise NotImplementedError("write {function} here")'


def strip_solutions(nb) -> list:
    """Turn `nb`'s answered solution cells back into stubs (in place) and
    clear outputs; returns the functions whose answers were taken out."""
    taken = []
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
            if "### BEGIN SOLUTION" in cell.source:
                cell.source = _MARKED.sub(lambda m: m.group(1) + "raise NotImplementedError()", cell.source)
                taken.append("a marked solution")
    for e in EXERCISES:
        for i in solution_cells(nb, e):
            if "raise NotImplementedError" not in nb.cells[i].source:
                nb.cells[i].source = stub_source(nb.cells[i].source, e.function)
                taken.append(e.function)
    return taken


def release(out_dir, root: Path = ROOT) -> list:
    """Write the learners' copy of the checkout at `root` into `out_dir`
    (which must not exist yet); returns the lines of LEFT_OUT.txt."""
    import nbformat  # optional (the dev extra): only to hand out notebooks
    out = Path(out_dir)
    if out.exists():
        raise WorkbookError("expected a folder that does not exist yet", file=str(out))
    left_out = [f"{SOLUTIONS}: the reference solutions (python -m workbook.grading solve needs it)"]
    for rel in _tracked(root):
        src, dst = root / rel, out / rel
        if rel == SOLUTIONS or not src.is_file():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        if rel.endswith(".ipynb"):
            nb = nbformat.read(src, as_version=4)
            taken = strip_solutions(nb)
            nbformat.write(nb, dst)
            left_out += [f"{rel}: the answer to {t} (a stub instead)" for t in taken]
        else:
            shutil.copyfile(src, dst)
            shutil.copymode(src, dst)
    note = ["What this hand-out copy leaves out:"] + [f"- {line}" for line in left_out]
    (out / "LEFT_OUT.txt").write_text("\n".join(note) + "\n")
    return note
