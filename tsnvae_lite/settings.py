"""The kit's config dataclasses as data: rebuilt from a dict (a checkpoint, a JSON file), and their
declared defaults and field comments, which the command line shows as its own defaults and help text
so that each default and unit is stated once, where it is defined.
"""

from __future__ import annotations

import ast
import dataclasses
import io
import tokenize
import typing
from functools import lru_cache
from typing import Any, NamedTuple, TypeVar

from tsnvae_lite import paths

T = TypeVar("T")


class SettingsError(ValueError):
    """Saved settings that this kit cannot rebuild; the message names where they came from and the fix."""


def from_dict(cls: type[T], values: dict[str, Any], source: str) -> T:
    """``cls(**values)``, nested dataclasses and tuples rebuilt; unknown keys are an error naming ``source``.

    One policy everywhere: a key this kit does not know means the file was written by another version
    (or is not the kit's), and silently dropping it would change what the file meant.
    """
    if not isinstance(values, dict):
        raise SettingsError(f"{source}: expected a dict of {cls.__name__} fields, got {type(values).__name__}.")
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise SettingsError(f"{source}: unknown {cls.__name__} settings {unknown}; this kit knows {sorted(known)}. "
                            f"It was written by another version of the kit: make it again with this one.")
    hints = typing.get_type_hints(cls)
    rebuilt = {}
    for name, value in values.items():
        kind = hints[name]
        if dataclasses.is_dataclass(kind) and isinstance(value, dict):
            value = from_dict(kind, value, f"{source}, {name}")
        elif typing.get_origin(kind) is tuple and isinstance(value, list):
            value = tuple(value)
        rebuilt[name] = value
    return cls(**rebuilt)


class Declared(NamedTuple):
    """A config field as its source declares it."""

    default: Any  # the literal default (None where it is not a literal)
    comment: str  # the trailing comment: meaning, symbol, unit


@lru_cache(maxsize=None)
def declared(module: str, cls: str) -> dict[str, Declared]:
    """The fields of dataclass ``cls`` in ``module`` (dotted, under tsnvae_lite) as its source declares them.

    Read from the file, not imported, so the command line can show them without loading torch or MuJoCo.
    """
    source = (paths.ROOT / (module.replace(".", "/") + ".py")).read_text()
    comments = {token.start[0]: token.string.lstrip("# ").strip()
                for token in tokenize.generate_tokens(io.StringIO(source).readline) if token.type == tokenize.COMMENT}
    body = next(node for node in ast.parse(source).body if isinstance(node, ast.ClassDef) and node.name == cls)
    found = {}
    for node in body.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
            try:
                value = ast.literal_eval(node.value)
            except ValueError:
                value = None
            found[node.target.id] = Declared(value, comments.get(node.lineno, ""))
    return found
