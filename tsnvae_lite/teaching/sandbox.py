"""Run a student's code where it can neither see nor touch the grader: a child process, fenced in.

Every child gets its own session and process group, resource limits (:class:`Limits`), an environment
made from an allow-list (no token, no path of the lecturer's), an empty working folder and no standard
input; its output goes to a file capped by the size limit, never into the grader's memory. When the grader
runs as root the child runs as ``nobody``, so it can neither signal the grader nor raise its own limits.

Where Bubblewrap (``bwrap``, Debian's ``bubblewrap``) works, the child also sees the filesystem read-only,
with the lecturer's home, ``/tmp``, the kit's checkout (all but the package and its assets) and every folder
the caller names hidden behind empty ones, and runs in its own PID, network and IPC namespaces: it cannot
read ``solutions/`` or the other submissions, reach the network, or address a process outside; when it ends,
every process it started ends with it. Without ``bwrap`` the limits, the environment and the clean-up hold,
and the files the grader's user (or ``nobody``) may read stay readable (:func:`isolation` says which).
"""

from __future__ import annotations

import ctypes
import functools
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import psutil

from tsnvae_lite.paths import ASSETS, LIBRARY, ROOT

NOBODY = 65534  # uid and gid a root grader's children run as
INSIDE = Path("/tmp/work")  # where a bwrap child sees its folder (bwrap makes folders above a mount root's only)
OUTPUT_TAIL = 1 << 20  # bytes of a child's captured output the grader reads back, from its end
_PR_SET_CHILD_SUBREAPER = 36  # prctl: orphaned descendants are re-parented to this process, not to init


@dataclass(frozen=True)
class Limits:
    """What one child may use; the kernel enforces each (setrlimit). An honest child uses a tenth of the memory
    (docs/experiments.md#grade-limits)."""

    memory_bytes: int = 6 << 30  # address space, B: torch and a small model's training fit in well under this
    file_bytes: int = 64 << 20  # the largest file it may write, B (its answers and captured output included)
    processes: int = 256  # processes and threads of its user (a root grader's children: nobody's alone)
    open_files: int = 256


@dataclass(frozen=True)
class Ran:
    """How a child ended: its exit code (negative: the signal that ended it), and the end of what it printed."""

    returncode: int | None  # None: stopped at the time limit
    output: str
    seconds: float

    @property
    def timed_out(self) -> bool:
        return self.returncode is None

    def why(self, timeout_s: float, limits: Limits) -> str:
        """Why it ended without answering, for a student's feedback."""
        if self.timed_out:
            return f"did not finish in {timeout_s:g} s (an endless loop, or a process it started that never ended?)"
        if self.returncode == -signal.SIGXFSZ:
            return f"wrote a file over the grader's limit of {limits.file_bytes >> 20} MB (printing in a loop?)"
        if self.returncode == -signal.SIGXCPU:
            return f"used more than {timeout_s:g} s of processor time"
        if self.returncode is not None and self.returncode < 0:
            return f"its process was ended by signal {signal.Signals(-self.returncode).name}"
        last = (self.output.strip().splitlines() or ["no output"])[-1]
        return f"its code stopped the interpreter ({last[:200]})"


def _as_root() -> bool:
    return os.geteuid() == 0


@functools.lru_cache(maxsize=1)
def _bwrap() -> str | None:
    """bwrap's path if it runs here as the child will (user namespaces may be off), else None."""
    found = shutil.which("bwrap")
    return found if found and _runs([found, *_namespaces(), "--ro-bind", "/", "/", *_drop(), "true"]) else None


@functools.lru_cache(maxsize=1)
def _nobody_runs_python() -> bool:
    """Without bwrap a root grader's child becomes nobody only where nobody can reach Python (not in /root)."""
    return _as_root() and _runs([sys.executable, "-c", ""], preexec_fn=_become_nobody)


def _runs(command: list[str], preexec_fn=None) -> bool:
    try:
        return subprocess.run(command, preexec_fn=preexec_fn, capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def isolation() -> str:
    """One line: what fences a child on this machine."""
    if _bwrap():
        return "bubblewrap: read-only files, the lecturer's and the kit's folders hidden, no network, own PID namespace"
    user = "nobody" if _nobody_runs_python() else "the grader's user"
    return f"no bubblewrap: limits, environment and clean-up only; the child can read what {user} can"


def _namespaces() -> list[str]:
    """Its own PID, network, IPC and host-name namespaces; a user namespace too unless root makes them."""
    shared = ["--die-with-parent", "--new-session"]
    if _as_root():
        return ["--unshare-pid", "--unshare-net", "--unshare-ipc", "--unshare-uts", "--unshare-cgroup-try", *shared]
    return ["--unshare-all", *shared]


def _drop() -> list[str]:
    """Inside bwrap, a root grader's child becomes nobody (setpriv), with no capability left."""
    if not _as_root():
        return []
    return ["--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID", "setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}",
            "--clear-groups", "--"]


def _become_nobody() -> None:
    os.setgroups([])
    os.setgid(NOBODY)
    os.setuid(NOBODY)


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _fence(folder: Path, hidden: tuple[Path, ...]) -> list[str]:
    """bwrap's arguments: everything read-only, the private folders empty, the kit's code and ``folder`` visible."""
    hidden = tuple(p.resolve() for p in hidden if p.resolve().is_dir() and p.resolve() != Path("/"))
    private = {p.resolve() for p in (Path.home(), ROOT, Path("/tmp"))} | set(hidden)
    # Python itself and the kit may live under a private folder (a venv in the checkout, pyenv in the home).
    visible = {p.resolve() for p in (Path(sys.prefix), Path(sys.base_prefix), Path(sys.executable).resolve().parents[1],
                                     LIBRARY, ASSETS)}
    args = [*_namespaces(), "--ro-bind", "/", "/", "--dev", "/dev", "--proc", "/proc"]  # later mounts go on top
    for path in sorted(private - {Path("/")}, key=lambda p: len(p.parts)):
        args += ["--tmpfs", str(path)]
    for path in sorted(visible, key=lambda p: len(p.parts)):
        args += ["--ro-bind", str(path), str(path)]
    for path in hidden:  # hidden again where one lies inside a visible folder
        if any(_inside(path, v) for v in visible):
            args += ["--tmpfs", str(path)]
    return args + ["--bind", str(folder), str(INSIDE), "--chdir", str(INSIDE), *_drop()]


def _environment(folder: Path) -> dict[str, str]:
    """The child's environment: what Python, torch and MuJoCo need, nothing of the lecturer's."""
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "HOME": str(folder), "TMPDIR": str(folder),
           "LANG": "C.UTF-8", "PYTHONPATH": str(ROOT), "PYTHONDONTWRITEBYTECODE": "1", "PYTHONNOUSERSITE": "1",
           "PYTHONHASHSEED": "0", "MPLBACKEND": "Agg", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    # Test mode sizes the runs; the OpenBLAS settings keep old BLAS builds from crashing on some processors.
    for name in ("TSNVAE_LITE_TEST", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "PYOPENGL_PLATFORM"):
        if name in os.environ:
            env[name] = os.environ[name]
    return env


def _process_allowance(limits: Limits) -> int:
    """RLIMIT_NPROC counts every process and thread of the child's user: a root grader's children are nobody's
    alone, a lecturer's share the count with the lecturer's own."""
    if _as_root():
        return limits.processes
    mine = 0
    for process in psutil.process_iter(["uids", "num_threads"]):
        uids = process.info["uids"]
        mine += (process.info["num_threads"] or 1) if uids is not None and uids.real == os.getuid() else 0
    return mine + limits.processes


def _limit(timeout_s: float, limits: Limits, processes: int) -> None:
    """In the child before it execs: no core dumps, and the limits, hard and soft alike."""
    cpu = int(timeout_s) + 5
    for which, value in ((resource.RLIMIT_AS, limits.memory_bytes), (resource.RLIMIT_FSIZE, limits.file_bytes),
                         (resource.RLIMIT_CPU, cpu), (resource.RLIMIT_NOFILE, limits.open_files),
                         (resource.RLIMIT_CORE, 0)):
        resource.setrlimit(which, (value, value))
    if not _bwrap() and _nobody_runs_python():
        _become_nobody()
    resource.setrlimit(resource.RLIMIT_NPROC, (processes, processes))


def _adopt_orphans() -> None:
    """Become the subreaper of our descendants (Linux), so a child's double-forked daemon is ours to end."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _end_all(process: subprocess.Popen, before: set[int]) -> None:
    """Kill the child's process group, then every process it left behind, and reap them all.

    Orphans come back to us as children (we are their subreaper); ``before`` are the children we had already.
    """
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    process.wait()
    for _ in range(10):  # a process may fork while we look
        left = [p for p in psutil.Process().children() if p.pid not in before]
        left += [d for p in left for d in _descendants(p)]
        if not left:
            return
        for child in left:
            try:
                child.kill()
            except psutil.Error:
                pass
        psutil.wait_procs(left, timeout=5)


def _descendants(process: psutil.Process) -> list[psutil.Process]:
    try:
        return process.children(recursive=True)
    except psutil.Error:
        return []


def _tail(path: Path) -> str:
    with open(path, "rb") as handle:
        handle.seek(max(0, os.fstat(handle.fileno()).st_size - OUTPUT_TAIL))
        return handle.read().decode("utf-8", "replace")


def run(command: list[str], folder: Path, timeout_s: float, hidden: tuple[Path, ...] = (),
        limits: Limits = Limits()) -> Ran:
    """Run ``command`` in ``folder`` (made writable for it), fenced; wait at most ``timeout_s`` seconds of wall time.

    The command names its files relative to the folder (under bwrap it lies elsewhere, :data:`INSIDE`).
    ``hidden``: folders the child must not see (where bwrap works). Every process the child started has ended
    when this returns.
    """
    _adopt_orphans()
    if _as_root() and (_bwrap() or _nobody_runs_python()):  # nobody passes through ours to its own folder
        os.chmod(folder.parent, 0o711)
        os.chown(folder, NOBODY, NOBODY)
    before = {p.pid for p in psutil.Process().children()}
    processes = _process_allowance(limits)
    prefix = [_bwrap(), *_fence(folder, hidden)] if _bwrap() else []
    output = folder.parent / f"{folder.name}.output"  # beside the folder: the child cannot replace it
    start = time.monotonic()
    with open(output, "wb") as sink:
        process = subprocess.Popen(prefix + command, cwd=folder, env=_environment(INSIDE if prefix else folder),
                                   stdin=subprocess.DEVNULL, stdout=sink, stderr=subprocess.STDOUT,
                                   start_new_session=True, preexec_fn=lambda: _limit(timeout_s, limits, processes))
        try:
            returncode: int | None = process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            returncode = None
        finally:
            _end_all(process, before)
    # bwrap passes the child's exit code on; a signal that ended the child comes back as 128 + the signal.
    if prefix and returncode is not None and returncode > 128:
        returncode = 128 - returncode
    return Ran(returncode, _tail(output), time.monotonic() - start)
