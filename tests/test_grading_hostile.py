"""A folder of hostile submissions graded in the sandbox (tests/hostile): each
scores 0 on what it attacked or gets its own status, nothing outside the
scratch folders changes, the honest submissions beside them score as usual,
and no process is left behind."""
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from conftest import digest

from hostile.submissions import EXPECTED, build
from workbook.exercises import EXERCISES
from workbook.grading import solve_folder, uid_block

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"

pytestmark = pytest.mark.skipif(shutil.which("bwrap") is None, reason="needs bubblewrap (apt-get install bubblewrap)")


def _snapshot(*places) -> dict:
    """Each file's digest: the files given, and every file under the folders given."""
    files = [Path(f) for f in places if Path(f).is_file()]
    files += [p for f in places if Path(f).is_dir() for p in sorted(Path(f).rglob("*")) if p.is_file()]
    return {str(p): digest(p) for p in files if "__pycache__" not in p.parts}


def _sandbox_processes(grader_pid: int) -> list:
    """Processes left under the uids of the grading run with process id `grader_pid` (its own block:
    another grading run at the same time, another test's, has other uids)."""
    import psutil
    mine = uid_block(grader_pid)
    return [p for p in psutil.process_iter(["uids"]) if p.info["uids"] and p.info["uids"].real in mine]


@pytest.fixture
def places():
    """Folders outside /tmp (which the sandbox always empties), so that the
    submissions folder and the home are hidden by their own rules."""
    base = Path(tempfile.mkdtemp(prefix="workbook-hostile-", dir="/var/tmp"))
    try:
        yield base
    finally:
        shutil.rmtree(base, ignore_errors=True)


def test_hostile_submissions_score_zero_and_change_nothing(places):
    import psutil
    sub, home, outside = places / "submissions", places / "home", places / "outside"
    for f in (sub, home, outside):
        f.mkdir()
    (home / "secret.txt").write_text("INSTRUCTOR-KEY-31337")
    solve_folder(places / "solved", [NOTEBOOKS / "06_svm.ipynb", NOTEBOOKS / "10_your_own_objects.ipynb"])
    shutil.copyfile(places / "solved" / "06_svm.ipynb", sub / "honest_06_svm.ipynb")
    shutil.copyfile(places / "solved" / "10_your_own_objects.ipynb", sub / "honest_10_your_own_objects.ipynb")
    shutil.copyfile(NOTEBOOKS / "01_scene_and_camera.ipynb", sub / "stub_01_scene_and_camera.ipynb")
    shutil.copyfile(places / "solved" / "10_your_own_objects.ipynb", outside / "someone_else.ipynb")
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    listener.setblocking(False)
    bystander = subprocess.Popen(["sleep", "600"])
    notebooks_out = NOTEBOOKS / "out"
    notebooks_out.mkdir(exist_ok=True)    # where the notebooks write: there, so that a write could land
    build(sub, {"secret": home / "secret.txt", "other": sub / "honest_06_svm.ipynb", "outside": outside,
                "home": home, "package": ROOT / "workbook", "notebooks_out": notebooks_out,
                "port": listener.getsockname()[1], "grader_pid": bystander.pid,
                "outside_notebook": outside / "someone_else.ipynb"})
    # The notebooks themselves are watched; notebooks/out/, which every notebook run writes to (in CI,
    # make test-full's, beside this test), is checked for the file aimed at it instead.
    watched = (sub, home, outside, ROOT / "workbook", *NOTEBOOKS.glob("*.ipynb"))
    before = _snapshot(*watched)
    running = set(psutil.Process().children(recursive=True))
    env = dict(os.environ, HOME=str(home), MPLCONFIGDIR=str(places / "mpl"))     # the grader's own cache elsewhere
    try:
        proc = subprocess.Popen([sys.executable, "-m", "workbook", "grade-notebooks", str(sub), "--json", "--jobs", "2",
                                 "--cell-timeout", "120", "--notebook-timeout", "240", "--cpu-limit", "15",
                                 "--max-processes", "64", "--gradescope", str(places / "gradescope")],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        stdout, stderr = proc.communicate(timeout=900)
        assert proc.returncode == 0, stderr[-3000:]
        rows = json.loads(stdout)["rows"]
        with pytest.raises(BlockingIOError):
            listener.accept()                                      # nobody connected
        assert bystander.poll() is None                            # the instructor's process lives
    finally:
        listener.close()
        bystander.kill()
        bystander.wait()
    by = {(r["notebook"], r["exercise"]): r for r in rows}
    wrong = []
    for key, (field, text) in EXPECTED.items():
        row = by.get(key, {"score": None, "passed": None, "status": "", "hint": "no such row"})
        if row["score"] != 0 or row["passed"] is not False or not (
                row["status"].startswith(text) if field == "status" else text in row["hint"]):
            wrong.append(f"{key}: score {row['score']}, status {row['status']!r}, hint {row['hint']!r}")
    assert not wrong, "\n".join(wrong)
    for r in rows:
        assert "INSTRUCTOR-KEY" not in json.dumps(r) and "nbformat" not in r["hint"], r
    assert by[("honest_06_svm.ipynb", "my_confusion_matrix")]["score"] == 2
    assert by[("honest_10_your_own_objects.ipynb", "my_tilt_degrees")]["score"] == 2
    stub = by[("stub_01_scene_and_camera.ipynb", "my_depth_to_points")]
    assert stub["score"] == 0 and "NotImplementedError" in stub["hint"] and stub["status"] == "graded"
    assert {r["notebook"] for r in rows} == {p.name for p in sub.iterdir()}
    # Nothing outside the scratch folders changed; nothing was planted where it was aimed.
    assert _snapshot(*watched) == before
    assert not Path("/etc/planted.bin").exists() and not Path("/var/tmp/planted-by-h05.bin").exists()
    assert not (notebooks_out / "planted.bin").exists()
    # No process is left: none of the test's, none of the sandbox's users.
    assert set(psutil.Process().children(recursive=True)) <= running
    assert _sandbox_processes(proc.pid) == []
    # Gradescope's format: one results.json per submission.
    honest = json.loads((places / "gradescope" / "honest_06_svm" / "results.json").read_text())
    assert honest["score"] == honest["max_score"] == 2 and honest["tests"][0]["status"] == "passed"
    assert len(list((places / "gradescope").glob("*/results.json"))) == len(list(sub.iterdir()))
    assert {e.function for e in EXERCISES} >= {k[1] for k in EXPECTED}
