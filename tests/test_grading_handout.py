"""The learners' copy (`python -m workbook.grading release`): without
solutions.py every command of the workbook, the graders and every notebook's
grader cells still work."""
import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from workbook.exercises import EXERCISES
from workbook.exercises.solutions import solution_source
from workbook.grading._grade import _imports_only

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


@pytest.fixture(scope="module")
def handout(tmp_path_factory):
    out = tmp_path_factory.mktemp("handout") / "copy"
    proc = subprocess.run([sys.executable, "-m", "workbook.grading", "release", str(out)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out


def _env(root):
    return dict(os.environ, PYTHONPATH=str(root), WORKBOOK_QUICK="1", MPLBACKEND="Agg")


def test_release_leaves_out_the_solutions_and_says_so(handout):
    assert not (handout / "workbook/exercises/solutions.py").exists()
    assert (handout / "workbook/exercises/_plane.py").is_file() and (handout / "models/default.skops").is_file()
    note = (handout / "LEFT_OUT.txt").read_text()
    assert "workbook/exercises/solutions.py" in note
    for path in sorted((handout / "notebooks").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        for e in EXERCISES:
            if e.notebook == path.stem:
                cell, = [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == e.grade_id]
                assert "raise NotImplementedError" in cell.source
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")


def test_release_turns_an_answered_notebook_back_into_a_stub(tmp_path):
    from workbook.grading import solve_notebook, strip_solutions
    nb = solve_notebook(nbformat.read(NOTEBOOKS / "03_ransac.ipynb", as_version=4))
    marked = nbformat.v4.new_code_cell("x = 1\n### BEGIN SOLUTION\ny = secret()\n### END SOLUTION\nz = 2")
    nb.cells.append(marked)
    assert strip_solutions(nb) == ["a marked solution", "my_fit_plane"]
    cell, = [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade_id") == "ex03_fit_plane"]
    assert cell.source.startswith("def my_fit_plane(points, distance, iterations, seed):")
    assert "raise NotImplementedError" in cell.source and "rng" not in cell.source
    assert marked.source == "x = 1\nraise NotImplementedError()\nz = 2"


def test_release_refuses_an_existing_folder_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "workbook.grading", "release", str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and str(tmp_path) in proc.stderr


def test_every_command_works_without_solutions(handout, tmp_path):
    """The main job's commands (make demo runs `run`), in the hand-out copy."""
    def cli(*args):
        proc = subprocess.run([sys.executable, "-m", "workbook", *args, "--json"], cwd=handout, env=_env(handout),
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, (args, proc.stderr[-2000:])
        return json.loads(proc.stdout)
    assert cli("perceive", "--world", "1")["clusters"]
    recognised = cli("recognize", "--world", "1")
    graded = cli("grade", recognised["file"], "--world", "1")
    assert graded["rows"]
    run = cli("run", "--world", "1", "--out", str(tmp_path / "out"))
    assert run["total"]["requested"] == 3


def test_every_notebooks_grader_cells_run_without_solutions(handout):
    """One kernel in the hand-out copy runs each notebook's setup imports, an
    answer (the reference solution's text, typed in as a learner would) or
    the stub, and the notebook's own grader cell."""
    from nbclient import NotebookClient
    cells = []
    for path in sorted((handout / "notebooks").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        setup = next(c for c in nb.cells if c.cell_type == "code")
        cells.append(nbformat.v4.new_code_cell(_imports_only(setup.source)))
        for e in EXERCISES:
            if e.notebook == path.stem:
                by_id = {c.metadata.get("nbgrader", {}).get("grade_id"): c for c in nb.cells}
                cells += [by_id[e.grade_id], by_id[e.grader_id]]                  # the stub: fails
                cells += [nbformat.v4.new_code_cell(solution_source(e.function)), by_id[e.grader_id]]
    probe = nbformat.v4.new_code_cell("import importlib.util\n"
                                      "print(importlib.util.find_spec('workbook.exercises.solutions'))")
    fresh = [nbformat.v4.new_code_cell(c.source, metadata=nbformat.from_dict(c.metadata)) for c in cells]
    nb = nbformat.v4.new_notebook(cells=fresh + [probe])
    env = _env(handout)
    client = NotebookClient(nb, timeout=300, allow_errors=True, kernel_name="python3",
                            resources={"metadata": {"path": str(handout / "notebooks")}})
    old = dict(os.environ)
    os.environ.update(env)
    try:
        client.execute()
    finally:
        os.environ.clear()
        os.environ.update(old)
    text = lambda c: "".join(o.get("text", "") + o.get("ename", "") + str(o.get("evalue", "")) for o in c.outputs)
    graders = [c for c in nb.cells if c.metadata.get("nbgrader", {}).get("grade")]
    assert len(graders) == 2 * len(EXERCISES)
    for stub, solved in zip(graders[::2], graders[1::2]):
        assert "NotImplementedError" in text(stub), text(stub)
        assert "all checks passed" in text(solved), text(solved)
    assert text(nb.cells[-1]).strip() == "None"
