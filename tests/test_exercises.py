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
            if cell.cell_type == "code" and (notebooks.BEGIN in cell.source or notebooks.BEGIN_FIX in cell.source):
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
    missing = {e.function_name for e in exercises.EXERCISES} - set(_solution_functions())
    assert not missing, f"registered exercises with no solution cell: {sorted(missing)}"


@pytest.mark.parametrize("exercise", exercises.EXERCISES, ids=lambda e: e.name)
def test_reference_solutions_pass_their_checks(exercise):
    function = _solution_functions()[exercise.function_name]
    outcome = evaluate(function, exercise.name)
    assert outcome.passed, outcome.line
    assert outcome.function is function


def test_every_lesson_has_two_checked_exercises_the_catalogue_24_and_at_most_a_third_transcribe():
    from tsnvae_lite.teaching.catalogue import KINDS
    from tsnvae_lite.teaching.lessons import LESSONS

    per_lesson = {lesson.stem: sum(e.lesson == lesson.stem for e in exercises.EXERCISES) for lesson in LESSONS[1:]}
    assert min(per_lesson.values()) >= 2 and len(exercises.EXERCISES) >= 24, per_lesson
    assert {e.kind for e in exercises.EXERCISES} <= set(KINDS)
    transcribed = [e.name for e in exercises.EXERCISES if e.kind == "transcribe"]
    assert 3 * len(transcribed) <= len(exercises.EXERCISES), transcribed
    assert sum(e.kind == "derive" for e in exercises.EXERCISES) >= 3


def test_the_guide_lists_every_exercise_with_its_kind():
    from tsnvae_lite.teaching import catalogue, guide

    assert guide.section("exercises") == catalogue.exercise_table(), "run `python -m tsnvae_lite notebooks build`"


def test_the_planted_bug_fails_its_check_and_says_what_it_did_to_the_latent():
    source = next(c.source for c in nbformat.read(paths.NOTEBOOKS / "04_sigma_x_failure.ipynb", as_version=4).cells
                  if c.cell_type == "code" and "def debugged_lx(" in c.source)  # what students get
    namespace: dict = {}
    exec(source, namespace)
    outcome = evaluate(namespace["debugged_lx"])
    assert not outcome.passed
    assert "held-out latent has r = [" in outcome.line and "slope = [" in outcome.line, outcome.line


def test_a_loss_that_matches_on_batches_but_not_in_kind_is_caught():
    from tsnvae_lite.models import tsnvae

    def ts_nvae_lx(model, batch, posterior, noise):  # the image term of the posterior's draw instead of the prior's
        terms = tsnvae.lx(model, batch, posterior, noise)
        return {"nll": model.camera_nll(batch.camera[:, 1:], posterior[0][:, 1:]).sum(1).mean(), "kl": terms["kl"]}

    outcome = evaluate(ts_nvae_lx)
    assert not outcome.passed and outcome.line.startswith("[wrong] ts_nvae_lx: case 1 of 4")
    assert "nll: expected" in outcome.line


def test_the_lx_exercises_model_trains_the_papers_lx_whatever_the_kits_defaults():
    from tsnvae_lite.teaching import small_model

    config = small_model.model_config(sigma_x=1e-3)  # a student's L_x is the whole loss: no kit term beside it
    assert not config.walk_kl and not config.moves_walks and not config.tactile and config.sigma_x == 1e-3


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



CODE = re.compile(r"\w\(|[A-Za-z_]\.[A-Za-z_]|@|=|\bnp\b|\btorch\b|[A-Za-z_]\w*\s*[−+*/×]\s*[\w(]|\w\s+-\s+\w")


def _expressions(function) -> set[str]:
    """Every operation and call in ``function``'s source, unparsed without spaces."""
    import ast
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    return {ast.unparse(node).replace(" ", "") for node in ast.walk(tree) if isinstance(node, (ast.BinOp, ast.Call))}


@pytest.mark.parametrize("exercise", [e for e in exercises.EXERCISES if e.hint], ids=lambda e: e.name)
def test_a_hint_points_to_the_concept_never_to_the_code(exercise):
    assert not CODE.search(exercise.hint), f"code in the hint: {CODE.search(exercise.hint).group()!r}"
    hint = exercise.hint.replace(" ", "")
    shown = {e for e in _expressions(exercise.reference_function()) if len(e) >= 5 and e in hint}
    assert not shown, shown


@pytest.mark.parametrize("exercise", exercises.EXERCISES, ids=lambda e: e.name)
def test_the_solutions_pass_the_held_out_cases_and_every_edge_case(exercise):
    outcome = evaluate(_solution_functions()[exercise.function_name], exercise.name, exercises.HIDDEN_SEED)
    assert outcome.passed and len(outcome.edges) == len(exercise.edges), outcome.line
    assert all(edge.endswith(": right") for edge in outcome.edges), outcome.edges


def test_every_function_checked_exercise_has_named_edge_cases():
    bare = [e.name for e in exercises.EXERCISES if e.assess is None and not e.edges]
    assert not bare


def test_an_answer_right_but_at_an_edge_fails_there_and_says_which(capsys):
    def pose_error(x_goal, x_now):  # the yaw wrapped into (-π, π], not the kit's [-π, π)
        error = np.asarray(x_goal, float) - np.asarray(x_now, float)
        error[..., 2] = np.arctan2(np.sin(error[..., 2]), np.cos(error[..., 2]))
        return error

    assert evaluate(pose_error).passed  # the student's own check: random yaws never land on ±π
    exercises.check(pose_error, hidden=True)
    said = capsys.readouterr().out.splitlines()
    assert said[0].startswith("[wrong] pose_error: the edge case yaws exactly half a turn apart, +π")
    assert said[1:] == ["    yaws exactly half a turn apart, +π: wrong, expected [ 0.01 -0.01 -3.141593], "
                        "got [ 0.01 -0.01 3.141593]", "    yaws exactly half a turn apart, −π: right",
                        "    the same pose: right"], said


def test_a_right_draw_passes_however_it_draws_its_noise_and_a_wrong_one_fails():
    import torch

    def another_order(mean, std, generator=None):  # the noise drawn by another call: other numbers, as right
        return mean + std * torch.empty(mean.shape, dtype=mean.dtype).normal_(generator=generator)

    def uniform(mean, std, generator=None):
        return mean + std * torch.rand(mean.shape, generator=generator, dtype=mean.dtype)

    def unseeded(mean, std, generator=None):
        return mean + std * torch.randn(mean.shape, dtype=mean.dtype)

    for seed in (exercises.VISIBLE_SEED, exercises.HIDDEN_SEED):
        assert evaluate(another_order, "rsample", seed).passed
    assert "its noise has mean 0: it does not" in evaluate(uniform, "rsample").line
    assert "the same generator state gives the same draw: it does not" in evaluate(unseeded, "rsample").line


@pytest.mark.parametrize("seed", [exercises.VISIBLE_SEED, exercises.HIDDEN_SEED])
def test_the_case_count_is_what_the_cases_are(seed):
    for exercise in (exercises.get("pose_error"), exercises.get("transition_mean")):
        assert exercises.case_count(exercise, seed) == len(list(exercises.cases(exercise, seed)))
