"""The child's side of grading: run one submitted function on an exercise's cases, write what it returned.

``python -m tsnvae_lite.teaching.submission REQUEST.json`` (run by :mod:`tsnvae_lite.teaching.grading` inside
:mod:`tsnvae_lite.teaching.sandbox`) defines the student's cell, calls the function on every case of each
seed asked for, and writes the values as data: ``answers.json`` (their structure) and ``answers.npz``
(their arrays), beside the request. It judges nothing: the grader, in another process that never runs
the student's code, reads these back without pickle and compares them with the reference it computes
itself. A student who forges this file can only claim values, and values are what is checked. While
the student's code runs, the exercise's own reference is hidden in its module, so that the function
cannot simply hand it on.
"""

from __future__ import annotations

import importlib
import json
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np

from tsnvae_lite import files

ANSWERS, ARRAYS = "answers.json", "answers.npz"
MAX_ANSWER_BYTES = 48 << 20  # what the grader reads back at most (the sandbox caps a child's files at 64 MB)


def encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` as a JSON tree; its numbers and arrays go to ``arrays`` (torch tensors as numpy)."""
    if value is None or isinstance(value, (bool, str)):
        return {"kind": "plain", "value": value}
    if isinstance(value, (tuple, list)):
        return {"kind": type(value).__name__, "items": [encode(v, arrays) for v in value]}
    if isinstance(value, dict):
        return {"kind": "dict", "items": [[str(k), encode(v, arrays)] for k, v in value.items()]}
    if hasattr(value, "detach") and hasattr(value, "numpy"):  # a torch tensor
        value = value.detach().cpu().numpy()
    if isinstance(value, (int, float, complex, np.number, np.bool_, np.ndarray)):
        array = np.asarray(value)
        if array.dtype.hasobject:
            return {"kind": "other", "repr": repr(value)[:200]}
        key = f"a{len(arrays)}"
        arrays[key] = array
        return {"kind": "array", "key": key, "scalar": array.ndim == 0 and not isinstance(value, np.ndarray)}
    return {"kind": "other", "repr": f"{type(value).__name__}: {repr(value)[:200]}"}


class Foreign:
    """A value that was neither a number, an array nor a container: only its description crosses over."""

    def __init__(self, description: str):
        self.description = description

    def __repr__(self) -> str:
        return f"<{self.description}>"


def decode(tree: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The value :func:`encode` wrote; raises ValueError on a tree it could not have written."""
    if not isinstance(tree, dict):
        raise ValueError("an answer that is not a tree")
    kind = tree.get("kind")
    if kind == "plain" and (tree.get("value") is None or isinstance(tree.get("value"), (bool, str))):
        return tree["value"]
    if kind in ("tuple", "list") and isinstance(tree.get("items"), list):
        items = [decode(v, arrays) for v in tree["items"]]
        return tuple(items) if kind == "tuple" else items
    if kind == "dict" and isinstance(tree.get("items"), list):
        return {str(k): decode(v, arrays) for k, v in tree["items"]}
    if kind == "array" and tree.get("key") in arrays:
        array = arrays[tree["key"]]
        return array.item() if tree.get("scalar") else array
    if kind == "other":
        return Foreign(str(tree.get("repr"))[:300])
    raise ValueError(f"an answer of unknown kind {str(kind)[:40]!r}")


def _hide(reference: str) -> None:
    """Replace the exercise's reference in its module by a function that refuses, for the student's code."""
    module, _, attr = reference.partition(":")

    def hidden(*args: Any, **kwargs: Any) -> Any:
        raise PermissionError(f"{reference} is not available while your {attr} is graded: write your own.")

    setattr(importlib.import_module(module), attr, hidden)


def main(request_path: str) -> int:
    from tsnvae_lite.teaching import exercises

    request = json.loads(Path(request_path).read_text())
    exercise = exercises.get(request["name"])
    out = Path(request_path).parent
    _hide(exercise.reference)
    # Python ignores it: a write past the limit ends us, and the grader says so
    signal.signal(signal.SIGXFSZ, signal.SIG_DFL)
    namespace: dict = {"__name__": "__submission__"}
    report: dict = {"defined": "", "answers": {}}
    arrays: dict[str, np.ndarray] = {}
    try:
        exec(compile(request["code"], "<submission>", "exec"), namespace)  # noqa: S102 (the point of grading)
        function = namespace[exercise.function_name]
    except Exception as err:  # the student's cell: any failure is an outcome
        report["defined"] = f"its cell raised {type(err).__name__}: {str(err)[:300]}"
    else:
        for seed in request["seeds"]:
            report["answers"][str(seed)] = [
                {"value": encode(a.value, arrays), "raised": a.raised[:500], "not_done": a.not_done}
                for a in (exercises.answer(exercise, function, case.inputs)
                          for case in exercises.cases(exercise, seed))]
    with files.atomic_open(out / ARRAYS) as handle:
        np.savez(handle, **arrays)
    files.write_text(out / ANSWERS, json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
