"""The same seed gives the same run on a busy machine: no search in the
robot's decisions is stopped by the wall clock.

World 1 is run twice through the command line: once as it is, once pinned
to one core that a busy process shares, so that the run gets about half of
that core. The reports (timing and file paths aside) and the requests files
must be identical. (Clutter pick-and-place's like test, scenes in another order under
another hash seed on a busy core, is in tests/test_clutter.py, beside the close slice it
compares with.)"""
import json
import os
import subprocess
import sys

import pytest
from conftest import digest

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs os.sched_setaffinity (Linux)")

TIMING = {"seconds"}                                   # wall-clock fields: they may differ
PATHS = {"report", "snapshot", "requests_file"}        # where the files went: the out folders differ


def _without(value, keys):
    if isinstance(value, dict):
        return {k: _without(v, keys) for k, v in value.items() if k not in keys}
    if isinstance(value, list):
        return [_without(v, keys) for v in value]
    return value


def _run(out, core=None):
    """`run --world 1 --json` into `out`, pinned to `core` if given; returns the parsed report."""
    pin = None if core is None else (lambda: os.sched_setaffinity(0, {core}))
    proc = subprocess.run([sys.executable, "-m", "workbook", "run", "--world", "1", "--json", "--out", str(out)],
                          capture_output=True, text=True, preexec_fn=pin, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_world_1_runs_the_same_on_a_core_shared_with_a_busy_process(tmp_path):
    idle = _run(tmp_path / "idle")
    core = min(os.sched_getaffinity(0))
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                            preexec_fn=lambda: os.sched_setaffinity(0, {core}))
    try:
        loaded = _run(tmp_path / "busy", core=core)
        assert busy.poll() is None                     # the busy process was there all along
    finally:
        busy.kill()
        busy.wait()
    assert idle["total"]["placed_correctly"] == idle["total"]["requested"] == 3
    assert _without(loaded, TIMING | PATHS) == _without(idle, TIMING | PATHS)
    assert digest(tmp_path / "busy" / "output_1.yaml") == digest(tmp_path / "idle" / "output_1.yaml")
