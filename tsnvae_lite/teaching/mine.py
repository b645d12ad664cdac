"""The student's own pipeline: each exercise's function as the check left it, for the lesson's later cells.

:func:`tsnvae_lite.teaching.check` records here what it judged: the student's function when it
passed, else nothing (the library's reference stands in). The lessons then build on :func:`use`
(the function a cell should call) and, for trainings and trials that run inside the library,
:func:`installed`, which puts the student's passed functions where the library looks them up, for
the duration of a ``with`` block. :func:`whose` and :func:`line` say which is in use, so a student
always knows whether a figure came from their code.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import inspect
from typing import Any, Callable, Iterator

from tsnvae_lite.teaching.catalogue import EXERCISES

_PASSED: dict[str, Callable[..., Any]] = {}  # notebook function name -> the student's function, as last passed


def record(name: str, function: Callable[..., Any], passed: bool) -> None:
    """The check's verdict on the student's ``name``: their function is used from now on only if it passed."""
    if passed:
        _PASSED[name] = function
    else:
        _PASSED.pop(name, None)


def forget() -> None:
    """Back to the library's references everywhere (a fresh kernel's state)."""
    _PASSED.clear()


def _reference(name: str) -> tuple[Any, str]:
    """(module, attribute) where the library keeps the reference of the exercise checking function ``name``."""
    module, _, attribute = next(e for e in EXERCISES if e.name == name).reference.partition(":")
    return importlib.import_module(module), attribute


def is_yours(name: str) -> bool:
    return name in _PASSED


def use(name: str) -> Callable[..., Any]:
    """The function the lesson goes on with: the student's ``name`` if its check passed, else the library's."""
    if name in _PASSED:
        return _PASSED[name]
    module, attribute = _reference(name)
    return getattr(module, attribute)


def whose(name: str) -> str:
    return f"your {name}" if name in _PASSED else f"the library's {name}"


def line(names: tuple[str, ...] | list[str]) -> str:
    """"your shade and the library's surface_normals": which functions a result was computed with."""
    parts = [whose(name) for name in names]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def fingerprint(names: tuple[str, ...] | list[str]) -> str:
    """A digest of the student's functions among ``names`` (their source), "" when all are the library's: what a
    kept run trained with the student's code is named by, so that changed code trains again."""
    yours = [name for name in names if name in _PASSED]
    if not yours:
        return ""
    digest = hashlib.sha1()
    for name in sorted(yours):
        function = _PASSED[name]
        try:
            source = inspect.getsource(function)
        except (OSError, TypeError):  # defined where no source is kept: its bytecode and constants
            code = function.__code__
            source = repr((code.co_code, code.co_consts, code.co_names))
        digest.update(f"{name}\0{source}\0".encode())
    return digest.hexdigest()[:8]


@contextlib.contextmanager
def installed(names: tuple[str, ...] | list[str]) -> Iterator[list[str]]:
    """Within the block, the library calls the student's passed functions among ``names`` in place of its own
    references (trainings and trials run inside the library); yields the names that are the student's."""
    swapped = []
    try:
        for name in names:
            if name in _PASSED:
                module, attribute = _reference(name)
                swapped.append((module, attribute, getattr(module, attribute)))
                setattr(module, attribute, _PASSED[name])
        yield [name for name in names if name in _PASSED]
    finally:
        for module, attribute, reference in reversed(swapped):
            setattr(module, attribute, reference)
