"""Where the arithmetic runs: the torch device, and on a CPU its threads and subnormal floats.

Training on a 2-core machine that JupyterLab and a browser share needs four things torch does not
do by itself: a thread count that leaves other processes' cores alone (:func:`cpu_threads`, and
:class:`CoreWatch` while a run trains), subnormal floats flushed on every worker thread
(:func:`flush_subnormals`), freed memory kept for the next step's tensors (:func:`keep_freed_memory`),
and a measure of how busy the other processes keep the machine (:func:`busy_cores_of_others`). The
measurements behind each are in docs/experiments.md (#thread-choice, #subnormal-flushing, #joint-step-speed).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path

import torch

from tsnvae_lite.limits import cores

DEVICES = ("auto", "cpu", "cuda")  # what training runs on ("cuda:N" names one of several GPUs)


def check_device(name: str) -> None:
    """Raise ValueError unless ``name`` is one of :data:`DEVICES` or "cuda:N"."""
    kind, _, index = str(name).partition(":")
    if kind not in DEVICES or (index and not (kind == "cuda" and index.isdigit())):
        raise ValueError(f"device={name!r}: use auto, cpu, cuda or cuda:N.")


def pick_device(name: str = "auto") -> torch.device:
    """"auto": CUDA when torch sees a GPU, else the CPU; or the device named, if this torch can use it."""
    check_device(name)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name!r}: this torch ({torch.__version__}) sees no CUDA GPU; "
                         f"use --device auto or cpu (the kit trains on a CPU in minutes).")
    return device


def cpu_threads(requested: int = 0) -> int:
    """Torch threads to use: ``requested``, or for 0 the cores other processes leave idle, 1 or 2.

    Two threads that fight another process for the cores are slower than one (docs/experiments.md#thread-choice).
    """
    if not 0 <= requested <= cores():
        raise ValueError(f"threads={requested!r}: this machine has {cores()} cores; give 1 to {cores()}, "
                         f"or 0 to choose.")
    if requested:
        return requested
    idle = cores() - round(busy_cores_of_others())
    return max(1, min(2, idle))


def use_cpu(threads: int = 0) -> int:
    """Set torch up for CPU training: ``cpu_threads(threads)`` threads, subnormal floats flushed, freed memory
    kept. Returns the count."""
    count = cpu_threads(threads)
    torch.set_num_threads(count)
    flush_subnormals(True)
    keep_freed_memory()
    return count


@contextlib.contextmanager
def threads_for(count: int) -> Iterator[None]:
    """Torch on ``count`` threads (subnormals flushed) inside the block, and on its earlier count after it."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    flush_subnormals(True)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def flush_subnormals(on: bool = True) -> None:
    """Flush subnormal floats (below 1.2e-38 in float32) to zero, on this thread and torch's worker threads.

    Subnormals take a slow path through the CPU's arithmetic, and trained weights and gradients drift
    into that range; a value that small is zero to every term of every objective here
    (docs/experiments.md#subnormal-flushing). The flag lives in each thread's control register and
    ``torch.set_flush_denormal`` sets only the caller's, so each OpenMP worker of the runtime torch
    loaded sets its own too, in one parallel region.
    """
    torch.set_flush_denormal(on)
    maps = Path("/proc/self/maps")
    lines = maps.read_text().splitlines() if maps.exists() else []
    loaded = {line.split()[-1] for line in lines if "/libgomp" in line}
    if not loaded:
        return
    import ctypes

    torch_dir = Path(torch.__file__).parent.as_posix()
    runtime = min(loaded, key=lambda path: (torch_dir not in path, path))  # torch's own, if another is loaded too
    each_thread = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(lambda _: torch.set_flush_denormal(on))
    parallel = ctypes.CDLL(runtime).GOMP_parallel
    parallel.argtypes = [type(each_thread), ctypes.c_void_p, ctypes.c_uint, ctypes.c_uint]
    parallel(each_thread, None, torch.get_num_threads(), 0)


MMAP_THRESHOLD_MAX = 32 << 20  # B: glibc's largest M_MMAP_THRESHOLD on 64-bit
TRIM_THRESHOLD = 1 << 30  # B of free memory at the heap's top that glibc keeps rather than hands back


def keep_freed_memory() -> bool:
    """Have glibc's malloc keep freed memory for reuse (returns whether it could: False off glibc).

    A step's large activations are allocated and freed again every step. By default glibc maps large
    ones afresh from the kernel and hands freed memory back, so a step pays a page fault for each page it
    writes into such memory. Served from the heap and kept there, they cost that once
    (docs/experiments.md#joint-step-speed). The arithmetic is unchanged; the process keeps its peak
    memory until it ends.
    """
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError):
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # malloc.h
    return bool(mallopt(m_mmap_threshold, MMAP_THRESHOLD_MAX)) & bool(mallopt(m_trim_threshold, TRIM_THRESHOLD))


def busy_cores_of_others(window_s: float = 0.5) -> float:
    """Cores kept busy by other processes, measured over ``window_s`` from /proc/stat.

    Not the load average: that decays over minutes, so in a notebook that trains models back to back
    it still counts the previous model's training. This process's own CPU time is taken off. Where
    /proc/stat is missing (not Linux), the 1-minute load average stands in.
    """
    try:
        before = _Sample.now()
    except (OSError, ValueError, IndexError):
        return os.getloadavg()[0]
    time.sleep(window_s)
    return _Sample.now().others_since(before)


class _Sample:
    """The machine's busy and total jiffies (/proc/stat), this process's CPU time and the clock, at one moment."""

    def __init__(self, busy: int, total: int, own: float, wall: float) -> None:
        self.busy, self.total, self.own, self.wall = busy, total, own, wall

    @classmethod
    def now(cls) -> "_Sample":
        jiffies = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        idle = jiffies[3] + (jiffies[4] if len(jiffies) > 4 else 0)  # idle + iowait
        return cls(sum(jiffies[:8]) - idle, sum(jiffies[:8]), time.process_time(), time.perf_counter())

    def others_since(self, before: "_Sample") -> float:
        """Cores other processes kept busy between ``before`` and this sample."""
        busy = (os.cpu_count() or 1) * (self.busy - before.busy) / max(self.total - before.total, 1)
        own = (self.own - before.own) / max(self.wall - before.wall, 1e-9)
        return max(0.0, busy - own)


class CoreWatch:
    """Keeps torch's thread count at the cores other processes leave idle while training runs (threads = 0).

    Every ``period_s`` it compares /proc/stat and this process's CPU time with the last look (no
    sleeping), so a process that starts or ends halfway through a run moves training to one thread
    or back to two within a period: two threads beside a busy core are slower than one
    (docs/experiments.md#thread-choice). It switches down above ``down`` busy cores of others and up
    below ``up``, so a process at half a core does not flip it every period. ``changes`` lists
    (step, threads) from the start.
    """

    def __init__(self, step: int = 0, period_s: float = 0.5, down: float = 0.6, up: float = 0.3) -> None:
        self.period_s, self.down, self.up = period_s, down, up
        self.changes = [(step, torch.get_num_threads())]
        try:
            self._last = _Sample.now()
        except (OSError, ValueError, IndexError):  # no /proc/stat (not Linux): the count stays as it is
            self._last = None

    def tick(self, step: int) -> int:
        """Call once a step; returns the thread count for the next step."""
        threads = torch.get_num_threads()
        if self._last is None or time.perf_counter() - self._last.wall < self.period_s:
            return threads
        sample = _Sample.now()
        others = sample.others_since(self._last)
        self._last = sample
        wanted = 1 if others > self.down else (min(2, cores()) if others < self.up else threads)
        if wanted != threads:
            torch.set_num_threads(wanted)
            flush_subnormals(True)  # a new worker thread starts without the flag
            self.changes.append((step, wanted))
        return wanted
