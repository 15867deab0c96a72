"""bench/recognition.py --against: another checkout's `recognize` timed beside ours in one process, only
where both give the same labels and centroids, bit for bit (the timings themselves are not tested)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CENTROIDS = "rec = Recognition(labels, confidence, seen.centroids if"


def _copy(root: Path, new: str) -> Path:
    """This checkout's package as `workbook_main` in `root`, its recognition's centroids line set to `new`."""
    shutil.copytree(REPO / "workbook", root / "workbook_main", ignore=shutil.ignore_patterns("__pycache__"))
    for kind in ("data", "models"):
        (root / kind).symlink_to(REPO / kind)
    path = root / "workbook_main" / "recognition" / "_recognise.py"
    assert CENTROIDS in path.read_text()
    path.write_text(path.read_text().replace(CENTROIDS, new))
    return root


@pytest.mark.parametrize("line", [CENTROIDS, CENTROIDS.replace("seen.centroids if", "seen.centroids + 1e-9 if")],
                         ids=["same code", "centroids a nanometre off"])
def test_against_times_both_only_where_they_agree(tmp_path, line):
    base = _copy(tmp_path, line)
    run = subprocess.run([sys.executable, str(REPO / "bench" / "recognition.py"), "--repeats", "1", "--against",
                          str(base), "--json"], capture_output=True, text=True, cwd=REPO,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    if line == CENTROIDS:
        assert run.returncode == 0, run.stderr
        out = json.loads(run.stdout)["against"]
        assert set(out) == {"world1", "world2", "world3", "three_frames"}
        assert all(r["ours_cpu_ms"] > 0 and r["theirs_cpu_ms"] > 0 for r in out.values())
    else:
        assert run.returncode != 0 and run.stdout == ""
        assert "labels or centroids differ from ours" in run.stderr
