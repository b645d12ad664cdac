"""The `grade` command on a folder of submissions: good ones, an untouched one, one exercise, and broken ones."""

from __future__ import annotations

import csv
import hashlib

import nbformat
import pytest

from tests.conftest import run_kit
from tsnvae_lite.paths import NOTEBOOKS, SOLUTIONS
from tsnvae_lite.teaching.catalogue import EXERCISES

pytestmark = pytest.mark.xdist_group("grading")
LESSON = "02_gelsight_sensor_model"
FIRST, SECOND = [e for e in EXERCISES if e.lesson == LESSON]


def _release() -> nbformat.NotebookNode:
    return nbformat.read(NOTEBOOKS / f"{LESSON}.ipynb", as_version=4)


def _with(nb: nbformat.NotebookNode, grade_id: str, source: str) -> nbformat.NotebookNode:
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id:
            cell.source = source
    return nb


def _answer(name: str) -> str:
    solution = nbformat.read(SOLUTIONS / f"{LESSON}.ipynb", as_version=4)
    return next(c.source for c in solution.cells if f"def {name}(" in c.source)


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """Grade one folder holding every kind of submission; returns the CSV rows by student, the folder, and hashes."""
    root = tmp_path_factory.mktemp("grading")
    subs = root / "submissions"
    subs.mkdir()
    (subs / "solved.ipynb").write_text((SOLUTIONS / f"{LESSON}.ipynb").read_text())  # named by no lesson
    (subs / "untouched").mkdir()
    nbformat.write(_release(), subs / "untouched" / f"{LESSON}.ipynb")
    nbformat.write(_with(_release(), FIRST.name, _answer(FIRST.name)), subs / "one.ipynb")
    broken = {
        "syntax": _with(_release(), FIRST.name, _answer(FIRST.name).replace("def ", "def (", 1)),
        "loop": _with(_release(), FIRST.name,
                      f"def {FIRST.name}(height_mm, mm_per_px):\n    while True:\n        pass"),
        "renamed": _with(_release(), FIRST.name, _answer(FIRST.name).replace(f"def {FIRST.name}(", "def mine(")),
        "escape": _with(_release(), FIRST.name, f"def {FIRST.name}(**kw):\n    open('escaped.txt', 'w').write('x')"),
    }
    deleted = _release()
    deleted.cells = [c for c in deleted.cells if c.metadata.get("nbgrader", {}).get("grade_id") != FIRST.name]
    broken["deleted"] = deleted
    for name, nb in broken.items():
        nbformat.write(nb, subs / f"{name}.ipynb")
    other = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("def solve():\n    return 42")])
    nbformat.write(other, subs / "wrong.ipynb")  # a notebook from another course
    (subs / "corrupt.ipynb").write_text('{"cells": [')
    (subs / "empty.ipynb").write_text("")
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in subs.rglob("*") if p.is_file()}
    done = run_kit("grade", str(subs), "--csv", str(root / "out" / "grades.csv"), "--timeout", "15")
    assert done.returncode == 0, done.stdout + done.stderr
    with open(root / "out" / "grades.csv") as handle:
        rows = {row["student"]: row for row in csv.DictReader(handle)}
    return rows, root, before


def points(row: dict) -> tuple[str, str, str]:
    return row[f"{FIRST.name} ({FIRST.points})"], row[f"{SECOND.name} ({SECOND.points})"], row["total"]


def test_solutions_score_full_the_release_zero_and_one_exercise_its_points(graded):
    rows, _, _ = graded
    full = FIRST.points + SECOND.points
    assert points(rows["solved"]) == (str(FIRST.points), str(SECOND.points), str(full))
    assert points(rows["untouched"]) == ("0", "0", "0") and rows["untouched"]["out_of"] == str(full)
    assert points(rows["one"]) == (str(FIRST.points), "0", str(FIRST.points))


@pytest.mark.parametrize("student, reason", [("syntax", "syntax error"), ("loop", "did not finish in 15 s"),
                                             ("renamed", f"no function named {FIRST.name}"),
                                             ("deleted", f"no function named {FIRST.name}"), ("escape", "")])
def test_a_broken_exercise_scores_zero_with_its_reason(graded, student, reason):
    rows, root, _ = graded
    assert points(rows[student])[0] == "0"
    feedback = (root / "out" / "feedback" / f"{student}.md").read_text()
    assert f"{FIRST.name} (0 of {FIRST.points})" in feedback and reason in feedback


@pytest.mark.parametrize("student, problem", [("wrong", "not one of the kit's lessons"),
                                              ("corrupt", "not a readable notebook"),
                                              ("empty", "not a readable notebook")])
def test_a_notebook_that_is_no_submission_scores_nothing_and_says_why(graded, student, problem):
    rows, _, _ = graded
    assert rows[student]["total"] == "0" and problem in rows[student]["problem"]


def test_grading_writes_only_the_csv_and_the_feedback(graded):
    rows, root, before = graded
    written = {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()} - {
        p.relative_to(root).as_posix() for p in before}
    assert written == {"out/grades.csv"} | {f"out/feedback/{student}.md" for student in rows}
    assert {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in before} == before
