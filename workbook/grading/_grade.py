"""Grading a class: every exercise of every submitted notebook, each notebook
in its own sandbox, process, kernel and scratch folder, judged in this process.

`grade_notebooks(folder)` draws a secret seed, records for each exercise the
calls its grader makes on inputs drawn from that seed (`_judge.calls_for`),
and for each `*.ipynb` of `folder` (symlinks and other non-files refused)
writes those calls into a fresh scratch folder with a copy of the notebook,
then runs a child process there (`python -m workbook.grading child`) inside
bubblewrap (`_sandbox`; `sandbox=False` runs it without) with resource
limits. The child's kernel defines the learner's functions and writes their
answers back as plain data; this process judges them with the package's
graders (`_judge.judge`). The parent kills the child and everything under
it once the notebook's total time limit is up. A notebook that hangs,
crashes, kills its kernel, hits a limit or tampers with its files is
reported in its rows; the others' results do not depend on it.

By default the child runs the setup cell's import statements and the
exercises' solution cells only (`cells="exercises"`); `cells="all"` runs
the whole notebook first, as submitted. The kernel runs in quick mode
(WORKBOOK_QUICK=1) unless `quick=False`.

`solve_notebook` and `python -m workbook.grading solve OUT_DIR` put the
reference solutions (workbook.exercises.solutions) into the stubs' cells:
the solved copies an instructor checks the graders with.
"""
from __future__ import annotations

import csv
import io
import json
import os
import queue
import secrets
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..base import WorkbookError
from ..exercises import EXERCISES, solution_source
from ._child import TIMEOUT_NAME, exercises_of, imports_only as _imports_only, solution_cells as _solution_cells
from ._exchange import ExchangeError, load, save
from ._judge import calls_for, judge
from ._sandbox import Limits, bwrap_path, sandbox_command, uid_block

COLUMNS = ("notebook", "exercise", "grade_id", "points", "passed", "score", "hint", "seconds", "status")
MAX_NOTEBOOK_BYTES = 50 * 2 ** 20
__all__ = ["COLUMNS", "TIMEOUT_NAME", "exercises_of", "grade_notebooks", "grade_one", "rows_to_csv",
           "solve_folder", "solve_notebook", "_imports_only"]


def solve_notebook(nb):
    """`nb` (an nbformat notebook) with each exercise's solution cell replaced
    by the reference solution's source. Returns the same object."""
    for e in exercises_of(nb):
        for i in _solution_cells(nb, e):
            nb.cells[i].source = solution_source(e.function).rstrip("\n")
    return nb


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


def _read_submission(path: Path):
    """(notebook or None, status): the submission read once, here, as a
    regular file of at most MAX_NOTEBOOK_BYTES (a symlink is refused)."""
    import nbformat  # optional (the dev extra): only to grade notebooks
    info = os.lstat(path)
    if stat.S_ISLNK(info.st_mode):
        return None, "refused: the notebook is a symbolic link", b""
    if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_NOTEBOOK_BYTES:
        return None, f"refused: not a regular file of at most {MAX_NOTEBOOK_BYTES} bytes", b""
    data = path.read_bytes()
    try:
        return nbformat.reads(data.decode("utf-8"), as_version=4), "", data
    except Exception as exc:            # any unreadable file is reported, not raised
        text = str(exc).splitlines()[0] if str(exc) else ""
        return None, f"unreadable notebook: {type(exc).__name__}: {text}"[:300], data


def _child_report(out: bytes, err: bytes, returncode) -> dict:
    """The child's last JSON line, checked field by field (the kernel runs
    beside the child and may have written to its stdout)."""
    for line in reversed(out.decode(errors="replace").splitlines()):
        try:
            report = json.loads(line)
        except ValueError:
            continue
        if isinstance(report, dict) and isinstance(report.get("status"), str) and isinstance(report.get("rows"), list):
            rows = {}
            for r in report["rows"]:
                if isinstance(r, dict) and isinstance(r.get("grade_id"), str):
                    seconds = r.get("seconds")
                    rows[r["grade_id"]] = {"ran": r.get("ran") is True, "hint": str(r.get("hint", ""))[:1000],
                                           "seconds": float(seconds) if isinstance(seconds, (int, float)) else 0.0}
            return {"status": report["status"][:300], "rows": rows}
        break
    last = (err.decode(errors="replace").strip().splitlines() or [""])[-1]
    return {"status": f"crashed (exit status {returncode}): {last}"[:300], "rows": {}}


def _answers(work: Path, grade_id: str):
    """The kernel's answers for one exercise, or None (a link, a missing or damaged file)."""
    stem = work / "exchange" / f"{grade_id}.out"
    inside = os.path.realpath(work) + os.sep
    for f in (work / "exchange", Path(f"{stem}.json"), Path(f"{stem}.npz")):
        if f.is_symlink() or not os.path.realpath(f).startswith(inside):
            return None
    try:
        return load(stem)
    except ExchangeError:
        return None


def _static_verdict(nb, e, exercises, cells: str, calls):
    """The verdict from the notebook's text alone, when its cells reach for the package's answer or the
    grading machinery (None otherwise): given whatever the kernel did."""
    own = _solution_cells(nb, e)
    others = sorted({i for x in exercises for i in _solution_cells(nb, x)} - set(own))
    verdict = judge(e, calls[e.grade_id][0], {"results": [], "reference": []}, [nb.cells[i].source for i in own],
                    [nb.cells[i].source for i in others], _setup_as_run(nb, exercises, cells))
    return verdict if verdict.mistake == "package_reference" else None


def _setup_as_run(nb, exercises, cells: str) -> str:
    """The part of the setup cell the child runs besides the solution cells ("" with cells="all")."""
    code = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    if cells == "all" or not code or any(code[0] in _solution_cells(nb, e) for e in exercises):
        return ""
    return _imports_only(nb.cells[code[0]].source)


def _status(status: str, verdict_hint: str, answers) -> str:
    if isinstance(answers, dict) and (answers.get("network") or answers.get("network_before")):
        return "tried the network"
    if "MemoryError" in verdict_hint:
        return "out of memory"
    return status


def _run_child(cmd, work: Path, env: dict, notebook_timeout: float, uid) -> dict:
    proc = subprocess.Popen(cmd, cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=notebook_timeout)
        return _child_report(out, err, proc.returncode)
    except subprocess.TimeoutExpired:
        _kill_tree(proc.pid)
        proc.communicate()
        return {"status": f"stopped after the notebook's time limit of {notebook_timeout:g} s", "rows": {}}
    finally:
        if proc.poll() is None:
            _kill_tree(proc.pid)


def grade_one(path: Path, scratch_root: Path, *, cell_timeout: float, notebook_timeout: float, quick: bool,
              cells: str, calls: dict, sandbox: bool = True, limits: Limits = Limits(), uid=None,
              hidden=()) -> list:
    """Grade one notebook in its own scratch folder; returns its rows.
    `calls` maps each exercise's grade_id to (secret, calls) from calls_for."""
    t0 = time.perf_counter()
    nb, refused, data = _read_submission(path)
    exercises = exercises_of(nb, path.name) if nb is not None else exercises_of({"cells": []}, path.name)
    report = {"status": refused or "no exercise found", "rows": {}}
    scratch = Path(tempfile.mkdtemp(prefix="nb-", dir=scratch_root))
    work, rows = scratch / "work", []
    try:
        if nb is not None and exercises:
            (work / "tmp").mkdir(parents=True)
            (work / "exchange").mkdir()
            (work / path.name).write_bytes(data)      # its own name: it may say which notebook it is
            for e in exercises:
                save(work / "exchange" / f"{e.grade_id}.in", calls[e.grade_id][1])
            if uid is not None:
                for f in [scratch, work, *work.rglob("*")]:
                    os.chown(f, uid, uid)
            env = dict(os.environ, TMPDIR=str(work / "tmp"), MPLBACKEND="Agg", PYTHONUNBUFFERED="1", HOME=str(work),
                       JUPYTER_RUNTIME_DIR=str(work / "tmp"), IPYTHONDIR=str(work / "tmp" / "ipython"))
            env.pop("WORKBOOK_QUICK", None)
            if quick:
                env["WORKBOOK_QUICK"] = "1"
            package_root = str(Path(__file__).resolve().parents[2])
            env["PYTHONPATH"] = os.pathsep.join([package_root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
            cmd = [sys.executable, "-m", "workbook.grading", "child", path.name, "--cell-timeout", str(cell_timeout),
                   "--cells", cells, "--memory-limit", str(limits.memory), "--cpu-limit", str(limits.cpu),
                   "--max-processes", str(limits.processes), "--max-file-size", str(limits.file_size)]
            if uid is not None:
                cmd += ["--uid", str(uid)]
            if sandbox:
                cmd = sandbox_command(scratch, hidden, uid) + cmd
            report = _run_child(cmd, work, env, notebook_timeout, uid)
        for e in exercises:
            child = report["rows"].get(e.grade_id)
            answers, status = None, report["status"]
            static = _static_verdict(nb, e, exercises, cells, calls) if nb is not None else None
            if static is not None:
                passed, hint = False, static.hint
            elif child is None:
                passed, hint = False, f"not graded: {report['status']}"
            elif not child["ran"]:
                passed, hint = False, child["hint"]
            else:
                answers = _answers(work, e.grade_id)
                verdict = judge(e, calls[e.grade_id][0], answers)
                passed, hint = verdict.passed, verdict.hint
            status = _status(status, hint, answers)
            if status == "tried the network":
                passed, hint = False, hint or "the notebook tried to reach the network while graded"
            rows.append({"exercise": e.function, "grade_id": e.grade_id, "points": e.points, "passed": passed,
                         "score": e.points if passed else 0, "hint": hint,
                         "seconds": round(child["seconds"] if child else 0.0, 2), "status": status})
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if not rows:
        rows = [{"exercise": "", "grade_id": "", "points": 0, "passed": False, "score": 0,
                 "hint": report["status"], "seconds": round(time.perf_counter() - t0, 2), "status": report["status"]}]
    return [{"notebook": path.name, **{k: r.get(k) for k in COLUMNS if k != "notebook"}} for r in rows]


def grade_notebooks(folder, *, cell_timeout: float = 60.0, notebook_timeout: float = 600.0, quick: bool = True,
                    cells: str = "exercises", jobs: int = 1, progress=None, sandbox: bool = True,
                    limits: Limits = Limits(), seed=None) -> list:
    """Rows (dicts with COLUMNS), one per notebook and exercise, for every
    `*.ipynb` in `folder` (sorted by name). Times in seconds. The test
    inputs are drawn from `seed` (default: a fresh secret one)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise WorkbookError("expected a folder of notebooks", file=str(folder))
    paths = sorted(p for p in folder.glob("*.ipynb") if p.is_file() or p.is_symlink())
    if not paths:
        raise WorkbookError("no notebooks (*.ipynb) in this folder", file=str(folder))
    if not cell_timeout > 0 or not notebook_timeout > 0:
        raise WorkbookError(f"expected positive time limits, got {cell_timeout} and {notebook_timeout}",
                            field="--cell-timeout")
    if cells not in ("exercises", "all"):
        raise WorkbookError(f"expected exercises or all, got {cells!r}", field="--cells")
    if jobs < 1:
        raise WorkbookError(f"expected at least 1 job, got {jobs}", field="--jobs")
    if sandbox:
        bwrap_path()
    seed = secrets.randbits(63) if seed is None else int(seed)
    calls = {e.grade_id: calls_for(e, seed) for e in EXERCISES}
    uids = queue.Queue()
    block = uid_block(os.getpid())
    for slot in range(jobs):
        uids.put(block[min(slot, len(block) - 1)] if sandbox and os.geteuid() == 0 else None)
    root = Path(tempfile.mkdtemp(prefix="workbook-grading-"))
    os.chmod(root, 0o711)
    try:
        def one(path):
            uid = uids.get()
            try:
                rows = grade_one(path, root, cell_timeout=cell_timeout, notebook_timeout=notebook_timeout,
                                 quick=quick, cells=cells, calls=calls, sandbox=sandbox, limits=limits, uid=uid,
                                 hidden=[str(folder.resolve())])
            finally:
                uids.put(uid)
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
