"""The bubblewrap sandbox one submission runs in: the command line, and the resource limits the child sets.

`sandbox_command(scratch, hidden, uid)` is the `bwrap` prefix for the child
process: the whole file system read-only, fresh /tmp, /dev and /proc, the
instructor's home, /home and the submissions folder (`hidden`) empty, the
Python environment and the workbook read-only again on top, the reference
solutions replaced by an empty file, the submission's scratch folder the
only writable place that outlives it; its own PID, network (loopback only),
IPC and UTS namespaces; killed with its parent. Run by root, the sandbox
keeps root's user namespace and the child drops to `uid` (its own user, so
the process limit counts its processes only); run by anyone else, bwrap
makes a user namespace and the child keeps the instructor's uid.
"""
from __future__ import annotations

import os
import resource
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from ..base import WorkbookError

INSTALL = ("bubblewrap (bwrap) is not installed: install it (Debian/Ubuntu: sudo apt-get install bubblewrap; "
           "Fedora: sudo dnf install bubblewrap), or grade without a sandbox with --no-sandbox")
PACKAGE_ROOT = Path(__file__).resolve().parents[2]
FIRST_UID = 61000           # root grades each job slot as its own user, from a block of uids of its own
UID_BLOCK = 16              # job slots per grading run (more jobs share the block's last uids' limits)
UID_BLOCKS = 250            # blocks, so that two grading runs at once (two instructors, two tests) rarely share


def uid_block(pid: int) -> range:
    """The uids a grading run with process id `pid` gives its job slots (as root): its own block, so that
    one run's process limit and leftovers never count another run's processes."""
    first = FIRST_UID + UID_BLOCK * (pid % UID_BLOCKS)
    return range(first, first + UID_BLOCK)


@dataclass(frozen=True)
class Limits:
    """Per-notebook resource limits (set with setrlimit in the child, inherited by its kernel):
    address space (bytes), CPU seconds per process, processes (and threads) of the sandbox's user, file size (bytes)."""

    memory: int = 8 * 2 ** 30
    cpu: int = 600
    processes: int = 256
    file_size: int = 2 ** 30

    def __post_init__(self):
        for name, option in (("memory", "--memory-limit"), ("cpu", "--cpu-limit"), ("processes", "--max-processes"),
                             ("file_size", "--max-file-size")):
            if not getattr(self, name) > 0:
                raise WorkbookError(f"expected a positive limit, got {getattr(self, name)}", field=option)


def bwrap_path():
    """The bwrap executable, or WorkbookError saying how to install it."""
    found = shutil.which("bwrap")
    if not found:
        raise WorkbookError(INSTALL)
    return found


def _environment_paths() -> list:
    """The read-only paths the child needs: the Python installation, its
    site-packages and the workbook."""
    paths = {sys.prefix, sys.base_prefix, sys.exec_prefix, str(PACKAGE_ROOT),
             os.path.dirname(os.path.realpath(sys.executable))}
    paths |= {p for p in sys.path if p and os.path.isdir(p)}
    real = {os.path.realpath(p) for p in paths}
    return sorted(p for p in paths | real if p != "/" and os.path.isdir(p))


def sandbox_command(scratch: Path, hidden, uid) -> list:
    """The bwrap command line (up to `--`) for one submission's child."""
    cmd = [bwrap_path(), "--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc", "--perms", "1777", "--tmpfs", "/tmp",
           "--perms", "1777", "--tmpfs", "/dev/shm"]
    homes = {"/home", "/root", os.path.expanduser("~")}
    emptied = ["/tmp"] + sorted(h for h in homes if os.path.isdir(h) and h != "/")
    for home in emptied[1:]:
        cmd += ["--tmpfs", home]
    made = set()

    def parents(path):          # the folders bwrap makes on an emptied tmpfs: readable by all
        out = []
        for parent in reversed(Path(path).parents):
            if any(str(parent).startswith(e + os.sep) for e in emptied) and str(parent) not in made:
                made.add(str(parent))
                out += ["--perms", "0755", "--dir", str(parent)]
        return out
    for p in _environment_paths():
        cmd += parents(p) + ["--ro-bind", p, p]
    for h in hidden:
        h = os.path.realpath(h)
        if os.path.isdir(h) and h != "/" and not any(p == h or p.startswith(h + os.sep) for p in _environment_paths()):
            cmd += ["--tmpfs", h]
    solutions = PACKAGE_ROOT / "workbook" / "exercises" / "solutions.py"
    if solutions.exists():
        cmd += ["--ro-bind", "/dev/null", str(solutions)]
    scratch = os.path.realpath(scratch)
    cmd += parents(scratch) + ["--bind", scratch, scratch, "--chdir", os.path.join(scratch, "work"),
            "--unshare-pid", "--unshare-net", "--unshare-ipc", "--unshare-uts", "--unshare-cgroup-try",
            "--die-with-parent", "--new-session"]
    if os.geteuid() != 0:
        cmd += ["--unshare-user"]
    return cmd + ["--"]


def apply_limits(limits: Limits, uid=None) -> None:
    """In the child: set the limits (hard ones a little above the soft ones,
    so that a process over its CPU time gets SIGXCPU first), then drop to
    `uid` (root only) with no supplementary groups."""
    nproc = limits.processes
    if uid is None and os.geteuid() != 0:       # the instructor's own processes count too
        import psutil  # optional (comes with Jupyter): only to grade notebooks
        mine = os.getuid()
        nproc += sum(1 for p in psutil.process_iter(["uids"]) if p.info["uids"] and p.info["uids"].real == mine)
    resource.setrlimit(resource.RLIMIT_AS, (limits.memory, limits.memory))
    resource.setrlimit(resource.RLIMIT_CPU, (limits.cpu, limits.cpu + 5))
    resource.setrlimit(resource.RLIMIT_FSIZE, (limits.file_size, limits.file_size))
    if uid is not None:
        resource.setrlimit(resource.RLIMIT_NPROC, (nproc, nproc))
        os.setgroups([])
        os.setgid(uid)
        os.setuid(uid)
    elif os.geteuid() != 0:
        resource.setrlimit(resource.RLIMIT_NPROC, (nproc, nproc))
