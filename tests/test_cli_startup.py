"""The command line answers `--help` and usage errors from its argument table
alone (workbook.cli), before the modules that run the commands load
Open3D, scikit-learn and Matplotlib; and that table and the commands agree.
(The time it saves is measured by bench/startup.py, not here.)"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from workbook.cli import build_parser, COMMANDS

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("open3d", "sklearn", "matplotlib")

PROBE = """
import json, sys
from workbook.cli import main
try:
    rc = main(sys.argv[1:])
except SystemExit as exc:
    rc = exc.code
print(json.dumps({"rc": rc, "loaded": sorted(m for m in %r if m in sys.modules)}), file=sys.__stderr__)
""" % (HEAVY,)


def probe(*argv, cwd=ROOT) -> dict:
    """Run main(argv) in a fresh interpreter; its exit status and which heavy libraries it loaded."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)
    return json.loads(done.stderr.strip().splitlines()[-1])


def subcommands() -> dict:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def test_every_parsed_command_has_a_function_and_every_function_a_parser():
    from workbook.cli._dispatch import command
    assert set(subcommands()) == set(COMMANDS)
    assert all(callable(command(name)) for name in COMMANDS)


@pytest.mark.parametrize("argv, rc", [
    (["--help"], 0),
    (["run", "--help"], 0),
    (["capture", "--help"], 0),
    (["run", "--seed", "x"], 2),                  # not a number: argparse's usage error
    (["clutter", "--scenes", "0"], 2),            # out of range: check_args
    (["nonsense"], 2),                            # no such command
], ids=lambda v: " ".join(v) if isinstance(v, list) else f"exit {v}")
def test_help_and_usage_errors_answer_without_the_heavy_libraries(argv, rc):
    got = probe(*argv)
    assert got["rc"] == rc, got
    assert got["loaded"] == [], f"{' '.join(argv)} loaded {got['loaded']}"


def test_a_command_loads_what_it_needs_and_not_the_other_commands_modules(tmp_path):
    """The probe sees a heavy library once a command that needs it runs (perceive: Matplotlib, for its
    figure), and a command loads only its own module: perceive leaves scikit-learn to the commands
    that learn, and Open3D unexecuted (the image grid's pipeline never calls it); the built-in
    catalogue, of primitives, needs none of them."""
    got = probe("perceive", "--world", "1", "--json", "--out", str(tmp_path / "out"))
    assert got["rc"] == 0
    assert got["loaded"] == ["matplotlib"]
    got = probe("catalogue", "--json")
    assert got["rc"] == 0 and got["loaded"] == []


OPEN3D_ON_USE = """
import json, sys
import numpy as np
from workbook.learning import CaptureConfig, chunk_arrays
arrays = chunk_arrays(None, "biscuits", 0, 0, CaptureConfig(samples_per_object=2, chunk=2))   # a capture worker's task
before = "open3d" in sys.modules
from workbook.geometry import Cloud
from workbook.perception import kdtree_normals
normals = kdtree_normals(Cloud(np.random.default_rng(0).random((50, 3)), np.zeros((50, 3))), 0.5)
print(json.dumps({"views": len(arrays["views"]), "before": before, "after": "open3d" in sys.modules,
                  "unit": bool(np.allclose(np.linalg.norm(normals, axis=1), 1.0))}))
"""


def test_open3d_loads_when_first_called_not_when_the_perception_is_imported():
    """A capture worker's task on the built-in catalogue (primitives) imports the capture, the scene and
    the perception and never calls Open3D (about a second of import in each process): it is not
    imported until a function calls it, which then works."""
    done = subprocess.run([sys.executable, "-c", OPEN3D_ON_USE], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1]) == {"views": 2, "before": False, "after": True, "unit": True}
