"""The workbook's command line run as a user runs it, in a subprocess, and its JSON read back."""
from __future__ import annotations

import json
import subprocess
import sys


def cli(*args):
    """`python -m workbook ARGS...` (each argument made a str): the finished process, its output captured."""
    return subprocess.run([sys.executable, "-m", "workbook", *map(str, args)], capture_output=True, text=True,
                          timeout=1800)


def ok_json(run) -> dict:
    """The JSON on a run's stdout, once the run has exited 0 (else the assertion shows its stderr)."""
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)
