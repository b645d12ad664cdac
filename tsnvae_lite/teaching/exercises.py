"""Exercise checks: compare a student's function with the library's reference.

A notebook exercise is a function whose body the student writes. The cell after it runs::

    transition_mean = check(transition_mean)

:func:`check` calls both functions on seeded random inputs and prints one line: passed, or
the first input where they differ with what was expected and what came back. It returns the
function the rest of the notebook should use: the student's when it passed, the reference
otherwise, and it says so, so an unsolved notebook still runs to the end; :mod:`~tsnvae_lite.teaching.mine`
keeps the verdict, so the lesson's trainings and trials run the student's passed functions. Under nbgrader's
autograder (or validator) a failed check also raises :class:`ExerciseFailed`, so the check cell
scores zero; it first puts the reference in the notebook's namespace, so the cells after it run.
"""

from __future__ import annotations

import inspect
import os
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from tsnvae_lite.teaching import mine
from tsnvae_lite.teaching.catalogue import EXERCISES, HIDDEN_SEED, VISIBLE_SEED, Exercise

GRADING = "NBGRADER_EXECUTION"  # nbgrader sets it to "autograde" or "validate" while it runs a notebook


class ExerciseFailed(AssertionError):
    """A check that failed while a notebook is graded; the message is the check's line."""

    def _render_traceback_(self) -> list[str]:  # IPython shows this instead of a traceback
        return [f"ExerciseFailed: {self}"]


def registered() -> dict[str, Exercise]:
    """Every exercise of the catalogue, by name."""
    return {exercise.name: exercise for exercise in EXERCISES}


def get(name: str) -> Exercise:
    exercises = registered()
    if name not in exercises:
        raise KeyError(f"No exercise named {name!r}; known: {', '.join(sorted(exercises))}.")
    return exercises[name]


@dataclass
class Outcome:
    """The result of one check, for graders and tests; ``line`` is what was printed."""

    name: str
    passed: bool
    line: str
    function: Callable[..., Any] = field(repr=False)
    edges: tuple[str, ...] = ()  # "a batch of one: right", one line a named edge case tried


def _short(value: Any) -> str:
    if hasattr(value, "detach"):  # a torch tensor: its numbers, as an array's
        value = value.detach().cpu().numpy()
    text = np.array2string(value, precision=6, threshold=8) if isinstance(value, np.ndarray) else repr(value)
    text = " ".join(text.split())  # one line, however many rows
    return text if len(text) < 120 else text[:117] + "..."


def _fresh(value: Any) -> Any:
    """A copy of one input that the call cannot change for the other: arrays, tensors (a new leaf) and generators."""
    import copy

    if isinstance(value, np.ndarray):
        return np.copy(value)
    if hasattr(value, "get_state") and hasattr(value, "manual_seed"):  # a torch.Generator: the same stream again
        twin = type(value)(device=value.device)
        twin.set_state(value.get_state())
        return twin
    if hasattr(value, "detach"):  # a torch tensor
        return value.detach().clone().requires_grad_(value.requires_grad)
    return copy.deepcopy(value) if isinstance(value, np.random.Generator) else value


def _as_array(value: Any) -> np.ndarray:
    if hasattr(value, "detach"):  # a torch tensor
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=float)


def _compare(expected: Any, got: Any, exercise: Exercise) -> str | None:
    """None when they match, else why not."""
    if isinstance(expected, tuple):
        if not isinstance(got, tuple) or len(got) != len(expected):
            return f"expected a tuple of {len(expected)} values, got {_short(got)}"
        for i, (e, g) in enumerate(zip(expected, got, strict=True)):
            why = _compare(e, g, exercise)
            if why:
                return f"item {i}: {why}"
        return None
    if isinstance(expected, dict):  # a probe's named values
        if not isinstance(got, dict):
            return f"expected a dict with keys {sorted(expected)}, got {_short(got)}"
        for key, value in expected.items():
            why = _compare(value, got.get(key), exercise)
            if why:
                return f"{key}: {why}"
        return None
    if isinstance(expected, bool):  # a property that must hold
        return (None if got is expected or (isinstance(got, (bool, np.bool_)) and bool(got) == expected)
                else "it does not")
    if got is None:
        return f"expected {_short(expected)}, got None"
    try:
        e, g = _as_array(expected), _as_array(got)
    except (TypeError, ValueError):
        return f"expected {_short(expected)}, got {_short(got)} (not a number or array)"
    if e.shape != g.shape:
        return f"expected shape {e.shape}, got shape {g.shape}"
    if not np.allclose(g, e, rtol=exercise.rtol, atol=exercise.atol, equal_nan=True):
        return f"expected {_short(e)}, got {_short(g)}"
    return None


@dataclass(frozen=True)
class Answer:
    """What a function gave on one case: its value (through the exercise's probe), or what it raised."""

    value: Any = None
    raised: str = ""  # "TypeError: message"; empty when it returned
    not_done: bool = False  # it raised NotImplementedError: the exercise's stub, untouched


@dataclass(frozen=True)
class Case:
    """One set of inputs to check on: "case 3 of 20" of a seed, or a named edge case."""

    label: str
    inputs: dict[str, Any]
    edge: bool = False


def case_count(exercise: Exercise, seed: int) -> int:
    """How many cases :func:`cases` yields for ``seed``, without drawing them (some build a model)."""
    return exercise.cases + (len(exercise.edges) if seed == HIDDEN_SEED else 0)


def cases(exercise: Exercise, seed: int) -> Iterator[Case]:
    """The exercise's seeded cases, then, on the held-out seed, its named edge cases: the same on every machine
    and in every process."""
    rng = np.random.default_rng(seed)
    for index in range(exercise.cases):
        yield Case(f"case {index + 1} of {exercise.cases}", exercise.make_inputs(rng))
    for edge in exercise.edges if seed == HIDDEN_SEED else ():
        yield Case(edge.name, edge.make_inputs(np.random.default_rng(seed)), edge=True)


def answer(exercise: Exercise, function: Callable[..., Any], inputs: dict[str, Any]) -> Answer:
    """Call ``function`` on one case (fresh copies of the inputs), catching what it raises."""
    call = exercise.probe or (lambda f, kwargs: f(**kwargs))
    try:
        return Answer(call(function, {k: _fresh(v) for k, v in inputs.items()}))
    except NotImplementedError:
        return Answer(not_done=True)
    except Exception as err:  # a student's bug: report it, keep the lesson going
        return Answer(raised=f"{type(err).__name__}: {err}")


def _verdict(exercise: Exercise, case: Case, got: Answer) -> str | None:
    """None when ``got`` is right for ``case``, else why not; the reference is computed here."""
    if got.raised:
        return f"raised {got.raised}"
    call = exercise.probe or (lambda f, kwargs: f(**kwargs))
    reference = exercise.reference_function()
    expected = exercise.expected if exercise.expected is not None else \
        exercise.measure(case.inputs, call(reference, {k: _fresh(v) for k, v in case.inputs.items()}))
    try:
        return _compare(expected, exercise.measure(case.inputs, got.value), exercise)
    except Exception as err:  # the measure refused the answer (an untrainable model, a foreign shape)
        return f"raised {type(err).__name__}: {err}"


def judge(exercise: Exercise, seed: int, answers: Iterable[Answer]) -> Outcome:
    """Compare the answers to ``seed``'s cases with the reference, computed here: the seeded cases up to the
    first that differs, then every edge case, each with its own line in :attr:`Outcome.edges`.

    The answers may come from another process (grading): nothing of the student's runs here.
    """
    reference = exercise.reference_function()
    wrong, edges = "", []
    for case, got in zip(cases(exercise, seed), answers, strict=True):
        if got.not_done:
            line = (f"[not done] {exercise.name}: not implemented yet. The rest of this notebook uses the "
                    f"library's reference, {exercise.reference}.")
            return Outcome(exercise.name, False, line, reference)
        if wrong and not case.edge:
            continue
        why = _verdict(exercise, case, got)
        if case.edge:
            edges.append(f"{case.label}: {'right' if why is None else 'wrong, ' + why}")
        if why and not wrong:
            args = ", ".join(f"{k}={_short(v)}" for k, v in case.inputs.items()
                             if not hasattr(v, "manual_seed") and not hasattr(v, "parameters"))
            wrong = f"{'the edge case ' if case.edge else ''}{case.label} ({args}): {why}"
    if wrong:
        hint = f" Hint: {exercise.hint}" if exercise.hint else ""
        line = (f"[wrong] {exercise.name}: {wrong}.{hint} The rest of this notebook uses the reference, "
                f"{exercise.reference}.")
        return Outcome(exercise.name, False, line, reference, tuple(edges))
    also = f" and {len(edges)} edge case{'s' * (len(edges) > 1)}" if edges else ""
    line = f"[passed] {exercise.name}: matches the reference on {exercise.cases} seeded cases (seed {seed}){also}."
    return Outcome(exercise.name, True, line, reference, tuple(edges))


def evaluate(function: Callable[..., Any], name: str | None = None, seed: int = VISIBLE_SEED) -> Outcome:
    """Check ``function`` against the reference of exercise ``name`` without printing."""
    exercise = get(name or function.__name__)
    if function is exercise.reference_function():
        line = (f"[not yours] {exercise.name}: this is the library's reference, {exercise.reference}, not a function "
                f"of yours (its own check did not pass, so the notebook went on with the reference).")
        return Outcome(exercise.name, False, line, function)
    outcome = judge(exercise, seed, (answer(exercise, function, case.inputs) for case in cases(exercise, seed)))
    return replace(outcome, function=function if outcome.passed else outcome.function)


def check(function: Callable[..., Any], name: str | None = None, seed: int = VISIBLE_SEED,
          hidden: bool = False) -> Callable[..., Any]:
    """Print one line on ``function`` and return the function the notebook should go on with.

    ``hidden`` checks on the held-out cases (:data:`HIDDEN_SEED`) that only graders run.
    """
    outcome = evaluate(function, name, HIDDEN_SEED if hidden else seed)
    line = outcome.line.replace(f"(seed {HIDDEN_SEED})", "(held-out cases)") if hidden else outcome.line
    print("\n    ".join([line, *outcome.edges]))
    mine.record(get(outcome.name).function_name, function, outcome.passed)
    if not outcome.passed and os.environ.get(GRADING):
        # the cells after run on
        inspect.currentframe().f_back.f_globals[get(outcome.name).function_name] = outcome.function
        raise ExerciseFailed(line)  # and a later check given this reference fails too: no points for it
    return outcome.function
