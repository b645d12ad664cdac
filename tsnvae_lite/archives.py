"""The zip archives a user gives the kit (.npz data files, torch checkpoints), judged before anything inflates.

A zip's directory says how many bytes each member inflates to, and an .npy member's header says its dtype
and shape; both are read without inflating the data. So a crafted file (an object array, a header that
declares far more than the file holds, gigabytes of compressed zeros) costs only its headers: the loaders
compare these declarations with their protocol (:func:`npy_members`) and with the memory free now
(:func:`check_memory`) before reading a byte of the arrays.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np

MEMORY_SHARE = 0.5  # of the memory available now, at most, for one file's contents: the work on them needs the rest
MEMORY_FIX = "close other programs, or load it on a machine with more memory"
HEADER_BYTES = 10_000  # an .npy header is at most this long (numpy's own limit for untrusted files)
FORMATS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}


class ArchiveError(ValueError):
    """A member that must not be read. The message names the member and what it declares; ``fix`` is the
    remedy where it is not the loader's own (a legitimate file too large for this machine)."""

    def __init__(self, problem: str, fix: str | None = None) -> None:
        super().__init__(problem)
        self.fix = fix


@dataclass(frozen=True)
class Member:
    """An .npy array in an archive, as its header declares it."""

    name: str  # the member's name less ".npy": the key numpy gives it
    shape: tuple[int, ...]
    dtype: np.dtype

    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * self.dtype.itemsize


def size(nbytes: int) -> str:
    """A byte count for a message: '46.6 GiB'."""
    for unit, scale in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20), ("KiB", 2 ** 10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.1f} {unit}"
    return f"{nbytes} bytes"


def _declared(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> Member:
    name = info.filename
    try:
        with archive.open(info) as stream:  # inflates the first bytes only: numpy reads any length a header declares
            start = io.BytesIO(stream.read(12 + HEADER_BYTES))  # magic (8 bytes), length (4 at most), header
    except (RuntimeError, NotImplementedError) as err:  # zipfile's words for a password or an unknown compression
        raise ArchiveError(f"'{name}' cannot be read ({err})") from None
    try:
        version = np.lib.format.read_magic(start)
        if version not in FORMATS:
            raise ArchiveError(f"'{name}' is an .npy array of format {version[0]}.{version[1]}; the kit writes "
                               f"and reads 1.0 and 2.0")
        shape, _, dtype = FORMATS[version](start, max_header_size=HEADER_BYTES)
    except ArchiveError:
        raise
    except (ValueError, TypeError, SyntaxError) as err:  # numpy's words for a header it cannot parse or too long
        raise ArchiveError(f"'{name}' is not an .npy array ({str(err).splitlines()[0]})") from None
    header = start.tell()
    member = Member(name[:-len(".npy")], tuple(shape), dtype)
    declares = f"'{name}' declares shape {member.shape} of {dtype}"
    if dtype.hasobject:
        raise ArchiveError(f"{declares}: Python objects, which only pickle can load, and the kit never unpickles")
    if any(n < 0 for n in member.shape):
        raise ArchiveError(f"{declares}: a negative length")
    held = max(info.file_size - header, 0)
    if member.nbytes > held:
        raise ArchiveError(f"{declares} ({size(member.nbytes)}), but the archive holds {size(held)} for it: "
                           f"truncated or crafted")
    return member


def npy_members(path: str | os.PathLike | IO[bytes]) -> dict[str, Member]:
    """Each member of the .npz at ``path`` (or in a binary file object) as its .npy header declares it, keyed as
    numpy keys them; nothing else of the arrays is read. A member that is not an .npy array, holds Python objects,
    or declares more bytes than the archive holds for it is an :class:`ArchiveError`; a damaged zip raises what
    zipfile does."""
    with zipfile.ZipFile(path) as archive:
        members = {}
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                raise ArchiveError(f"'{info.filename}' is not an .npy array (corrupt or foreign)")
            member = _declared(archive, info)
            members[member.name] = member  # a repeated name: numpy reads the last one, so judge that one
    return members


def inflated_size(path: str | os.PathLike | IO[bytes]) -> int:
    """The bytes the members of the zip at ``path`` inflate to, as its directory declares them (zipfile reads
    no more than that from a member)."""
    with zipfile.ZipFile(path) as archive:
        return sum(info.file_size for info in archive.infolist())


def _cgroup_room() -> int | None:
    """What this process's cgroup (v2, a container's limit) still lets it allocate, where it sets a limit."""
    try:
        line = next(x for x in Path("/proc/self/cgroup").read_text().splitlines() if x.startswith("0::"))
        folder = Path("/sys/fs/cgroup") / line[3:].lstrip("/")
        limit = (folder / "memory.max").read_text().strip()
        return None if limit == "max" else int(limit) - int((folder / "memory.current").read_text())
    except (OSError, StopIteration, ValueError):
        return None


def available_memory() -> int | None:
    """The bytes of memory this process could allocate now without swapping; None where the system says not."""
    try:
        meminfo = Path("/proc/meminfo").read_text()
        known = [int(line.split()[1]) * 1024 for line in meminfo.splitlines() if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        known = []
    if not known:
        try:
            known = [os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")]
        except (ValueError, OSError, AttributeError):  # not POSIX
            return None
    room = _cgroup_room()
    return min(known + ([room] if room is not None else []))


def check_memory(nbytes: int, what: str) -> None:
    """Raise :class:`ArchiveError` when ``nbytes`` (``what``, e.g. "its arrays") would take more than
    :data:`MEMORY_SHARE` of the memory available now."""
    free = available_memory()
    if free is not None and nbytes > MEMORY_SHARE * free:
        raise ArchiveError(f"{what} declare {size(nbytes)}, more than half of the {size(max(free, 0))} of memory "
                           f"available now", fix=MEMORY_FIX)
