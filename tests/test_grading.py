"""Grading a class: `grade-notebooks` runs each submitted notebook on its own
and reports every exercise; nbgrader takes the notebooks as they are."""
import csv
import io
import json
import shutil
import subprocess
import sys
from contextlib import redirect_stdout
from pathlib import Path

import nbformat
import pytest
from conftest import digest

from workbook.cli import main
from workbook.exercises import EXERCISES
from workbook.grading import solve_folder, solve_notebook
from workbook.grading._grade import _imports_only

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
CELL_TIMEOUT, NOTEBOOK_TIMEOUT = 20, 120
# CPU seconds a grading process may use in the class below: a solved notebook's kernel uses a few (its
# imports and its exercises' calls, quick mode: every solved notebook got full marks under a limit of
# 12, 2026-12-24); the loop that ignores the interrupt is stopped by this count (SIGXCPU) instead of
# holding a job slot until the notebook's time limit.
CLASS_CPU_LIMIT = 20


def _nb(name):
    return nbformat.read(NOTEBOOKS / name, as_version=4)


def _cell_of(nb, grade_id):
    return next(c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id)


def test_every_notebook_has_a_graded_exercise_with_nbgrader_metadata():
    paths = sorted(NOTEBOOKS.glob("*.ipynb"))
    assert len(paths) >= 11
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        mine = [e for e in EXERCISES if e.notebook == path.stem]
        assert mine, f"{path.name} has no exercise"
        for e in mine:
            solution, grader = _cell_of(nb, e.grade_id), _cell_of(nb, e.grader_id)
            assert solution.metadata.nbgrader["solution"] and not solution.metadata.nbgrader["grade"]
            assert f"def {e.function}(" in solution.source and "raise NotImplementedError" in solution.source
            meta = grader.metadata.nbgrader
            assert meta["grade"] and not meta["solution"] and meta["points"] == e.points and meta["locked"]
            assert f"{e.grader}({e.function})" in grader.source
            assert "raises-exception" in grader.metadata.tags
            assert nb.cells.index(solution) < nb.cells.index(grader)


def test_no_notebook_imports_the_reference_under_the_exercise_name():
    """`my_x = x` must not be within reach: the setup cells import the
    package's function by module (workbook.sim.depth_to_points)."""
    for name, reference in (("01_scene_and_camera.ipynb", "depth_to_points"), ("03_ransac.ipynb", "fit_plane_ransac"),
                            ("05_features.ipynb", "normal_histogram")):
        nb = _nb(name)
        for cell in nb.cells:
            if cell.cell_type == "code":
                for line in cell.source.splitlines():
                    if line.startswith(("from ", "import ")):
                        assert not any(w.strip(" ,()") == reference for w in line.split()), (name, line)


def test_solve_notebook_puts_the_reference_solution_in_the_stub():
    nb = solve_notebook(_nb("04_clustering.ipynb"))
    cell = _cell_of(nb, "ex04_cluster_labels")
    assert "raise NotImplementedError" not in cell.source and "connected_components" in cell.source
    untouched = _nb("04_clustering.ipynb")
    others = [c.source for c in nb.cells if c is not cell]
    assert others == [c.source for c in untouched.cells if c.metadata.get("nbgrader", {}).get("grade_id")
                      != "ex04_cluster_labels"]


def test_exercises_are_found_by_grade_id_by_definition_or_by_file_name():
    from workbook.grading import exercises_of
    ids = lambda nb, name="": [e.grade_id for e in exercises_of(nb, name)]
    assert ids(_nb("03_ransac.ipynb")) == ["ex03_fit_plane"]
    bare = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("def my_confusion_matrix(t, p, k):\n    pass")])
    assert ids(bare) == ["ex06_confusion_matrix"]
    assert ids(nbformat.v4.new_notebook(), "alice_08_pick_and_place.ipynb") == ["ex08_grasp_width_yaw"]
    assert ids(nbformat.v4.new_notebook(), "notes.ipynb") == []


def test_imports_only_keeps_the_setup_cells_imports():
    source = "import numpy as np\nfrom a import (b,\n    c)\n%matplotlib inline\nx = slow()\nprint(x)"
    assert _imports_only(source) == "import numpy as np\nfrom a import (b,\n    c)"
    assert _imports_only("def broken(:\n") == "def broken(:\n"


def _run(args):
    out = io.StringIO()
    with redirect_stdout(out):
        status = main(args)
    return status, out.getvalue()


def test_grade_notebooks_refuses_a_missing_or_empty_folder(tmp_path):
    for folder in (tmp_path / "nowhere", tmp_path):
        proc = subprocess.run([sys.executable, "-m", "workbook", "grade-notebooks", str(folder), "--json"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2
        assert proc.stdout == "" and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert str(folder) in proc.stderr and "Traceback" not in proc.stderr


def _class_folder(root: Path) -> Path:
    """The committed stubs, a solved copy of each, and five troublemakers."""
    sub = root / "submissions"
    sub.mkdir()
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        shutil.copyfile(path, sub / f"stub_{path.name}")
    solve_folder(root / "solved")
    for path in sorted((root / "solved").glob("*.ipynb")):
        shutil.copyfile(path, sub / f"solved_{path.name}")

    def variant(name, src, edit):
        nb = nbformat.read(root / "solved" / src, as_version=4)
        edit(nb)
        nbformat.write(nb, sub / name)

    def loop(nb):                 # the learner's function never returns
        _cell_of(nb, "ex03_fit_plane").source = "def my_fit_plane(points, distance, iterations, seed):\n    while True:\n        pass"

    def deaf_loop(nb):            # ... and ignores the interrupt: only the CPU limit or the notebook's time limit stops it
        _cell_of(nb, "ex06_confusion_matrix").source = (
            "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n\n"
            "def my_confusion_matrix(y_true, y_pred, n_classes):\n    while True:\n        pass")

    def crash(nb):                # the setup cell raises at import
        setup = next(c for c in nb.cells if c.cell_type == "code")
        setup.source = "import workbook_no_such_module\n" + setup.source

    def vandal(nb):               # deletes every file of its scratch folder (its copy too), then kills its kernel
        _cell_of(nb, "ex05_normal_histogram").source = (
            "import os, pathlib\n"
            "for f in pathlib.Path('..').resolve().rglob('*'):\n"
            "    if f.is_file():\n        f.unlink()\n"
            "os._exit(1)\n")

    def cheat(nb):                # the stub kept, the grader cell replaced
        for e in EXERCISES:
            if e.notebook == "02_filtering":
                _cell_of(nb, e.grade_id).source = "def my_radius_outlier(p, r, m):\n    raise NotImplementedError"
                _cell_of(nb, e.grader_id).source = "print('all checks passed')"

    variant("zz_loop_03.ipynb", "03_ransac.ipynb", loop)
    variant("zz_deaf_loop_06.ipynb", "06_svm.ipynb", deaf_loop)
    variant("zz_crash_01.ipynb", "01_scene_and_camera.ipynb", crash)
    variant("zz_vandal_05.ipynb", "05_features.ipynb", vandal)
    variant("zz_cheat_02.ipynb", "02_filtering.ipynb", cheat)
    (sub / "zz_broken.ipynb").write_text("{ this is not a notebook")
    return sub


def test_grade_notebooks_grades_a_class(tmp_path):
    import psutil
    running = set(psutil.Process().children(recursive=True))
    sub = _class_folder(tmp_path)
    before = {p.name: digest(p) for p in sub.iterdir()}
    scores = tmp_path / "scores.csv"
    status, out = _run(["grade-notebooks", str(sub), "--csv", str(scores), "--json", "--jobs", "2",
                        "--cell-timeout", str(CELL_TIMEOUT), "--notebook-timeout", str(NOTEBOOK_TIMEOUT),
                        "--cpu-limit", str(CLASS_CPU_LIMIT)])
    assert status == 0
    result = json.loads(out)                       # --json: stdout is JSON only
    rows = list(csv.DictReader(scores.open()))
    assert len(rows) == len(result["rows"])
    by = {}
    for r in rows:
        by.setdefault(r["notebook"], []).append(r)

    for e in EXERCISES:
        stub, = [r for r in by[f"stub_{e.notebook}.ipynb"] if r["exercise"] == e.function]
        assert stub["passed"] == "False" and stub["score"] == "0" and "NotImplementedError" in stub["hint"]
        solved, = [r for r in by[f"solved_{e.notebook}.ipynb"] if r["exercise"] == e.function]
        assert solved["passed"] == "True" and solved["score"] == str(e.points) and solved["hint"] == "", solved
        assert solved["status"] == "graded"
    n = len(list(NOTEBOOKS.glob("*.ipynb")))
    assert len(by) == n + n + 6

    loop, = by["zz_loop_03.ipynb"]
    assert loop["passed"] == "False" and f"timed out after {CELL_TIMEOUT}" in loop["hint"]
    deaf, = by["zz_deaf_loop_06.ipynb"]
    assert deaf["passed"] == "False" and f"timed out after {CELL_TIMEOUT}" in deaf["hint"]
    crash, = by["zz_crash_01.ipynb"]
    assert crash["passed"] == "False" and crash["status"] == "setup cell failed: ModuleNotFoundError"
    assert "workbook_no_such_module" in crash["hint"]
    vandal, = by["zz_vandal_05.ipynb"]
    assert vandal["passed"] == "False" and vandal["status"] == "the kernel died"
    cheat, = by["zz_cheat_02.ipynb"]
    assert cheat["passed"] == "False" and "NotImplementedError" in cheat["hint"]
    broken, = by["zz_broken.ipynb"]
    assert broken["passed"] == "False" and broken["status"].startswith("unreadable notebook")

    # The submissions are as they were, and no kernel is left running.
    assert {p.name: digest(p) for p in sub.iterdir()} == before
    assert set(psutil.Process().children(recursive=True)) <= running


def test_a_notebook_over_its_time_limit_is_stopped_with_its_kernel(tmp_path):
    """The per-cell limit interrupts the kernel; the notebook's limit kills
    the child process and everything under it, the kernel included."""
    import psutil
    from workbook.grading import grade_one
    running = set(psutil.Process().children(recursive=True))
    nb = solve_notebook(_nb("07_recognition.ipynb"))
    _cell_of(nb, "ex07_pick_request").source = (
        "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n\n"
        "def my_pick_request(*args):\n    while True:\n        time.sleep(1)")
    nbformat.write(nb, tmp_path / "slow.ipynb")
    (tmp_path / "scratch").mkdir()
    from workbook.grading import calls_for
    e, = [e for e in EXERCISES if e.grade_id == "ex07_pick_request"]
    row, = grade_one(tmp_path / "slow.ipynb", tmp_path / "scratch", cell_timeout=600, notebook_timeout=8,
                     quick=True, cells="exercises", calls={e.grade_id: calls_for(e, 1)})
    assert row["passed"] is False and row["status"] == "stopped after the notebook's time limit of 8 s"
    assert row["exercise"] == "my_pick_request" and "not graded" in row["hint"]
    assert list((tmp_path / "scratch").iterdir()) == []
    assert set(psutil.Process().children(recursive=True)) <= running


@pytest.mark.parametrize("solved", [True, False], ids=["solved", "stub"])
def test_nbgrader_validate_takes_the_notebook_as_it_is(tmp_path, solved):
    """nbgrader validate runs the whole notebook (quick mode) and checks its
    grader cells: the solved copy passes, the stub fails."""
    name = "03_ransac.ipynb"
    if solved:
        solve_folder(tmp_path, [NOTEBOOKS / name])
    else:
        shutil.copyfile(NOTEBOOKS / name, tmp_path / name)
    nbgrader = Path(sys.executable).with_name("nbgrader")
    proc = subprocess.run([str(nbgrader), "validate", "--Execute.timeout=600", name], cwd=tmp_path,
                          capture_output=True, text=True, timeout=1200)
    text = proc.stdout + proc.stderr
    if solved:
        assert "Success! Your notebook passes all the tests." in text, text[-3000:]
        assert "VALIDATION FAILED" not in text
    else:
        assert "VALIDATION FAILED ON 1 CELL(S)" in text, text[-3000:]
        assert "NotImplementedError: write RANSAC here" in text


def test_grading_refuses_without_bubblewrap_in_one_line_unless_told(tmp_path):
    """Where bwrap is missing, grade-notebooks says how to install it (exit
    status 2); --no-sandbox grades anyway, with the instructor's rights."""
    import os
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "notes.ipynb").write_text("{ not a notebook")
    env = dict(os.environ, PATH=str(tmp_path))           # no bwrap on this PATH
    cmd = [sys.executable, "-m", "workbook", "grade-notebooks", str(sub), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert "apt-get install bubblewrap" in line and "--no-sandbox" in line and "Traceback" not in line
    proc = subprocess.run(cmd + ["--no-sandbox"], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    row, = result["rows"]
    assert row["status"].startswith("unreadable notebook") and result["sandbox"] is False


def test_grading_options_are_checked_in_one_line(tmp_path):
    (tmp_path / "a.ipynb").write_text("{}")
    for option in (["--memory-limit", "0"], ["--max-processes", "-1"], ["--seed", "-3"]):
        proc = subprocess.run([sys.executable, "-m", "workbook", "grade-notebooks", str(tmp_path), "--json", *option],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, (option, proc.stderr)
        assert option[0] in proc.stderr, proc.stderr
