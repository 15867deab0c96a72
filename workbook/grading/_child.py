"""The child process that runs one submitted notebook (in its sandbox): its kernel defines the learner's functions and answers the grading process's calls.

The child executes the notebook in a fresh Jupyter kernel (nbclient) with a
time limit per cell: a first cell of ours that watches for network use,
then the setup cell's imports and the solution cells (`cells="exercises"`)
or every cell but the graders (`cells="all"`), then one cell per exercise
that calls the learner's function on the inputs in `exchange/GRADE_ID.in`
and writes its answers to `exchange/GRADE_ID.out` (`_answer.answer`). It
judges nothing: it reports on its stdout, as one JSON line, whether each
answer cell ran (else why not), its seconds, and the kernel's fate.
"""
from __future__ import annotations

import ast
import signal
import subprocess
import time
from pathlib import Path

from ..exercises import EXERCISES

TIMEOUT_NAME = "CellTimeoutError"
WATCH = "import workbook.grading._answer as _wb_answer\n_wb_answer.watch_network()"


def _nbgrader(cell) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {}) or {}


def _source(cell) -> str:
    s = cell.get("source", "")
    return "".join(s) if isinstance(s, list) else str(s)


def solution_cells(nb, exercise) -> list:
    """Indices of the cells holding `exercise`'s solution: by nbgrader's
    grade_id, else any code cell defining the function."""
    cells = nb["cells"]
    by_id = [i for i, c in enumerate(cells) if c.get("cell_type") == "code"
             and _nbgrader(c).get("grade_id") == exercise.grade_id]
    if by_id:
        return by_id
    return [i for i, c in enumerate(cells) if c.get("cell_type") == "code" and f"def {exercise.function}(" in _source(c)]


def exercises_of(nb, name: str = "") -> list:
    """The registered exercises a notebook holds (its solution cells), or
    whose notebook's name is in the file name `name`."""
    return [e for e in EXERCISES if solution_cells(nb, e) or e.notebook in name]


def imports_only(source: str) -> str:
    """The top-level import statements of a setup cell (IPython magics and
    shell lines dropped); the whole cell if it does not parse."""
    lines = [line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))]
    text = "\n".join(lines)
    try:
        tree = ast.parse(text)
    except SyntaxError:
        return source
    return "\n".join(ast.get_source_segment(text, node) for node in tree.body
                     if isinstance(node, (ast.Import, ast.ImportFrom)))


def _error_of(cell):
    for out in cell.get("outputs", []):
        if out.get("output_type") == "error":
            return out.get("ename", "Error"), str(out.get("evalue", ""))
    return None


def hint(exercise, error, solution_error, cell_timeout: float) -> str:
    """The hint for an answer cell that raised `error` (name, text)."""
    ename, evalue = error
    if ename in (TIMEOUT_NAME, "KeyboardInterrupt"):     # only a time-out interrupts the kernel
        return f"timed out after {cell_timeout:g} s (an endless loop?)"
    if ename == "NameError" and exercise.function in evalue:
        why = f" (its cell raised {solution_error[0]}: {solution_error[1]})" if solution_error else ""
        return f"{exercise.function} is not defined{why}"
    return f"the answer cell failed: {ename}: {evalue}"


def _death(client) -> str:
    """Why the kernel died, from its exit status where it can be seen."""
    try:
        code = client.km.provisioner.process.wait(timeout=5)
    except Exception:                   # no process to ask: say only that it died
        return "the kernel died"
    return "cpu limit" if code == -signal.SIGXCPU else "the kernel died"


def _plan(nb, exercises, cells: str) -> list:
    """The indices of the cells to run before the answer cells."""
    solution_at = sorted({i for e in exercises for i in solution_cells(nb, e)})
    graders = {i for i, c in enumerate(nb.cells) if _nbgrader(c).get("grade")}
    code = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    if cells == "all":
        return [i for i in code if i not in graders]
    if code and code[0] not in solution_at:
        nb.cells[code[0]].source = imports_only(nb.cells[code[0]].source)
        return [code[0]] + solution_at
    return solution_at


def run_child(path: Path, cell_timeout: float, cells: str) -> dict:
    """Execute the notebook and its answer cells. Returns {"status": ...,
    "rows": [{"grade_id", "ran", "hint", "seconds"}]}."""
    import nbformat  # optional (the dev extra, with Jupyter): only to grade notebooks
    from nbclient import NotebookClient  # as above
    from nbclient.exceptions import DeadKernelError  # as above

    try:
        nb = nbformat.read(path, as_version=4)
    except Exception as exc:            # any unreadable file is reported, not raised
        return {"status": f"unreadable notebook: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}",
                "rows": []}
    exercises = exercises_of(nb, path.name)
    if not exercises:
        return {"status": "no exercise found", "rows": []}
    run = _plan(nb, exercises, cells)
    setup = run[0] if cells != "all" and run and run[0] not in {i for e in exercises for i in solution_cells(nb, e)} \
        else None
    watch = len(nb.cells)
    nb.cells.append(nbformat.v4.new_code_cell(WATCH))
    start = len(nb.cells)
    for e in exercises:
        nb.cells.append(nbformat.v4.new_code_cell(
            f"_wb_answer.answer({e.function}, 'exchange/{e.grade_id}')"))
    # The per-cell limit is the exercises' own: the setup cell (its imports load Open3D, scikit-learn and
    # PyBullet, slower on a loaded machine) has none; the notebook's total limit still bounds it.
    untimed = nb.cells[setup] if setup is not None else None
    client = NotebookClient(nb, timeout=cell_timeout, interrupt_on_timeout=True, allow_errors=True,
                            timeout_func=lambda cell: None if cell is untimed else cell_timeout,
                            kernel_name="python3", resources={"metadata": {"path": str(path.parent)}},
                            error_on_timeout={"ename": TIMEOUT_NAME,
                                              "evalue": f"timed out after {cell_timeout:g} s (an endless loop?)",
                                              "traceback": []})
    status, setup_error, seconds, errors = "graded", None, {}, {}
    try:
        with client.setup_kernel(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL):
            try:
                client.execute_cell(nb.cells[watch], watch)
                for i in run:
                    client.execute_cell(nb.cells[i], i)
                    errors[i] = _error_of(nb.cells[i])
                    if i == setup and errors[i]:
                        setup_error = errors[i]
                        break
                if setup_error is None:
                    for j, e in enumerate(exercises):
                        t0 = time.perf_counter()
                        client.execute_cell(nb.cells[start + j], start + j)
                        seconds[e.grade_id] = time.perf_counter() - t0     # reported, never used to grade
            except DeadKernelError:
                status = _death(client)
    except Exception as exc:            # the kernel would not start, or nbclient failed: report it
        status = f"could not run: {type(exc).__name__}: {exc}"
    rows = []
    for j, e in enumerate(exercises):
        sol_errors = [errors.get(i) for i in solution_cells(nb, e) if errors.get(i)]
        if setup_error:
            ran, why = False, f"the setup cell failed: {setup_error[0]}: {setup_error[1]}"
        elif e.grade_id not in seconds:
            ran, why = False, f"not graded: {status}"
        else:
            error = _error_of(nb.cells[start + j])
            ran = error is None
            why = "" if ran else hint(e, error, sol_errors[0] if sol_errors else None, cell_timeout)
        rows.append({"grade_id": e.grade_id, "ran": ran, "hint": why, "seconds": round(seconds.get(e.grade_id, 0.0), 2)})
    if setup_error:
        status = f"setup cell failed: {setup_error[0]}"
    return {"status": status, "rows": rows}
