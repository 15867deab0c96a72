"""The benchmark scripts run, and each checks inside that ours and the baseline
give the same answer (clusters, histograms, labels). Their timings are not
tested: speed is shown by running them (make bench), not by tests."""
import importlib.util
import json
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"


def run_bench(name, capsys):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--repeats", "1", "--json"]) == 0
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


def load_bench(name):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
