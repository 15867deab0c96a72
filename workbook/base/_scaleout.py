"""Where the tasks of a capture or a clutter series run: processes on this
machine (joblib, the default) or a Dask cluster (`dask.distributed`).

    backend = Backend(local_cluster=2)       # or Backend(scheduler="tcp://host:8786"), Backend(workers=-1)
    with backend.validate().session() as run:
        for index, result in run(clutter_scene, [(0, seed), (1, seed)], desc="clutter", unit="scene"):
            ...

A task is a module-level function of the package and plain arguments
(numbers, strings, a frozen config), and its result depends on nothing else:
each one starts from an empty PyBullet world (a client of its own, or the
worker thread's spare one emptied) in whichever worker runs it and takes
its randomness from its own seed. So the results are the same, bit for bit,
whichever backend runs them, on how many workers, in whatever order they
finish; `run` yields (task index, result) as they finish and the callers put
them back in order. The results travel back to the caller, which alone
writes files: the workers need no shared folder.

* `Backend(workers=N)`: N joblib processes here (-1: one per core).
* `Backend(scheduler=ADDRESS)`: a running `dask.distributed` scheduler, e.g.
  ``tcp://10.0.0.5:8786``; every worker needs this package installed (the
  wheel carries the built-in data and model), and any file of your own
  (`--catalogue`, `--model`) at the same absolute path.
* `Backend(local_cluster=N)`: a `distributed.LocalCluster` of N worker
  processes (one thread each) started for the run and closed after, with its
  scratch space in a temporary folder that is removed.

On Dask, a worker that dies in the middle of a task (killed, out of memory,
its machine gone) loses nothing but that task: the scheduler runs it again
on another worker (the local cluster's nanny also restarts the dead one), up
to `distributed.scheduler.allowed-failures` times (3 by default) per task.

A run never mixes code: every process takes the digest of the package's
files (`_code_digest`) as this module loads, which in a worker is before its
task's module does, and each result comes back with the digest of the
process that made it. The run is refused (a WorkbookError, before the
caller sees that result) when a result's digest differs from the caller's
(a worker started after the files changed: loky replaces a worker whose
memory grew by 300 MB, a nanny restarts a Dask worker), when a worker's
files changed while it loaded them, or when the caller's files differ from
those it loaded, checked as the run starts and as each result arrives (data
read by a task after a merge).
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from joblib import Parallel, delayed
from tqdm.auto import tqdm

from ._code_digest import PACKAGE, code_digest, code_digest_now, files_changed
from ._errors import WorkbookError
from ._resources import DEFAULT_CATALOGUE, DEFAULT_MODEL

SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
CONNECT_TIMEOUT = 10  # seconds to wait for a scheduler to answer before refusing its address
WORKER_CHECKS = 40    # times a scheduler is asked for its workers before one without any is refused
CHECK_PAUSE = 0.25    # seconds between two asks: it spaces them; the count of answers decides

code_digest()  # taken as this module loads: in a worker, before the module of its first task


@dataclass(frozen=True)
class Backend:
    """workers: joblib processes for the local backend (count, -1 for one
    per core). scheduler: the address of a running Dask scheduler. local_cluster:
    how many worker processes a LocalCluster started for the run gets.
    source: what to name in an error about the scheduler (the option or the
    environment variable it came from)."""

    workers: int = -1
    scheduler: str | None = None
    local_cluster: int | None = None
    source: str = "--scheduler"

    @classmethod
    def from_options(cls, workers: int = -1, scheduler: str | None = None, local_cluster: int | None = None,
                     environ=None) -> "Backend":
        """The backend the command line asks for: `--local-cluster N`, else
        `--scheduler ADDRESS`, else the scheduler in $DASK_SCHEDULER_ADDRESS,
        else local processes. Both options at once are refused."""
        if scheduler and local_cluster is not None:
            raise WorkbookError("give either --scheduler or --local-cluster, not both", field="--scheduler")
        if local_cluster is not None:
            return cls(workers=workers, local_cluster=local_cluster)
        if scheduler:
            return cls(workers=workers, scheduler=scheduler)
        address = (os.environ if environ is None else environ).get(SCHEDULER_ENV, "").strip()
        if address:
            return cls(workers=workers, scheduler=address, source=SCHEDULER_ENV)
        return cls(workers=workers)

    @property
    def kind(self) -> str:
        return "local-cluster" if self.local_cluster is not None else "scheduler" if self.scheduler else "joblib"

    def validate(self) -> "Backend":
        """Check the options; for a scheduler, that it answers at its address
        and has a worker (so that a wrong address is refused before anything
        is written, and a run cannot wait for ever)."""
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers == 0:
            raise WorkbookError(f"expected a number of processes, or -1 for one per core, got {self.workers!r}",
                                field="--workers")
        if self.local_cluster is not None and (isinstance(self.local_cluster, bool)
                                               or not isinstance(self.local_cluster, int) or self.local_cluster < 1):
            raise WorkbookError(f"expected a whole number of worker processes >= 1, got {self.local_cluster!r}",
                                field="--local-cluster")
        if self.kind == "scheduler":
            with self._client() as client:   # a scheduler without workers would take the tasks and never run them
                if not has_a_worker(client):
                    raise WorkbookError(f"the Dask scheduler at {self.scheduler!r} has no workers (none had "
                                        f"joined when it had been asked {WORKER_CHECKS} times)", field=self.source)
        return self

    @contextmanager
    def _client(self):
        from distributed import Client  # optional, heavy (about 1 s to import): only for a Dask scheduler
        from distributed.comm import get_address_host_port, parse_address  # as above
        from distributed.comm.registry import get_backend  # as above

        def refuse(exc):
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            return WorkbookError(f"no Dask scheduler answers at {self.scheduler!r} ({reason})", field=self.source)
        try:   # the address's form first: a Client made with a bad one hangs on its way out
            get_backend(parse_address(self.scheduler)[0])
            get_address_host_port(self.scheduler)
        except (ValueError, TypeError) as exc:
            raise refuse(exc) from None
        try:
            client = Client(self.scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, ValueError, TypeError) as exc:
            raise refuse(exc) from None
        try:
            yield client
        finally:
            client.close()

    @contextmanager
    def session(self):
        """Yield `run(fn, tasks, desc="", unit="task", progress=False)`, a
        function that runs fn(*args) for each args in `tasks` on this backend
        and yields (index into tasks, result) as each finishes, with a tqdm
        progress bar. A local cluster is started here and closed (its worker
        processes ended) on the way out, whatever happened. Refused if the
        package's files are no longer those this process loaded."""
        _check_here()
        if self.kind == "joblib":
            yield self._run_joblib
        elif self.kind == "scheduler":
            with self._client() as client:
                yield lambda *a, **k: _run_dask(client, *a, **k)
        else:
            import dask  # optional, heavy: only for --local-cluster
            from distributed import Client, LocalCluster  # as above
            # The scheduler's and the workers' scratch space in a folder of our own, removed after.
            with tempfile.TemporaryDirectory(prefix="workbook-dask-") as scratch, \
                    dask.config.set({"temporary-directory": scratch}), \
                    LocalCluster(n_workers=self.local_cluster, threads_per_worker=1, processes=True,
                                 dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
                    Client(cluster, set_as_default=False) as client:
                yield lambda *a, **k: _run_dask(client, *a, **k)

    def _run_joblib(self, fn, tasks, desc: str = "", unit: str = "task", progress: bool = False):
        tasks = list(tasks)
        jobs = (delayed(_indexed)(fn, i, args) for i, args in enumerate(tasks))
        results = Parallel(n_jobs=self.workers, return_as="generator_unordered")(jobs)
        for i, made_by, result in tqdm(results, total=len(tasks), desc=desc, unit=unit, disable=not progress):
            _check_result(made_by)
            yield i, result


def has_a_worker(client, checks: int = WORKER_CHECKS, pause: float = CHECK_PAUSE) -> bool:
    """Whether the scheduler of `client` has a worker, asking it (its own
    count, `n_workers`) up to `checks` times, `pause` seconds apart: on a
    loaded machine each answer comes later, so a worker joining slowly gets
    the same number of chances, where a clock would have refused it."""
    for check in range(checks):
        if client.scheduler_info(n_workers=1).get("n_workers", 0) > 0:
            return True
        if check + 1 < checks:
            time.sleep(pause)
    return False


def worker_path(path) -> str | None:
    """`path` as a task carries it to a worker: None for none and for the
    built-in catalogue and model (each worker finds those in its own install),
    else the absolute path (the worker needs the file there: a shared folder)."""
    if path is None:
        return None
    path = Path(path).resolve()
    return None if path in (DEFAULT_CATALOGUE.resolve(), DEFAULT_MODEL.resolve()) else str(path)


@dataclass(frozen=True)
class MadeBy:
    """Which process made a result (pid), with which code (its `code_digest`),
    and whether its files stayed as they were while it loaded its task's
    modules (`steady`)."""

    pid: int
    digest: str
    steady: bool = True


_MADE_BY = {}   # pid -> this process's MadeBy, made at its first task


def _made_by() -> MadeBy:
    """This process's MadeBy, made at its first task (the task's modules
    loaded by then), once: its digest, and whether the files on disk still
    hash to it."""
    pid = os.getpid()
    if pid not in _MADE_BY:
        _MADE_BY[pid] = MadeBy(pid, code_digest(), code_digest_now() == code_digest())
    return _MADE_BY[pid]


def _indexed(fn, index, args):
    """The task a worker runs: (index, MadeBy of this process, fn(*args))."""
    return index, _made_by(), fn(*args)


_AGAIN = "start it again once the files stay as they are, in a new process (a new command, a restarted kernel)"


def _check_here(during: bool = False):
    """Refuse a run in a process whose package files changed on disk since it loaded them."""
    if files_changed():
        when = "during the run" if during else "since this process loaded them"
        raise WorkbookError(f"the package's files changed on disk {when} (a merge, an edit or a reinstall), so "
                            f"its tasks would mix other code with this process's; the run is refused: {_AGAIN}",
                            file=str(PACKAGE))


def _check_result(made_by: MadeBy):
    """Refuse a result made by other code than this process's, or after its files changed."""
    if not made_by.steady:
        raise WorkbookError(f"a worker's package files changed on disk while it loaded them (process "
                            f"{made_by.pid}), so it may run a mix of two versions; the run is refused: {_AGAIN}",
                            file=str(PACKAGE))
    if made_by.digest != code_digest():
        raise WorkbookError(f"a worker ran other code than this run started with: process {made_by.pid} had "
                            f"package files of digest {made_by.digest[:12]}, this run {code_digest()[:12]} (they "
                            "changed on disk during the run, or the worker has another version installed); the "
                            f"run is refused: {_AGAIN}", file=str(PACKAGE))
    _check_here(during=True)


def _run_dask(client, fn, tasks, desc: str = "", unit: str = "task", progress: bool = False):
    """Submit every task, then yield (index, result) as each finishes; each
    result is released on the cluster once it is here, and what is still
    pending is cancelled if the caller stops (an error, Ctrl-C)."""
    from distributed import KilledWorker, as_completed  # optional, heavy: only on a Dask cluster
    tasks = list(tasks)
    pending = {}
    for i, args in enumerate(tasks):
        future = client.submit(_indexed, fn, i, args, pure=False)
        pending[future.key] = (i, future)
    try:
        with tqdm(total=len(tasks), desc=desc, unit=unit, disable=not progress) as bar:
            for future, (i, made_by, result) in as_completed([f for _, f in pending.values()], with_results=True,
                                                              loop=client.loop):
                pending.pop(future.key)
                future.release()
                _check_result(made_by)
                bar.update()
                yield i, result
    except KilledWorker as exc:
        raise WorkbookError(f"a task killed every worker that ran it ({exc}); see the workers' logs") from None
    finally:
        if pending:
            client.cancel([f for _, f in pending.values()])


_WATCHING = {"pid": None}


def exit_with_parent(poll_seconds: float = 1.0) -> None:
    """In a worker process (joblib's loky), start a daemon thread that ends
    the process as soon as its parent is gone (the worker is re-parented),
    so that workers do not outlive a killed capture. Does nothing in the
    main process. The poll only decides when to exit, never a result."""
    if multiprocessing.current_process().name == "MainProcess" or _WATCHING["pid"] == os.getpid():
        return
    _WATCHING["pid"] = os.getpid()
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(poll_seconds)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
