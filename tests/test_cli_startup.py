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
    """The probe sees a heavy library once a command that needs it runs (catalogue: Open3D, for the
    meshes), and a command loads only its own module: catalogue leaves scikit-learn and Matplotlib
    to the commands that learn and draw."""
    got = probe("catalogue", "--json")
    assert got["rc"] == 0
    assert got["loaded"] == ["open3d"]
