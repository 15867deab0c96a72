"""bench/run.py --against: the main job of two checkouts side by side in one process, its timing printed
only when both place every object and write the same files and reports (here on world 1 alone, to keep
the test short; the benchmark itself runs worlds 1-3)."""
import json
import shutil
from pathlib import Path

import pytest
from conftest import load_bench

ROOT = Path(__file__).resolve().parent.parent


def load_run_bench():
    module = load_bench("run")
    module.WORLDS = (1,)
    return module


def copy_as_main(root: Path, module: str = "", old: str = "", new: str = "") -> str:
    """This checkout's package as `workbook_main` in `root` (with data/ and models/ beside it), `old`
    replaced by `new` in its `module` when given."""
    shutil.copytree(ROOT / "workbook", root / "workbook_main", ignore=shutil.ignore_patterns("__pycache__"))
    for kind in ("data", "models"):
        (root / kind).symlink_to(ROOT / kind)
    if module:
        path = root / "workbook_main" / module
        assert old in path.read_text()
        path.write_text(path.read_text().replace(old, new))
    return str(root)


def test_the_side_by_side_main_job_times_two_copies_that_agree(tmp_path, capsys):
    bench = load_run_bench()
    assert bench.main(["--against", copy_as_main(tmp_path), "--repeats", "1", "--checks", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["against"]
    assert out["ok"] and out["placed"] == ["3/3", "3/3"]
    assert out["files"] == ["output_1.yaml", "run_world1.png"]
    assert out["ours"]["cpu_s"] > 0 and out["theirs"]["cpu_s"] > 0 and out["cpu_ratio"] > 0


def test_the_side_by_side_main_job_refuses_to_time_copies_whose_files_differ(tmp_path, capsys):
    bench = load_run_bench()
    base = copy_as_main(tmp_path, "view/_snapshot.py", "width: int = 800", "width: int = 640")  # another snapshot
    assert bench.main(["--against", base, "--repeats", "1", "--checks", "4", "--json"]) == 1
    captured = capsys.readouterr()
    out = json.loads(captured.out)["against"]
    assert out["all_placed"] and out["same_reports"] and not out["same_files"] and not out["ok"]
    assert "no timing" in captured.err


def test_the_baseline_folder_must_hold_a_workbook_main_package(tmp_path):
    bench = load_run_bench()
    with pytest.raises(SystemExit, match="no workbook_main package"):
        bench.their(tmp_path, "jobs")
