"""The old module paths (before the subpackages) still work for one release:
each imports the module at its new path and warns once, naming where to import
from now; a notebook saved against the old paths runs and grades."""
import json
import subprocess
import sys
from pathlib import Path

import nbformat
from workbook._moved import MOVED, public_path
from workbook.grading import grade_notebooks, solve_notebook

ROOT = Path(__file__).resolve().parents[1]
OLD_NOTEBOOK = Path(__file__).resolve().parent / "data" / "old_paths" / "03_ransac.ipynb"   # as saved at 0.1.0


def _fresh(code: str) -> str:
    done = subprocess.run([sys.executable, "-W", "always::FutureWarning", "-c", code], capture_output=True,
                          text=True, cwd=ROOT, check=True)
    return done.stdout, done.stderr


def test_every_old_path_is_the_new_module_and_warns_with_the_new_path():
    code = ("import importlib, json, warnings\n"
            "from workbook._moved import MOVED\n"
            "out = {}\n"
            "for old, new in MOVED.items():\n"
            "    with warnings.catch_warnings(record=True) as caught:\n"
            "        warnings.simplefilter('always')\n"
            "        same = importlib.import_module(old) is importlib.import_module(new)\n"
            "    out[old] = [same, [str(w.message) for w in caught if w.category is FutureWarning]]\n"
            "print(json.dumps(out))")
    found = json.loads(_fresh(code)[0].strip().splitlines()[-1])
    assert set(found) == set(MOVED)
    for old, (same, messages) in found.items():
        assert same, old
        assert len(messages) == 1 and public_path(MOVED[old]) in messages[0] and old in messages[0], (old, messages)


def test_a_name_from_an_old_path_is_the_subpackage_s_own():
    out, err = _fresh("from workbook.camera import Camera as old\nfrom workbook.sim import Camera\nprint(old is Camera)")
    assert out.strip() == "True"
    assert "workbook.camera has moved: import from workbook.sim instead" in err


def test_the_new_paths_alone_warn_nothing():
    out, err = _fresh("import workbook.sim, workbook.perception, workbook.learning\nfrom workbook.sim import Camera")
    assert "FutureWarning" not in err


def test_a_notebook_saved_against_the_old_paths_runs_its_setup_and_warns_with_the_new_paths():
    nb = nbformat.read(OLD_NOTEBOOK, as_version=4)
    setup = next(c.source for c in nb.cells if c.cell_type == "code")
    assert "from workbook.segmentation import" in setup          # the test is about the old paths
    code = "\n".join(line for line in setup.splitlines() if line.startswith(("from ", "import ")))
    out, err = _fresh(code + "\nprint('imported')")
    assert out.strip() == "imported"
    for old, new in (("workbook.segmentation", "workbook.perception"), ("workbook.camera", "workbook.sim"),
                     ("workbook.plots", "workbook.view")):
        assert f"{old} has moved: import from {new} instead" in err


def test_a_notebook_saved_against_the_old_paths_grades_full_marks_when_solved(tmp_path):
    folder = tmp_path / "class"
    folder.mkdir()
    solved = solve_notebook(nbformat.read(OLD_NOTEBOOK, as_version=4))
    nbformat.write(solved, folder / "alice_03_ransac.ipynb")
    rows = grade_notebooks(folder, cell_timeout=60, notebook_timeout=300)
    assert [(r["grade_id"], r["score"], r["points"]) for r in rows] == [("ex03_fit_plane", 3, 3)], rows
