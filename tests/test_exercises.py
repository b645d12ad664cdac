import re

import nbformat
import numpy as np
import pytest

from tsnvae_lite import paths
from tsnvae_lite.teaching import exercises, notebooks
from tsnvae_lite.teaching.exercises import evaluate

SOLUTIONS = sorted(paths.SOLUTIONS.glob("*.ipynb"))


def _solution_functions() -> dict[str, object]:
    """Every function defined in a solution cell, by name (exercise cells import what they use)."""
    found = {}
    for path in SOLUTIONS:
        for index, cell in enumerate(nbformat.read(path, as_version=4).cells):
            if cell.cell_type == "code" and notebooks.BEGIN in cell.source:
                namespace: dict = {}
                try:
                    exec(compile(cell.source, f"{path.name} cell {index}", "exec"), namespace)
                except NameError as err:  # graders run exercise cells on their own
                    raise AssertionError(f"{path.name} cell {index}: {err}; an exercise cell must import "
                                         f"what it uses") from err
                for name in re.findall(r"^def (\w+)\(", cell.source, flags=re.M):
                    found[name] = namespace[name]
    return found


def test_every_exercise_is_in_a_solution_notebook():
    missing = set(exercises.registered()) - set(_solution_functions())
    assert not missing, f"registered exercises with no solution cell: {sorted(missing)}"


@pytest.mark.parametrize("name, function", sorted(_solution_functions().items()))
def test_reference_solutions_pass_their_checks(name, function):
    outcome = evaluate(function, name)
    assert outcome.passed, outcome.line
    assert outcome.function is function


def _wrong(x, u, dt):
    return x - dt * u


def test_a_wrong_answer_names_the_case_the_expected_and_the_value(capsys):
    use = exercises.check(_wrong, "transition_mean")
    line = capsys.readouterr().out.strip()
    assert line.startswith("[wrong] transition_mean: case 1 of 20 (x=")
    assert "expected [[" in line and "got [[" in line
    assert "uses the reference" in line
    assert use is exercises.get("transition_mean").reference_function()


def test_an_unsolved_exercise_falls_back_to_the_reference(capsys):
    def transition_mean(x, u, dt):
        raise NotImplementedError()

    use = exercises.check(transition_mean)
    assert capsys.readouterr().out.startswith("[not done] transition_mean")
    x, u = np.zeros((1, 2)), np.ones((1, 2))
    assert np.allclose(use(x, u, 0.5), 0.5)


def test_a_crash_and_a_wrong_shape_are_reported():
    crash = evaluate(lambda x, u, dt: x @ np.eye(3), "transition_mean")
    assert not crash.passed and "raised ValueError" in crash.line
    shape = evaluate(lambda x, u, dt: (x + dt * u).ravel(), "transition_mean")
    assert not shape.passed and "expected shape (" in shape.line


def test_the_check_is_seeded():
    assert evaluate(_wrong, "transition_mean", seed=3).line == evaluate(_wrong, "transition_mean", seed=3).line
    assert evaluate(_wrong, "transition_mean", seed=3).line != evaluate(_wrong, "transition_mean", seed=4).line


def test_an_unknown_exercise_lists_the_known_ones():
    with pytest.raises(KeyError, match="transition_mean"):
        exercises.get("no_such_exercise")


def test_a_draw_that_blocks_the_gradient_fails_and_says_which():
    import torch

    def rsample(mean, std, generator=None):  # the right numbers, but no gradient to the std
        return mean + std.detach() * torch.randn(mean.shape, generator=generator, dtype=mean.dtype)

    outcome = evaluate(rsample)
    assert not outcome.passed and "its gradient with respect to the std" in outcome.line


@pytest.mark.parametrize("exercise", exercises.EXERCISES, ids=lambda e: e.name)
def test_every_unsolved_exercise_fails_its_check(exercise):
    def unsolved(**kwargs):
        raise NotImplementedError

    assert not evaluate(unsolved, exercise.name).passed

