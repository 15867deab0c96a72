"""Grading a class: every exercise of every submitted notebook, each notebook
in its own process, kernel and scratch folder.

`grade_notebooks(folder)` copies each `*.ipynb` of `folder` into a scratch
folder of its own and runs a child process there (`python -m
workbook.grading child NOTEBOOK`, working directory and TMPDIR the scratch
folder), which executes the notebook in a fresh Jupyter kernel (nbclient)
with a time limit per cell, then calls each exercise's grader (from
`workbook.exercises`, not the notebook's own grader cell, which a learner may
have changed) on the learner's function. The child reports on its stdout
(the kernel's output goes elsewhere); the parent kills the child and every
process under it (the kernel included) once the notebook's total time limit
is up. A notebook that hangs, crashes, kills its kernel or deletes files is
reported in its rows; the others' results do not depend on it.

By default the child runs the setup cell's import statements and the
exercises' solution cells only (`cells="exercises"`): the exercises are
functions of their arguments, and the rest of a notebook (renders, physics,
training) takes minutes and does not change a grade. `cells="all"` runs the
whole notebook first, as submitted (slower; for a function that uses a
notebook's variables). The kernel runs in quick mode (WORKBOOK_QUICK=1)
unless `quick=False`.

This isolates notebooks from each other's results and working files; it is
not a security sandbox (a notebook runs with the grader's user rights and can
reach absolute paths). Run untrusted submissions in a container.

`solve_notebook` and `python -m workbook.grading solve OUT_DIR` put the
reference solutions (workbook.exercises.solutions) into the stubs' cells:
the solved copies an instructor checks the graders with.
"""
from __future__ import annotations

import argparse
import ast
import csv
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..base import WorkbookError
from ..exercises import EXERCISES

COLUMNS = ("notebook", "exercise", "grade_id", "points", "passed", "score", "hint", "seconds", "status")
TIMEOUT_NAME = "CellTimeoutError"


def _nbgrader(cell) -> dict:
    return cell.get("metadata", {}).get("nbgrader", {}) or {}


def _source(cell) -> str:
    s = cell.get("source", "")
    return "".join(s) if isinstance(s, list) else str(s)


def _solution_cells(nb, exercise) -> list:
    """Indices of the cells holding `exercise`'s solution: by nbgrader's
    grade_id, else any code cell defining the function."""
    cells = nb["cells"]
    by_id = [i for i, c in enumerate(cells) if c.get("cell_type") == "code" and _nbgrader(c).get("grade_id") == exercise.grade_id]
    if by_id:
        return by_id
    return [i for i, c in enumerate(cells) if c.get("cell_type") == "code" and f"def {exercise.function}(" in _source(c)]


def exercises_of(nb, name: str = "") -> list:
    """The registered exercises a notebook holds (its solution cells), or
    whose notebook's name is in the file name `name`."""
    return [e for e in EXERCISES if _solution_cells(nb, e) or e.notebook in name]


def solve_notebook(nb):
    """`nb` (an nbformat notebook) with each exercise's solution cell replaced
    by the reference solution's source. Returns the same object."""
    from ..exercises.solutions import solution_source  # instructors only: a hand-out copy has no solutions
    for e in exercises_of(nb):
        for i in _solution_cells(nb, e):
            nb.cells[i].source = solution_source(e.function).rstrip("\n")
    return nb


def _imports_only(source: str) -> str:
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


def _hint(exercise, error, solution_error, cell_timeout: float) -> str:
    ename, evalue = error
    if ename in (TIMEOUT_NAME, "KeyboardInterrupt"):     # only a time-out interrupts the kernel
        return f"timed out after {cell_timeout:g} s (an endless loop?)"
    if ename == "ExerciseFailed":
        return evalue
    if ename == "NotImplementedError":
        return "not done: the stub still raises NotImplementedError"
    if ename == "NameError" and exercise.function in evalue:
        why = f" (its cell raised {solution_error[0]}: {solution_error[1]})" if solution_error else ""
        return f"{exercise.function} is not defined{why}"
    return f"your function raised {ename}: {evalue}"


def run_child(path: Path, cell_timeout: float, cells: str) -> dict:
    """Run in the scratch folder: execute the notebook and grade it. Returns
    {"status": ..., "rows": [...]} (rows without the notebook's name)."""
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
    solution_at = {e.grade_id: _solution_cells(nb, e) for e in exercises}
    graders = {i for i, c in enumerate(nb.cells) if _nbgrader(c).get("grade")}
    code = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    if cells == "all":
        run = [i for i in code if i not in graders]
    else:
        sol = sorted({i for ids in solution_at.values() for i in ids})
        run = ([code[0]] if code and code[0] not in sol else []) + sol
        if code and code[0] not in sol:
            nb.cells[code[0]].source = _imports_only(nb.cells[code[0]].source)
    start = len(nb.cells)
    for e in exercises:
        k = EXERCISES.index(e)
        nb.cells.append(nbformat.v4.new_code_cell(
            f"from workbook.exercises import EXERCISES as _EXERCISES\n_EXERCISES[{k}].grade({e.function})"))
    client = NotebookClient(nb, timeout=cell_timeout, interrupt_on_timeout=True, allow_errors=True,
                            kernel_name="python3", resources={"metadata": {"path": str(path.parent)}},
                            error_on_timeout={"ename": TIMEOUT_NAME,
                                              "evalue": f"timed out after {cell_timeout:g} s (an endless loop?)",
                                              "traceback": []})
    status, setup_error, seconds = "graded", None, {}
    errors = {}
    try:
        with client.setup_kernel(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL):
            for i in run:
                client.execute_cell(nb.cells[i], i)
                errors[i] = _error_of(nb.cells[i])
                if i == (code[0] if code else None) and errors[i] and cells != "all":
                    setup_error = errors[i]
                    break
            if setup_error is None:
                for j, e in enumerate(exercises):
                    t0 = time.perf_counter()
                    client.execute_cell(nb.cells[start + j], start + j)
                    seconds[e.grade_id] = time.perf_counter() - t0     # reported, never used to grade
    except DeadKernelError:
        status = "the kernel died"
    except Exception as exc:            # the kernel would not start, or nbclient failed: report it
        status = f"could not run: {type(exc).__name__}: {exc}"
    rows = []
    for j, e in enumerate(exercises):
        cell = nb.cells[start + j]
        sol_errors = [errors.get(i) for i in solution_at[e.grade_id] if errors.get(i)]
        if setup_error:
            passed, hint = False, f"the setup cell failed: {setup_error[0]}: {setup_error[1]}"
        elif e.grade_id not in seconds:
            passed, hint = False, f"not graded: {status}"
        else:
            error = _error_of(cell)
            passed = error is None
            hint = "" if passed else _hint(e, error, sol_errors[0] if sol_errors else None, cell_timeout)
        rows.append({"exercise": e.function, "grade_id": e.grade_id, "points": e.points, "passed": passed,
                     "score": e.points if passed else 0, "hint": hint,
                     "seconds": round(seconds.get(e.grade_id, 0.0), 2)})
    if setup_error:
        status = f"setup cell failed: {setup_error[0]}"
    return {"status": status, "rows": rows}


def _kill_tree(pid: int) -> None:
    """Kill a process and everything under it (the kernel runs in its own session)."""
    import psutil  # optional (comes with Jupyter): only to stop a kernel's processes
    try:
        parent = psutil.Process(pid)
        procs = parent.children(recursive=True) + [parent]
    except psutil.NoSuchProcess:
        return
    for p in procs:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(procs, timeout=10)


def _expected_rows(path: Path) -> list:
    """The exercises a notebook should have, from its file (for a notebook
    the child could not report on)."""
    try:
        import nbformat  # optional (the dev extra): only to grade notebooks
        nb = nbformat.read(path, as_version=4)
    except Exception:
        nb = {"cells": []}
    return [{"exercise": e.function, "grade_id": e.grade_id, "points": e.points} for e in exercises_of(nb, path.name)]


def grade_one(path: Path, scratch_root: Path, *, cell_timeout: float, notebook_timeout: float, quick: bool,
              cells: str) -> list:
    """Grade one notebook in its own scratch folder; returns its rows."""
    scratch = Path(tempfile.mkdtemp(prefix="nb-", dir=scratch_root))
    work = scratch / "work"
    (work / "tmp").mkdir(parents=True)
    copy = work / path.name             # its own name: it may say which notebook it is
    shutil.copyfile(path, copy)
    env = dict(os.environ, TMPDIR=str(work / "tmp"), MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    env.pop("WORKBOOK_QUICK", None)
    if quick:
        env["WORKBOOK_QUICK"] = "1"
    package_root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([package_root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    cmd = [sys.executable, "-m", "workbook.grading", "child", copy.name, "--cell-timeout", str(cell_timeout),
           "--cells", cells]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=notebook_timeout)
        report = None
        for line in reversed(out.decode(errors="replace").splitlines()):
            try:
                report = json.loads(line)
                break
            except ValueError:
                continue
        if report is None or not isinstance(report, dict):
            last = (err.decode(errors="replace").strip().splitlines() or [""])[-1]
            report = {"status": f"crashed (exit status {proc.returncode}): {last}", "rows": []}
    except subprocess.TimeoutExpired:
        _kill_tree(proc.pid)
        proc.communicate()
        report = {"status": f"stopped after the notebook's time limit of {notebook_timeout:g} s", "rows": []}
    finally:
        if proc.poll() is None:
            _kill_tree(proc.pid)
        shutil.rmtree(scratch, ignore_errors=True)
    seconds = time.perf_counter() - t0
    rows = report.get("rows") or [dict(r, passed=False, score=0, hint=f"not graded: {report['status']}", seconds=0.0)
                                  for r in _expected_rows(path)]
    if not rows:
        rows = [{"exercise": "", "grade_id": "", "points": 0, "passed": False, "score": 0,
                 "hint": report["status"], "seconds": round(seconds, 2)}]
    return [{"notebook": path.name, **{k: r.get(k) for k in COLUMNS if k not in ("notebook", "status")},
             "status": report["status"]} for r in rows]


def grade_notebooks(folder, *, cell_timeout: float = 60.0, notebook_timeout: float = 600.0, quick: bool = True,
                    cells: str = "exercises", jobs: int = 1, progress=None) -> list:
    """Rows (dicts with COLUMNS), one per notebook and exercise, for every
    `*.ipynb` in `folder` (sorted by name). Times in seconds."""
    folder = Path(folder)
    if not folder.is_dir():
        raise WorkbookError("expected a folder of notebooks", file=str(folder))
    paths = sorted(p for p in folder.glob("*.ipynb") if p.is_file())
    if not paths:
        raise WorkbookError("no notebooks (*.ipynb) in this folder", file=str(folder))
    if not cell_timeout > 0 or not notebook_timeout > 0:
        raise WorkbookError(f"expected positive time limits, got {cell_timeout} and {notebook_timeout}",
                            field="--cell-timeout")
    if cells not in ("exercises", "all"):
        raise WorkbookError(f"expected exercises or all, got {cells!r}", field="--cells")
    if jobs < 1:
        raise WorkbookError(f"expected at least 1 job, got {jobs}", field="--jobs")
    root = Path(tempfile.mkdtemp(prefix="workbook-grading-"))
    try:
        def one(path):
            rows = grade_one(path, root, cell_timeout=cell_timeout, notebook_timeout=notebook_timeout,
                             quick=quick, cells=cells)
            if progress:
                progress(path.name, rows)
            return rows
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(one, paths))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return [row for rows in results for row in rows]


def rows_to_csv(rows) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: r[k] for k in COLUMNS})
    return buffer.getvalue()


def solve_folder(out_dir, notebooks=None) -> list:
    """Write solved copies of `notebooks` (default: the committed ones) into
    `out_dir`; returns the paths written."""
    import nbformat  # optional (the dev extra): only to grade notebooks
    notebooks = notebooks or sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for src in notebooks:
        nb = solve_notebook(nbformat.read(src, as_version=4))
        dst = out_dir / Path(src).name
        nbformat.write(nb, dst)
        written.append(dst)
    return written
