"""The benchmark scripts run, and each checks inside that ours and the baseline
give the same answer (clusters, histograms, labels). Their timings are not
tested: speed is shown by running them (make bench), not by tests."""
import json
from pathlib import Path

import pytest
from conftest import load_bench

BENCH = Path(__file__).resolve().parent.parent / "bench"


def run_bench(name, capsys):
    assert load_bench(name).main(["--repeats", "1", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name", ["features", "perception", "recognition", "viewer"])
def test_the_benchmark_runs_and_compares_like_with_like(name, capsys):
    out = run_bench(name, capsys)
    if name == "features":
        assert out["clusters"] == 8
    elif name == "perception":
        assert [r["ours"]["clusters"] for r in out["results"].values()] == [3, 5, 8]
        assert [r["baseline"]["clusters"] for r in out["results"].values()] == [3, 5, 8]
    elif name == "recognition":
        assert [r["objects"] for r in out["results"].values()] == [3, 5, 8]
    else:
        assert out["voxels"] == 4000 and {"ours_ms", "baseline_ms", "ratio"} <= set(out)


def test_the_collision_benchmark_compares_like_with_like(capsys):
    """bench/run.py times our collision check against one body per voxel only
    where both give the same answer on every configuration, and fails if not."""
    bench = load_bench("run")
    assert bench.main(["--skip-job", "--checks", "12", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["collision_check"]
    assert out["agree"] == out["checks"] == 12
    real = bench.baseline_check
    bench.baseline_check = lambda *args: not real(*args)   # a baseline that answers the opposite
    assert bench.main(["--skip-job", "--checks", "12", "--json"]) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and "disagree on 12 of 12" in captured.err


def package_copy(root: Path, module: str, old: str, new: str) -> Path:
    """A folder holding this checkout's package as `workbook_main` (the benchmarks' --against),
    with `old` replaced by `new` in its `module` (a path inside the package) unless old == new."""
    import shutil
    repo = BENCH.parent
    shutil.copytree(repo / "workbook", root / "workbook_main", ignore=shutil.ignore_patterns("__pycache__"))
    for kind in ("data", "models"):
        (root / kind).symlink_to(repo / kind)
    path = root / "workbook_main" / module
    assert old in path.read_text()
    path.write_text(path.read_text().replace(old, new))
    return root


@pytest.mark.parametrize("noise", ["0.015", "0.02"], ids=["same code", "other colour noise"])
def test_the_camera_benchmark_against_another_checkout_fails_unless_frames_and_points_agree(tmp_path, noise):
    import os
    import subprocess
    import sys
    base = package_copy(tmp_path, "sim/_camera.py", "colour_sigma: float = 0.015", f"colour_sigma: float = {noise}")
    run = subprocess.run([sys.executable, str(BENCH / "camera.py"), "--repeats", "2", "--against", str(base),
                          "--json"], capture_output=True, text=True, cwd=BENCH.parent,
                         env={**os.environ, "PYTHONPATH": str(BENCH.parent)})
    out = json.loads(run.stdout)["against"]
    assert out["cloud_theirs_over_ours"] > 0 and out["render_theirs_over_ours"] > 0
    assert (run.returncode, out["same"]) == ((0, True) if noise == "0.015" else (1, False))


def test_the_training_benchmark_without_a_capture_says_so_in_one_line(tmp_path, capsys):
    """bench/train.py trains on a capture bench/capture.py made; where there is none it says so in one
    line naming the folder (exit 2), not with a traceback."""
    assert load_bench("train").main(["--data", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(tmp_path / "none") in err and "capture.json" in err
