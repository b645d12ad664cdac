import json
import re
from pathlib import Path

import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from tests.conftest import ROOT, run_kit
from tsnvae_lite.teaching import notebooks

ALL = sorted((ROOT / "notebooks").glob("*.ipynb")) + sorted((ROOT / "solutions").glob("*.ipynb"))


def _layout(tmp_path: Path, *cells) -> notebooks.Layout:
    layout = notebooks.Layout(tmp_path / "solutions", tmp_path / "notebooks")
    layout.solutions.mkdir()
    nb = new_notebook(cells=list(cells))
    nbformat.write(nb, layout.solutions / "x.ipynb")
    return layout


EXERCISE = "def transition_mean(a):\n    ### BEGIN SOLUTION\n    return a + 1\n    ### END SOLUTION\n"


def test_committed_notebooks_are_what_solutions_generate():
    assert notebooks.stale() == []


@pytest.mark.parametrize("path", ALL, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_committed_notebooks_carry_no_outputs(path):
    assert notebooks.dirty(path) == []


def test_student_copy_hides_the_solution(tmp_path):
    layout = _layout(tmp_path, new_code_cell(EXERCISE),
                     new_markdown_cell("Predict:<!-- question: sigma_x_prediction -->\n"
                                       "### BEGIN SOLUTION\nit doubles\n### END SOLUTION"))
    assert notebooks.build(layout) == [layout.notebooks / "x.ipynb"]
    student = nbformat.read(layout.notebooks / "x.ipynb", as_version=4)
    assert student.cells[0].source == "def transition_mean(a):\n    # YOUR CODE HERE\n    raise NotImplementedError()"
    assert student.cells[1].source == "Predict:<!-- question: sigma_x_prediction -->\nYOUR ANSWER HERE"
    assert student.metadata["tsnvae_lite"]["generated_from"] == "solutions/x.ipynb"
    namespace: dict = {}
    exec(student.cells[0].source, namespace)  # defining the stub must not raise
    with pytest.raises(NotImplementedError):
        namespace["transition_mean"](1)
    assert notebooks.build(layout) == []  # nothing changes the second time


def test_outputs_are_stripped(tmp_path):
    cell = new_code_cell("print(1)", execution_count=3,
                         outputs=[nbformat.v4.new_output("stream", name="stdout", text="1\n")])
    layout = _layout(tmp_path, cell)
    notebooks.build(layout)
    assert notebooks.dirty(layout.notebooks / "x.ipynb") == []
    assert notebooks.dirty(layout.solutions / "x.ipynb") == ["x.ipynb, cell 0: has outputs or an execution count"]


@pytest.mark.parametrize("source, message", [
    ("def f():\n    ### BEGIN SOLUTION\n    return 1\n",
     r"x.ipynb, cell 1, line 2: '### BEGIN SOLUTION' is never closed"),
    ("def f():\n    return 1\n    ### END SOLUTION\n", r"x.ipynb, cell 1, line 3: '### END SOLUTION' with no"),
    ("def f():\n    ### BEGIN SOLUTION\n    ### BEGIN SOLUTION\n",
     r"cell 1, line 3: '### BEGIN SOLUTION' inside the region opened at line 2"),
    ("### BEGIN SOLUTION\nx = 1\n### END SOLUTION\n", r"cell 1, line 1: a solution region at the top level"),
])
def test_bad_markers_name_the_notebook_and_cell(tmp_path, source, message):
    layout = _layout(tmp_path, new_code_cell("import math"), new_code_cell(source))
    with pytest.raises(notebooks.NotebookError, match=message):
        notebooks.build(layout)


PLANTED = ("def transition_mean(x, u, dt):\n    ### BEGIN FIX\n    return x + dt * u\n    ### PLANTED BUG\n"
           "    # return x - dt * u\n    ### END FIX\n")


def test_a_debugging_exercise_hands_out_its_planted_bug_in_an_ordinary_cell(tmp_path):
    layout = _layout(tmp_path, new_code_cell(PLANTED), new_code_cell("transition_mean = check(transition_mean)"))
    notebooks.build(layout)
    cells = nbformat.read(layout.notebooks / "x.ipynb", as_version=4).cells
    assert cells[0].source == "def transition_mean(x, u, dt):\n    return x - dt * u"
    assert "nbgrader" not in cells[0].metadata and cells[1].metadata["nbgrader"]["grade_id"] == "check_transition_mean"


@pytest.mark.parametrize("source, message", [
    (PLANTED.replace("    ### END FIX\n", ""), "never closed"),
    (PLANTED.replace("    ### PLANTED BUG\n", ""), "out of order"),
    (PLANTED.replace("    # return", "    return"), "commented out"),
])
def test_bad_planted_bug_markers_are_named(tmp_path, source, message):
    with pytest.raises(notebooks.NotebookError, match=message):
        notebooks.build(_layout(tmp_path, new_code_cell(source)))


def test_check_command_fails_on_a_hand_edited_notebook(tmp_path):
    layout = _layout(tmp_path, new_code_cell(EXERCISE))
    args = ("--solutions", str(layout.solutions), "--notebooks", str(layout.notebooks))
    assert run_kit("notebooks", "build", *args).returncode == 0
    ok = run_kit("notebooks", "check", *args)
    assert ok.returncode == 0 and "up to date" in ok.stdout

    student = layout.notebooks / "x.ipynb"
    nb = json.loads(student.read_text())
    nb["cells"][0]["source"] = ["def transition_mean(a):\n", "    return a + 1\n"]  # a student's answer left in
    student.write_text(json.dumps(nb))
    (layout.notebooks / "orphan.ipynb").write_text(student.read_text())
    stale = run_kit("notebooks", "check", *args)
    assert stale.returncode == 1
    assert "x.ipynb differs from what solutions/x.ipynb generates" in stale.stderr
    assert "orphan.ipynb has no source" in stale.stderr
    assert "notebooks build" in stale.stderr


def test_every_exercise_and_question_is_graded_in_its_own_lesson():
    from tsnvae_lite.teaching.catalogue import EXERCISES, QUESTIONS

    found = {}
    for path in sorted((ROOT / "solutions").glob("*.ipynb")):
        for cell in notebooks.nbgrader_source(path).cells:
            if "nbgrader" in cell.metadata:
                found[cell.metadata["nbgrader"]["grade_id"]] = (path.stem, cell.metadata["nbgrader"].get("points"))
    expected = {e.function_name: (e.lesson, None) for e in EXERCISES if not e.planted}  # the solution cells
    expected |= {f"check_{e.name}": (e.lesson, e.points) for e in EXERCISES}
    expected |= {q.name: (q.lesson, q.points) for q in QUESTIONS}
    assert found == expected


def test_student_copies_carry_the_grading_metadata_without_hidden_tests():
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        student = nbformat.read(path, as_version=4)
        source = notebooks.nbgrader_source(ROOT / "solutions" / path.name)
        assert [c.metadata.get("nbgrader") for c in student.cells] == [c.metadata.get("nbgrader") for c in source.cells]
        assert "HIDDEN TESTS" not in nbformat.writes(student)


def test_a_check_cell_raises_only_while_nbgrader_grades(monkeypatch, capsys):
    from tsnvae_lite.teaching import exercises

    def transition_mean(x, u, dt):
        return x  # wrong: the plug does not move

    assert exercises.check(transition_mean) is not transition_mean  # a lesson goes on with the reference
    assert "[wrong] transition_mean" in capsys.readouterr().out
    monkeypatch.setenv(exercises.GRADING, "autograde")
    namespace = {"transition_mean": transition_mean, "check": exercises.check}
    with pytest.raises(exercises.ExerciseFailed, match="wrong"):
        exec("transition_mean = check(transition_mean)", namespace)
    assert namespace["transition_mean"] is not transition_mean  # the reference, for the cells after


@pytest.mark.parametrize("path", ALL, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_no_code_cell_is_over_15_lines(path):
    # a notebook explains and shows; the library computes (grading markers do not count)
    long = [(i, len(lines)) for i, cell in enumerate(nbformat.read(path, as_version=4).cells)
            if cell.cell_type == "code"
            for lines in [[line for line in cell.source.splitlines() if not line.strip().startswith("### ")]]
            if len(lines) > 15]
    assert not long, f"{path.name}: (cell, lines) {long}"


def test_a_chained_check_given_the_reference_scores_nothing_under_nbgrader(monkeypatch):
    # an unsolved exercise's check hands the cells after it the reference; checking that again is no answer
    from tsnvae_lite.teaching import exercises

    def transition_mean(x, u, dt):
        raise NotImplementedError

    monkeypatch.setenv(exercises.GRADING, "autograde")
    namespace = {"transition_mean": transition_mean, "check": exercises.check}
    with pytest.raises(exercises.ExerciseFailed, match="not done"):
        exec("transition_mean = check(transition_mean)", namespace)
    with pytest.raises(exercises.ExerciseFailed, match=r"\[not yours\]"):
        exec("transition_mean = check(transition_mean)", namespace)


MAX_WORDS = 150  # a markdown cell a student reads in about a minute; longer ones are split or tightened


def prose_words(markdown: str) -> int:
    """The words a student reads in a markdown cell: whitespace-separated tokens with a letter or digit in them
    (a table's bars and a list's dashes are none), leaving out HTML comments, LaTeX math ($...$ and $$...$$) and
    the model answer of an answer cell (the student's copy has none)."""
    text = re.sub(r"### BEGIN SOLUTION.*?### END SOLUTION", " ", markdown, flags=re.S)
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    text = re.sub(r"\$\$.*?\$\$", " ", text, flags=re.S)
    return sum(1 for token in re.sub(r"\$[^$]*\$", " ", text).split() if re.search(r"\w", token))


def test_prose_words_leave_out_math_comments_and_model_answers():
    cell = ("<!-- question: q -->Two words $x_t + 1$ |\n$$\\sum_i a_i$$\n- 3 mm\n"
            "### BEGIN SOLUTION\nmany words here\n### END SOLUTION")
    assert prose_words(cell) == 4


@pytest.mark.parametrize("path", sorted((ROOT / "solutions").glob("*.ipynb")), ids=lambda p: p.name)
def test_no_markdown_cell_is_over_150_words(path):
    long = [(i, words) for i, cell in enumerate(nbformat.read(path, as_version=4).cells) if cell.cell_type == "markdown"
            for words in [prose_words(cell.source)] if words > MAX_WORDS]
    assert not long, f"{path.name}: (cell, words) {long}; split the cell or tighten it"


def test_lesson_00_maps_every_paper_equation_a_lesson_names():
    # the lessons name the paper's equations by their LaTeX labels; lesson 00 gives each its number in the paper
    named = {label for path in sorted((ROOT / "solutions").glob("*.ipynb"))
             for label in re.findall(r"eq:\w+", path.read_text())}
    start = nbformat.read(ROOT / "solutions" / "00_start_here.ipynb", as_version=4)
    mapped = {row.split("|")[1].strip(" `") for cell in start.cells if cell.cell_type == "markdown"
              for row in cell.source.splitlines() if row.startswith("| `eq:")}
    assert named <= mapped, f"lesson 00's table of equations lacks {sorted(named - mapped)}"
