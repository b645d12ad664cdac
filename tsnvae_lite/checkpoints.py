"""Checkpoints: written atomically, read without pickle, one policy for a file that is not what it should be.

A checkpoint is a dict of tensors, numbers and strings with a ``format`` and a ``format_version``,
so it loads with ``torch.load(weights_only=True)``, once its zip directory shows it fits in memory
(:mod:`tsnvae_lite.archives`). World models (:mod:`tsnvae_lite.train`) and the
CFIL baselines (:mod:`tsnvae_lite.baselines.cfil`) each have their own format.
"""

from __future__ import annotations

import io
import os
import pickle
import zipfile
from pathlib import Path

import torch

from tsnvae_lite import archives, files

CHECKPOINT = "checkpoint.pt"  # the file's name inside a run folder
METRICS = "metrics.json"  # the run's figures on validation data, beside its checkpoint


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and the fix."""


def locate(path: str | os.PathLike) -> Path:
    """A run folder's checkpoint, or ``path`` itself if it is a file."""
    path = Path(path)
    try:
        return path / CHECKPOINT if path.is_dir() else path
    except OSError:  # the system refuses to look (e.g. a name too long): its reader says so, with the errno
        return path


def _load(path: Path, device: torch.device | str, fix: str) -> object:
    """The contents of the checkpoint at ``path``, once its zip directory shows they fit in memory."""
    try:
        archives.check_memory(archives.inflated_size(path), "its members")  # not a zip: torch.save never wrote it
        return torch.load(path, map_location=device, weights_only=True)
    except archives.ArchiveError as err:
        raise CheckpointError(f"{path}: {err}; {err.fix}.") from None
    except MemoryError:
        raise CheckpointError(f"{path}: does not fit in the memory available now; {archives.MEMORY_FIX}.") from None
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError) as err:
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(err).__name__}); it is damaged or not "
                              f"the kit's: {fix}.") from None
    except OSError as err:
        raise CheckpointError(files.describe(err, path, "not read", fix) + ".") from None


def method_of(folder: str | os.PathLike) -> str | None:
    """The Table I method whose checkpoint the run folder ``folder`` holds; None if it holds none."""
    path = Path(folder) / CHECKPOINT
    if not path.is_file():
        return None
    fix = "move it away, or give another --out"
    state = _load(path, "cpu", fix)
    if isinstance(state, dict):
        config = state.get("model_config")
        variant = config.get("variant") if isinstance(config, dict) else state.get("variant")
        if isinstance(variant, str):
            return variant
    raise CheckpointError(f"{path}: not a checkpoint of the kit; {fix}.")


def claim(folder: str | os.PathLike, method: str) -> None:
    """Refuse to train ``method`` into a run folder that holds another method's run."""
    found = method_of(folder)
    if found not in (None, method):
        raise CheckpointError(f"{folder}: holds a {found} run, and training {method} there would replace it; "
                              f"give another --out, or delete that folder first.")


def mark_stale(folder: str | os.PathLike, reason: str) -> None:
    """Keep a run's metrics.json honest when its checkpoint changed without a new measurement: its old
    values move under "measured_before", beside "stale" (``reason``), so no reader takes them for the
    new checkpoint's."""
    path = Path(folder) / METRICS
    if not path.is_file():
        return
    old = files.read_json(path, "delete it; train again with --val to measure the run")
    old = old.get("measured_before", old) if isinstance(old, dict) else old
    files.write_json(path, {"stale": reason, "measured_before": old})


def write(path: str | os.PathLike, state: dict) -> Path:
    """Save ``state`` to ``path`` atomically: a temporary file in the same folder, then a rename."""
    buffer = io.BytesIO()
    torch.save(state, buffer)  # in memory: torch's writer would bury the disk's refusal in a RuntimeError
    with files.atomic_open(path) as handle:
        handle.write(buffer.getbuffer())
    return Path(path)


def read(path: str | os.PathLike, format: str, version: int, fix: str,
         device: torch.device | str = "cpu") -> dict:
    """The contents of the ``format`` ``version`` checkpoint at ``path`` (a file or a run folder).

    ``fix`` says how to make one (e.g. the command that trains it). A missing, damaged or foreign
    file, or another version, is a :class:`CheckpointError` (FileNotFoundError for a missing one).
    """
    path = locate(path)
    try:
        found = path.is_file()
    except OSError as err:  # e.g. a name too long: the system refuses to look
        raise CheckpointError(files.describe(err, path, "not read", fix) + ".") from None
    if not found:
        raise FileNotFoundError(f"{path}: no checkpoint there; {fix}.")
    state = _load(path, device, fix)
    found = state.get("format") if isinstance(state, dict) else type(state).__name__
    if found != format:
        raise CheckpointError(f"{path}: a {found!r} file, not a {format!r} checkpoint; {fix}.")
    if state.get("format_version") != version:
        raise CheckpointError(f"{path}: {format} version {state.get('format_version')!r}, and this kit reads "
                              f"version {version}; {fix}.")
    return state
