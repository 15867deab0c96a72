"""Dask as the scale-out engine: the same tasks on a cluster give the same
capture and the same clutter report as the local backend, survive a worker
that dies, resume when interrupted, and leave no worker process behind."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid

import psutil
import pytest

from workbook import quick
from workbook.learning import CaptureConfig, capture
from workbook.base import WorkbookError, SCHEDULER_ENV, Backend

# Quick mode: 4 views of each object in chunks of 2 (16 tasks); full mode: 8 views (32 tasks).
CONFIG = CaptureConfig(samples_per_object=4 if quick() else 8, chunk=2, seed=5)
POLLS = 3000  # at most this many 0.05 s waits for something to happen in another process


def cli(*args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "workbook", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, **kw)


def processes_marked(mark):
    """The live processes whose environment holds WORKBOOK_TEST_MARK=mark (a CLI run and whatever it started)."""
    found = []
    for p in psutil.process_iter():
        try:
            if p.environ().get("WORKBOOK_TEST_MARK") == mark and p.status() != psutil.STATUS_ZOMBIE:
                found.append(p.pid)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            pass
    return found


def chunks(out):
    """The chunk files written so far (not the hidden temporary file of one being written)."""
    return [p for p in (out / "chunks").glob("*.npz") if not p.name.startswith(".")]


def gone(pids):
    """True once none of `pids` runs (dead or a zombie waiting to be reaped)."""
    for _ in range(POLLS):
        alive = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def local_hash(tmp_path_factory):
    """The data hash of CONFIG's capture on the local (joblib) backend."""
    return capture(tmp_path_factory.mktemp("local"), config=CONFIG, progress=False)["data_hash"]


@pytest.fixture
def cluster(tmp_path_factory):
    """A LocalCluster of 2 worker processes for one test; afterwards no worker process may be left."""
    import dask
    from distributed import Client, LocalCluster
    with dask.config.set({"temporary-directory": str(tmp_path_factory.mktemp("dask"))}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c, \
            Client(c, set_as_default=False) as client:
        client.wait_for_workers(2)
        pids = set(client.run(os.getpid).values())
        yield c, client, pids
        pids |= set(client.run(os.getpid).values())
    assert gone(pids), "worker processes left after the cluster closed"
    assert not pids & {p.pid for p in psutil.Process().children(recursive=True)}


def test_a_local_cluster_of_2_gives_the_capture_of_the_local_backend_and_leaves_no_worker(tmp_path, local_hash):
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    manifest = capture(tmp_path, config=CONFIG, progress=False, backend=Backend(local_cluster=2))
    assert manifest["data_hash"] == local_hash
    assert manifest["chunks_this_run"] == 8 * -(-CONFIG.samples_per_object // CONFIG.chunk)
    started = {p.pid for p in psutil.Process().children(recursive=True)} - before
    assert gone(started), f"processes left by the local cluster: {started}"
    assert not list(tmp_path.glob("**/dask-*")), "the cluster's scratch space is not the capture's"


def test_a_worker_killed_during_a_capture_is_replaced_and_the_hash_is_the_same(tmp_path, local_hash, cluster):
    c, client, first = cluster
    done = {}
    run = threading.Thread(target=lambda: done.update(capture(tmp_path, config=CONFIG, progress=False,
                                                              backend=Backend(scheduler=c.scheduler_address))))
    run.start()
    # Wait until a worker is running a chunk, with chunks still to come, then kill its process.
    for _ in range(POLLS):
        busy = {w: keys for w, keys in client.processing().items() if keys}
        if busy and chunks(tmp_path):
            break
        time.sleep(0.05)
    assert busy, "no worker ever ran a chunk"
    victim = next(iter(busy))
    pid = client.run(os.getpid, workers=[victim])[victim]
    written = len(chunks(tmp_path))
    os.kill(pid, signal.SIGKILL)
    run.join()
    total = 8 * -(-CONFIG.samples_per_object // CONFIG.chunk)
    assert written < total, "the capture was over before the kill"
    assert done["data_hash"] == local_hash
    assert done["chunks_this_run"] == total
    assert gone([pid])
    client.wait_for_workers(2)   # the nanny started a new worker process in its place
    now = set(client.run(os.getpid).values())
    assert pid in first and pid not in now and len(now) == 2


def test_capture_cli_on_a_local_cluster_gives_the_data_hash_of_the_local_run(tmp_path):
    mark = uuid.uuid4().hex
    args = ["capture", "--samples-per-object", "2", "--seed", "4", "--json"]
    local = cli(*args, "--out", str(tmp_path / "local"))
    dask = cli(*args, "--out", str(tmp_path / "dask"), "--local-cluster", "2", env={"WORKBOOK_TEST_MARK": mark})
    assert local.returncode == 0 and dask.returncode == 0, local.stderr + dask.stderr
    assert json.loads(dask.stdout)["data_hash"] == json.loads(local.stdout)["data_hash"]
    assert json.loads(dask.stdout)["views"] == json.loads(local.stdout)["views"] > 0
    assert gone(processes_marked(mark)) and not processes_marked(mark)


def test_an_interrupted_capture_on_a_local_cluster_resumes_to_the_same_hash(tmp_path):
    # Six chunks of 25 views per object: 48 tasks of about a third of a second, so that the interrupt
    # lands while many are left (with 16, a loaded machine once let them all finish in one burst of
    # results before the poll below saw two).
    config = CaptureConfig(samples_per_object=150, seed=2)
    tasks = 48
    expected = capture(tmp_path / "local", config=config, progress=False)["data_hash"]
    out, mark = tmp_path / "dask", uuid.uuid4().hex
    args = [sys.executable, "-m", "workbook", "capture", "--samples-per-object", "150", "--seed", "2",
            "--json", "--out", str(out), "--local-cluster", "2"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "WORKBOOK_TEST_MARK": mark})
    for _ in range(POLLS):
        if len(chunks(out)) >= 2 or proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)   # Ctrl-C
    proc.communicate(timeout=120)
    kept = len(chunks(out))
    assert proc.returncode != 0 and 2 <= kept < tasks, (proc.returncode, kept)
    assert gone(processes_marked(mark)), "worker processes left after the interrupt"
    resumed = cli(*args[3:], env={"WORKBOOK_TEST_MARK": mark})
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout)["data_hash"] == expected
    manifest = json.loads((out / "capture.json").read_text())
    assert manifest["chunks_this_run"] == tasks - kept and manifest["complete"]


def test_clutter_20_scenes_on_a_local_cluster_gives_the_same_report(tmp_path):
    # The figure, in quick mode too: the two runs take about a minute on the 2-core machine.
    mark = uuid.uuid4().hex
    args = ["clutter", "--scenes", "20", "--json"]
    local = cli(*args, "--png", str(tmp_path / "local.png"))
    dask = cli(*args, "--png", str(tmp_path / "dask.png"), "--local-cluster", "2", env={"WORKBOOK_TEST_MARK": mark})
    assert local.returncode == 0 and dask.returncode == 0, local.stderr + dask.stderr
    a, b = json.loads(local.stdout), json.loads(dask.stdout)
    assert a.pop("seconds") >= 0 and b.pop("seconds") >= 0
    assert a == b
    assert a["scenes"] == 20 and len({r["scene"] for r in a["records"]}) == 20
    assert gone(processes_marked(mark)) and not processes_marked(mark)


def test_scheduler_from_the_environment_runs_clutter_there(cluster, tmp_path):
    c, client, _ = cluster
    local = cli("clutter", "--scenes", "1", "--seed", "3", "--json", "--png", str(tmp_path / "local.png"))
    there = cli("clutter", "--scenes", "1", "--seed", "3", "--json", "--png", str(tmp_path / "there.png"),
                env={SCHEDULER_ENV: c.scheduler_address})
    assert local.returncode == 0 and there.returncode == 0, local.stderr + there.stderr
    assert json.loads(there.stdout)["records"] == json.loads(local.stdout)["records"]
    assert Backend.from_options(environ={SCHEDULER_ENV: c.scheduler_address}).scheduler == c.scheduler_address


@pytest.mark.parametrize("args, env, needle", [
    (["--scheduler", "tcp://127.0.0.1:9"], {}, "--scheduler: no Dask scheduler answers at 'tcp://127.0.0.1:9'"),
    ([], {SCHEDULER_ENV: "tcp://127.0.0.1:9"}, f"{SCHEDULER_ENV}: no Dask scheduler answers"),
    (["--scheduler", "nowhere:://x"], {}, "--scheduler: no Dask scheduler answers at 'nowhere:://x' (unknown address"),
    (["--scheduler", "tcp://127.0.0.1"], {}, "(missing port number"),
    (["--local-cluster", "0"], {}, "--local-cluster: expected a whole number of worker processes >= 1, got 0"),
    (["--local-cluster", "2", "--scheduler", "tcp://127.0.0.1:9"], {}, "either --scheduler or --local-cluster"),
])
def test_a_bad_cluster_option_is_one_line_exit_2_and_nothing_written(tmp_path, args, env, needle):
    out = tmp_path / "cap"
    proc = cli("capture", "--samples-per-object", "1", "--out", str(out), "--json", *args, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and needle in errors[0] and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout == "" and not out.exists() and list(tmp_path.iterdir()) == []


def test_a_scheduler_without_workers_is_refused_rather_than_waited_for(tmp_path, tmp_path_factory):
    import dask
    from distributed import LocalCluster
    with dask.config.set({"temporary-directory": str(tmp_path_factory.mktemp("dask"))}), \
            LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None) as empty:
        proc = cli("clutter", "--scenes", "1", "--json", "--png", str(tmp_path / "c.png"), "--scheduler",
                   empty.scheduler_address, cwd=tmp_path)
    assert proc.returncode == 2 and "has no workers" in proc.stderr, proc.stderr
    assert proc.stdout == "" and list(tmp_path.iterdir()) == []


def test_run_takes_the_cluster_options_only_with_clutter(tmp_path):
    proc = cli("run", "--world", "1", "--local-cluster", "2", "--out", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 2 and "only run --clutter N runs its scenes on Dask" in proc.stderr
    with pytest.raises(WorkbookError, match="--workers"):
        Backend(workers=0).validate()
