"""The same seed gives the same run on a busy machine: no search in the
robot's decisions is stopped by the wall clock.

World 1 is run twice through the command line: once as it is, once pinned
to one core that a busy process shares, so that the run gets about half of
that core. The reports (timing and file paths aside) and the requests files
must be identical."""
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


# Clutter pick-and-place, scene by scene in one process: what a worker carries from one scene to the next
# (module caches, PyBullet's per-process file caches, the order of string sets under another hash seed)
# must not reach the records, nor must the machine's load. Issue 28: a 50-scene spread run once differed
# from two later runs in 8 scenes.
SCENES = """
import json, sys
from workbook.jobs import clutter_pick_scene
print(json.dumps({i: clutter_pick_scene(i, 0, family="close") for i in map(int, sys.argv[1:])}, default=str))
"""


def _scenes_in_one_process(order, hash_seed: int, core=None) -> dict:
    """close clutter scenes `order` picked one after another in one fresh process (with PYTHONHASHSEED
    `hash_seed`, pinned to `core` if given): scene -> its records (failures as their text)."""
    pin = None if core is None else (lambda: os.sched_setaffinity(0, {core}))
    proc = subprocess.run([sys.executable, "-c", SCENES, *map(str, order)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONHASHSEED": str(hash_seed)}, preexec_fn=pin, timeout=1200)
    assert proc.returncode == 0, proc.stderr
    return {int(k): v for k, v in json.loads(proc.stdout.splitlines()[-1]).items()}


def test_clutter_picks_are_the_same_after_another_scene_under_another_hash_seed_and_on_a_busy_core():
    """Close scenes 0 and 1: in the order 0, 1 on an idle machine, and 1, 0 (each scene once first in its
    process, once after the other) under another hash seed, pinned to one core that a busy process
    shares: the same records."""
    forward = _scenes_in_one_process([0, 1], hash_seed=1)
    core = min(os.sched_getaffinity(0))
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"],
                            preexec_fn=lambda: os.sched_setaffinity(0, {core}))
    try:
        backward = _scenes_in_one_process([1, 0], hash_seed=2, core=core)
        assert busy.poll() is None                     # the busy process was there all along
    finally:
        busy.kill()
        busy.wait()
    assert set(forward) == {0, 1} and all(forward.values())
    for scene in (0, 1):
        assert backward[scene] == forward[scene], scene
