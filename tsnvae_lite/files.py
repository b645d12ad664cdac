"""Writing files so that nothing the user made is lost: checked outputs, a temporary file, then a rename.

An interrupted write (Ctrl-C, a full disk, a killed kernel) leaves the old file as it was, never
half a file; a killed process's temporary file is removed by the next write to the same target. A
write the system refuses (a full disk, a name too long, no permission) is an :class:`OutputError` of one
line with the path, the errno and the remedy (:func:`describe`). :func:`check_outputs` runs before a
command does any work: an output is never one of its inputs, can be written, and does not replace a
file of another kind.
"""

from __future__ import annotations

import errno
import glob
import json
import math
import os
import tempfile
import time
import zipfile
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO, Any, Iterable, Iterator

KINDS = ("npz", "json", "html", "png", "md", "csv", "checkpoint", "run")  # what an output holds; run: a folder
NAME_BYTES = 255  # the longest file or folder name that Linux's and macOS's file systems take
TEMP_NAME = 48  # characters of the target's name in its temporary file's, so that both names fit NAME_BYTES
OTHER_DISK = "free space on that disk, or give a path on another"
REMEDIES = {errno.ENOSPC: OTHER_DISK, errno.EDQUOT: OTHER_DISK,
            errno.EFBIG: "the file would pass the largest size this system allows a file (see `ulimit -f`) or that "
                         "disk's file system takes; raise that limit, or give a path on another disk",
            errno.ENAMETOOLONG: f"shorten it: each folder or file name at most {NAME_BYTES} bytes",
            errno.EACCES: "give a path you may use, or change its permissions",
            errno.EPERM: "give a path you may use, or change its permissions",
            errno.EROFS: "that disk is read-only; give a path on a writable one"}


class OutputError(ValueError):
    """An output that must not or cannot be written; the message names the path and the fix."""


def shown(path: str | os.PathLike) -> str:
    """``path`` for a message: a name longer than any file system takes is cut to its start and its length."""
    parts = Path(path).parts
    if all(len(os.fsencode(part)) <= NAME_BYTES for part in parts):
        return os.fspath(path)
    return str(Path(*(part if len(os.fsencode(part)) <= NAME_BYTES
                      else f"{part[:16]}...({len(os.fsencode(part))} bytes)" for part in parts)))


def describe(err: OSError, path: str | os.PathLike, what: str, fix: str) -> str:
    """One line for the system's refusal ``err`` with ``path``: the path and ``what`` befell it ("not written"),
    the system's words and errno, and the remedy for that errno (``fix`` for one without a known remedy)."""
    code = f"{errno.errorcode.get(err.errno, 'errno')}, errno {err.errno}" if err.errno else type(err).__name__
    named = Path(os.fsdecode(err.filename)) if err.filename is not None else Path(path)
    temporary = named.name.startswith(f".{Path(path).name[:TEMP_NAME]}.")  # atomic_open's, for ``path``
    where = f" at {shown(named)}" if named != Path(path) and not temporary else ""
    return f"{shown(path)}: {what}: {err.strerror or err} ({code}){where}; {REMEDIES.get(err.errno, fix)}"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that killed processes left beside ``path``; returns them."""
    path = Path(path)
    removed = []
    stem = path.name[:TEMP_NAME]
    for tmp in path.parent.glob(f".{glob.escape(stem)}.*.tmp") if path.parent.is_dir() else ():
        pid = tmp.name[len(stem) + 2:].split(".", 1)[0]
        if not (pid.isdigit() and _alive(int(pid))):  # no pid in the name: an older kit's, also stale
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file in ``path``'s folder; on success it is synced to disk and replaces ``path``,
    on error it is removed. The system's refusal (OSError) is an :class:`OutputError` naming path and errno."""
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:TEMP_NAME]}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())  # the data on disk before the name points at it
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; the result is as readable as any file
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            with suppress(OSError):
                os.unlink(tmp)
        if isinstance(err, OSError):
            raise OutputError(describe(err, path, "not written", "check that disk, then run the same command again")
                              + "; a file there before is as it was") from None
        raise


_HELD: set[tuple[Path, int]] = set()  # (lock file, thread) this process holds: a second flock of one would wait forever


def _this_process() -> str:
    """This process in a few words, written in the lock it holds so that the one that comes next can name it."""
    import shlex
    import sys
    import time

    program = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python"
    if program == "__main__.py":  # `python -m PACKAGE`
        program = f"python -m {Path(sys.argv[0]).parent.name}"
    command = " ".join([program, *map(shlex.quote, sys.argv[1:])])
    command = command if len(command) <= 200 else command[:197] + "..."
    return f"process {os.getpid()} ({command}, since {time.strftime('%H:%M')})"


def _holder(lock: Path) -> str:
    """Who holds ``lock``, as its holder wrote it; "another process" while the name there is of a dead one
    (the holder has just taken over a killed process's lock and not yet written its own)."""
    text = lock.read_text().strip()
    pid = text.split(" ", 2)[1] if text.startswith("process ") else ""
    return text if pid.isdigit() and _alive(int(pid)) else "another process"


@contextmanager
def one_at_a_time(folder: str | os.PathLike, refusal: str | None = None) -> Iterator[None]:
    """Hold a lock named after ``folder`` (``.NAME.lock`` beside it) for the block: processes that would fill
    the same folder take turns, and the later one finds the work done.

    The lock is the system's (flock): it is dropped when its holder ends, however it ends (killed, a kernel
    restarted), so a dead process's lock never blocks; the next one takes it at once. The holder writes its
    pid and command into the lock file, so the one that comes next says whom it waits for. With ``refusal``
    (the fix to tell), the next one is refused at once instead: an OutputError naming the folder, the holder
    and the fix. The same thread taking the same folder again is a RuntimeError, not a wait on itself that
    never ends.
    """
    import fcntl
    import threading

    folder = Path(folder)
    real = folder.resolve()  # two spellings of one folder share its lock
    real.parent.mkdir(parents=True, exist_ok=True)
    path = real.parent / f".{real.name}.lock"
    mine = (path, threading.get_ident())
    if mine in _HELD:
        raise RuntimeError(f"{folder}: this thread holds it already; the step inside must not take it again.")
    with open(path, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(path)
            for _ in range(40):  # a holder names itself just after it takes the lock: give it a moment to
                if holder != "another process":
                    break
                time.sleep(0.05)
                holder = _holder(path)
            if refusal is not None:
                raise OutputError(f"{folder}: {holder} is writing it; {refusal}.") from None
            print(f"{folder}: {holder} is making it; waiting for it to finish", flush=True)
            fcntl.flock(lock, fcntl.LOCK_EX)
        _HELD.add(mine)
        try:
            lock.truncate(0)
            lock.write(_this_process())
            lock.flush()
            yield
        finally:
            _HELD.discard(mine)
            lock.truncate(0)  # no holder named once it is free
            fcntl.flock(lock, fcntl.LOCK_UN)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    with atomic_open(path, "w") as handle:
        handle.write(text)
    return Path(path)


def _non_finite(values: Any, where: str = "") -> str | None:
    """The first NaN or infinite number in ``values`` (nested dicts and lists), as 'key: value'."""
    if isinstance(values, float) and not math.isfinite(values):
        return f"{where or 'value'}: {values}"
    items = (values.items() if isinstance(values, dict)
             else enumerate(values) if isinstance(values, (list, tuple)) else ())
    for key, value in items:
        found = _non_finite(value, f"{where}.{key}" if where else str(key))
        if found:
            return found
    return None


def write_json(path: str | os.PathLike, values: Any) -> Path:
    """Write ``values`` as indented, strict JSON to ``path`` atomically; a NaN or infinity is an error."""
    bad = _non_finite(values)
    if bad:
        raise ValueError(f"{path}: not written, {bad} is not a number JSON can hold; the computation that made it "
                         f"failed (a diverged training, or data with NaN).")
    return write_text(path, json.dumps(values, indent=1, allow_nan=False) + "\n")


def read_json(path: str | os.PathLike, fix: str) -> Any:
    """The JSON in ``path``; a missing or damaged file is a ValueError naming it and ``fix``."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file; {fix}.") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: not readable JSON ({type(err).__name__}); {fix}.") from None


def savefig(figure, path: str | os.PathLike, **kwargs) -> Path:
    """Save a matplotlib figure as PNG atomically."""
    with atomic_open(path) as handle:
        figure.savefig(handle, format="png", **kwargs)
    return Path(path)


# ---------------------------------------------------------------- outputs checked before the work

def _holds(path: Path, kind: str) -> bool:
    """Whether the existing file ``path`` holds ``kind`` (so writing that kind over it replaces like by like)."""
    try:
        with path.open("rb") as handle:
            head = handle.read(512)
    except OSError:
        return False
    if kind == "checkpoint":
        return zipfile.is_zipfile(path)  # torch.save's format
    if kind == "npz":  # a damaged data file is still one
        return path.suffix == ".npz" or zipfile.is_zipfile(path)
    if kind == "json":
        try:
            json.loads(path.read_text())
            return True
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return False
    if kind == "html":
        return head.lstrip().lower().startswith((b"<!doctype html", b"<html"))
    if kind == "png":
        return head.startswith(b"\x89PNG\r\n\x1a\n")
    if kind in ("md", "csv"):
        try:
            head.decode()
            return True
        except UnicodeDecodeError:
            return False
    return False


def _writable_folder(folder: Path, output: str) -> None:
    """Raise OutputError unless files can be made in ``folder`` (or in the folders that would hold it)."""
    existing = folder
    while not existing.exists():
        if existing.is_symlink():
            raise OutputError(f"{output}: {existing} is a broken link; give another path.")
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{output}: {existing} is a file, not a folder; give a path in a folder.")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as err:
        raise OutputError(f"{output}: cannot write in {existing} ({err.strerror or type(err).__name__}); "
                          f"give a path in a writable folder.") from None


def check_outputs(outputs: Iterable[tuple[str | os.PathLike, str]], inputs: Iterable[str | os.PathLike] = (),
                  force: bool = False) -> None:
    """Before any work: refuse outputs that cannot be written or would destroy something.

    ``outputs`` are (path, kind) pairs, kind one of :data:`KINDS` (a "run" folder: list the files it
    gets too). An output
    equal to an input (symlinks and hard links followed) is refused; so are folders, paths under a
    file, unwritable places and an existing file of another kind. An existing data file (npz) is
    replaced only with ``force``.
    """
    given = [Path(p) for p in inputs if str(p)]
    for raw, kind in outputs:
        if kind not in KINDS:
            raise ValueError(f"kind={kind!r}: one of {KINDS}.")
        if not str(raw).strip():
            raise OutputError("an empty output path; give a file name.")
        try:
            _check_output(raw, kind, given, force)
        except OSError as err:  # the system refuses even to look (a name too long, a folder it may not enter)
            raise OutputError(describe(err, raw, "not usable as an output", "give another path") + ".") from None


def _check_output(raw: str | os.PathLike, kind: str, given: list[Path], force: bool) -> None:
    path = Path(raw).expanduser()
    target = path.resolve()
    for source in given:
        try:
            same = source.resolve() == target or (source.exists() and path.exists() and os.path.samefile(source, path))
        except OSError:  # an input the system cannot look up is not this output; its reader names the problem
            same = False
        if same:
            raise OutputError(f"{raw}: this output is also an input ({source}); writing it would destroy "
                              f"the input. Give another output path.")
    if kind == "run":
        if path.exists() and not path.is_dir():
            raise OutputError(f"{raw}: a file, and a run needs a folder; give another --out.")
        _writable_folder(path if path.is_dir() else path.parent, str(raw))
        return
    if path.is_dir():
        raise OutputError(f"{raw}: a folder; give a file name ({kind}).")
    _writable_folder(path.parent, str(raw))
    if path.exists():
        if not _holds(path, kind):
            raise OutputError(f"{raw}: exists and is not a {kind} file; it is not replaced. Give another path, "
                              f"or move that file away.")
        if kind == "npz" and not force:
            raise OutputError(f"{raw}: a data file exists there; add --force to replace it, or give another --out.")
