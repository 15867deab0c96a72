"""A run never mixes code (issue 28, Build 1): when the package's files change
on disk between a run's start and a worker's import, or during the run, or a
worker has other files than the caller, the run is refused with one line and
exit status 2, and writes nothing.

Each test runs a copy of the package (its .py files, data/ and models/) in
a temporary folder, so that it can change the copy's files at a chosen
moment: the order of events is forced by the test's own steps (an edit made
after the command line has loaded and before its workers start; an
edit made by the run's first task before it returns), never by a sleep.
On the code before the guard, each of these runs completes with exit status
0 and records made by two versions of the code.

The spread run of 2026-12-23 that differed from two later runs in 8 of 50
scenes was, as far as measured, one version throughout, an older one: the
50 scenes run at 3389e11 (main's tree at 15:08) differ from those at 6a6f8c2
(the later runs' code) in exactly 8 scenes, and no worker was replaced in a
50-scene run (two pids, memory 84 MB at most over loky's first measure).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from workbook.base import WorkbookError
from workbook.base import _scaleout

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 900   # seconds: a bound on a hung subprocess, never what decides a test

# Appended to the copy's jobs/_clutter.py: every record a worker makes after the edit says so, so that
# a run that mixed code shows it in its records (the unguarded code's outcome).
EDIT = textwrap.dedent('''

    _unedited = (clutter_scene, clutter_pick_scene)


    def clutter_scene(*args, **kwargs):
        return [{**r, "edited": True} for r in _unedited[0](*args, **kwargs)]


    def clutter_pick_scene(*args, **kwargs):
        return [{**r, "edited": True} for r in _unedited[1](*args, **kwargs)]
''')

# The command line as `python -m workbook` runs it, with the copy's files edited after the process has
# loaded the command line (its digest taken) and before the run starts its workers: as a merge into the
# checkout lands while a run is starting. (The command's own module loads when it runs, after the edit.)
EDIT_THEN_MAIN = textwrap.dedent('''
    import sys
    from pathlib import Path
    import workbook.cli._dispatch
    from workbook.cli import main
    target, text, argv = Path(sys.argv[1]), Path(sys.argv[2]).read_text(), sys.argv[3:]
    target.write_text(target.read_text() + text)
    sys.exit(main(argv))
''')

# A task of the copy's own (beside the package, not in it) that edits the package's files from inside
# the run: scene 0's task appends the edit after its scene and before it returns, so every later result
# reaches the caller after the change. loky's own leak check ends each worker after its second task
# (LEAK_RESTART), as it does when a worker's memory grew by 300 MB, and the worker started in its place
# imports the package as it is then: the code before the guard mixes the two versions in one run.
EDITING_TASK = textwrap.dedent('''
    import os
    from pathlib import Path
    from workbook.jobs import clutter_scene


    def scene_then_edit(index, target, text):
        records = clutter_scene(index, 0)
        if index == 0:
            Path(target).write_text(Path(target).read_text() + Path(text).read_text())
        return os.getpid(), records
''')
RUN_EDITING = textwrap.dedent('''
    import json, os, sys, warnings
    warnings.filterwarnings("ignore", message=".*tasks which were still being processed")   # joblib's, on the refusal
    # loky's, when LEAK_RESTART ends a worker that has been given its next task (the CLI, too, silences warnings)
    warnings.filterwarnings("ignore", message=".*A worker stopped while some jobs were given to the executor")
    from workbook.base import Backend, WorkbookError
    import editing_task
    target, text, scenes = sys.argv[1], sys.argv[2], int(sys.argv[3])
    try:
        with Backend(workers=2).session() as run:
            got = dict(run(editing_task.scene_then_edit, [(i, target, text) for i in range(scenes)]))
    except WorkbookError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps({"pid": [got[i][0] for i in range(scenes)],
                      "edited": [any(r.get("edited") for r in got[i][1]) for i in range(scenes)]}))
''')
LEAK_RESTART = textwrap.dedent('''
    import os
    if os.environ.get("WORKBOOK_TEST_LEAK_RESTART"):
        from joblib.externals.loky import process_executor
        process_executor._MAX_MEMORY_LEAK_SIZE = -(1 << 62)   # any size is a leak: a new worker after each task
        process_executor._MEMORY_LEAK_CHECK_DELAY = -1.0       # checked after every task but the first
''')


def copy_package(folder: Path) -> Path:
    """The package, its data/ and models/ copied into `folder` (no caches); returns `folder`."""
    for name in ("workbook", "data", "models"):
        shutil.copytree(ROOT / name, folder / name, ignore=shutil.ignore_patterns("__pycache__", ".*"))
    (folder / "edit.txt").write_text(EDIT)
    return folder


def python(folder: Path, *args, env=None):
    """A Python subprocess run in `folder` with the copy first on its path (WORKBOOK_QUICK=1)."""
    return subprocess.run([sys.executable, *map(str, args)], cwd=folder, capture_output=True, text=True,
                          timeout=TIMEOUT, env={**os.environ, "PYTHONPATH": str(folder), "WORKBOOK_QUICK": "1",
                                                **(env or {})})


def refused_with(run, *phrases):
    """Assert that `run` exited 2 with one line on stderr holding each of `phrases`, and nothing on stdout."""
    assert run.returncode == 2, f"exit {run.returncode}, stdout {run.stdout[-300:]!r}, stderr {run.stderr[-600:]!r}"
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), run.stderr
    for phrase in phrases:
        assert phrase in lines[0], lines[0]
    assert run.stdout == ""


@pytest.mark.parametrize("command", [["clutter", "--scenes", 2],   # one process per core
                                     ["run", "--clutter", 2, "--workers", 2],
                                     ["clutter", "--scenes", 2, "--local-cluster", 2]],
                         ids=["clutter", "run-clutter", "clutter-dask"])
def test_files_changed_after_the_command_loaded_and_before_its_workers_start_refuse_the_run(tmp_path, command):
    copy = copy_package(tmp_path / "copy")
    png = tmp_path / "clutter.png"
    extra = ["--png", png] if command[0] == "clutter" else []
    run = python(copy, "-c", EDIT_THEN_MAIN, copy / "workbook/jobs/_clutter.py", copy / "edit.txt",
                 *command, "--json", *extra)
    refused_with(run, f"{copy / 'workbook'}: the package's files changed on disk since this process loaded them")
    assert not png.exists()


def test_files_changed_during_a_run_whose_workers_restart_refuse_it(tmp_path):
    copy = copy_package(tmp_path / "copy")
    (copy / "editing_task.py").write_text(EDITING_TASK)
    (copy / "sitecustomize.py").write_text(LEAK_RESTART)
    run = python(copy, "-c", RUN_EDITING, copy / "workbook/jobs/_clutter.py", copy / "edit.txt", 6,
                 env={"WORKBOOK_TEST_LEAK_RESTART": "1"})
    refused_with(run, "the package's files changed on disk during the run")


def test_a_dask_worker_with_other_files_than_the_caller_is_refused(tmp_path):
    """The caller's copy as it is; the cluster's worker runs a copy whose _clutter.py was edited (another
    version installed on the cluster, or a worker started after a merge)."""
    here, there = copy_package(tmp_path / "here"), copy_package(tmp_path / "there")
    target = there / "workbook/jobs/_clutter.py"
    target.write_text(target.read_text() + EDIT)
    cluster = subprocess.Popen(
        [sys.executable, "-c", "from distributed import LocalCluster\n"
         "with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as c:\n"
         "    print(c.scheduler_address, flush=True)\n    input()\n"],
        cwd=there, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env={**os.environ, "PYTHONPATH": str(there), "WORKBOOK_QUICK": "1"})
    try:
        address = cluster.stdout.readline().strip()
        assert address.startswith("tcp://"), "the cluster did not start"
        run = python(here, "-m", "workbook", "clutter", "--scenes", 2, "--scheduler", address, "--json",
                     "--png", tmp_path / "c.png")
    finally:
        cluster.communicate("\n", timeout=TIMEOUT)
    refused_with(run, "a worker ran other code than this run started with")
    assert not (tmp_path / "c.png").exists()


def test_a_file_touched_but_not_changed_is_no_change(tmp_path):
    copy = copy_package(tmp_path / "copy")
    (copy / "edit.txt").write_text("")
    run = python(copy, "-c", EDIT_THEN_MAIN, copy / "workbook/jobs/_clutter.py", copy / "edit.txt",
                 "clutter", "--scenes", 2, "--json", "--png", tmp_path / "c.png")
    assert run.returncode == 0, run.stderr
    records = json.loads(run.stdout)["records"]
    assert records and not any("edited" in r for r in records)


def test_a_worker_whose_files_changed_while_it_loaded_is_refused(monkeypatch):
    """A worker whose files hash otherwise at its first task than as it loaded: neither version can be trusted."""
    monkeypatch.setattr(_scaleout, "_MADE_BY", {})
    monkeypatch.setattr(_scaleout, "code_digest_now", lambda: "0" * 64)
    made_by = _scaleout._indexed(len, 0, ("abc",))[1]
    assert made_by.pid == os.getpid() and not made_by.steady
    with pytest.raises(WorkbookError, match="a worker's package files changed on disk while it loaded them"):
        _scaleout._check_result(made_by)


def test_a_result_made_here_with_this_process_code_is_accepted():
    made_by = _scaleout._indexed(len, 0, ("abc",))[1]
    assert made_by.steady and made_by.digest == _scaleout.code_digest()
    _scaleout._check_result(made_by)   # raises if refused
