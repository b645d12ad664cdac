"""nbgrader itself, on every lesson: generate the assignments, autograde three students, export the grades.

The untouched release must score 0 autograded points, the solutions every one, and a notebook with one
exercise solved exactly that exercise's points (with the outcome checks that train it). The cheap lessons
run whole; the others by their graded cells alone (the first code cell's imports, the exercises, the checks), since
`make test` runs every solution notebook whole anyway.
"""

from __future__ import annotations

import ast
import csv
import os
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from tsnvae_lite.paths import SOLUTIONS
from tsnvae_lite.teaching import course
from tsnvae_lite.teaching.catalogue import EXERCISES

pytestmark = pytest.mark.xdist_group("nbgrader")
LESSONS = sorted({e.lesson for e in EXERCISES})
WHOLE = {"00_start_here", "01_the_cell", "02_gelsight_sensor_model"}  # seconds each; the others train
STUDENTS = ("solved", "untouched", "one")


def nbgrader(folder, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=folder, capture_output=True, text=True,
                          env={**os.environ, "TSNVAE_LITE_TEST": "1", "MPLBACKEND": "Agg",  # nbgrader runs alembic
                               "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}, timeout=1800)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def defines(cell: nbformat.NotebookNode) -> set[str]:
    return set(re.findall(r"^def (\w+)\(", cell.source, flags=re.M)) if cell.cell_type == "code" else set()


def graded_cells_only(path: Path) -> None:
    """Keep a source notebook's prose, the first code cell's imports, the exercise and the graded cells."""
    nb = nbformat.read(path, as_version=4)
    functions = {e.function_name for e in EXERCISES}
    first = next(c for c in nb.cells if c.cell_type == "code")
    first.source = ast.unparse([n for n in ast.parse(first.source).body if isinstance(n, (ast.Import, ast.ImportFrom))])
    nb.cells = [c for c in nb.cells if c.cell_type == "markdown" or c is first or "nbgrader" in c.metadata
                or defines(c) & functions]
    nbformat.write(nb, path)


def solved(release: nbformat.NotebookNode, lesson: str, functions: set[str]) -> nbformat.NotebookNode:
    """The release with the cells that define ``functions`` answered as in the solution notebook."""
    answers = {name: c.source for c in nbformat.read(SOLUTIONS / f"{lesson}.ipynb", as_version=4).cells
               for name in defines(c)}
    nb = nbformat.from_dict(release)
    for cell in nb.cells:
        for name in defines(cell) & functions:
            cell.source = answers[name]
    return nb


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Every lesson through nbgrader once: {lesson: {student: (score, max_score)}} and the course folder."""
    folder = tmp_path_factory.mktemp("nbgrader") / "course"
    course.write(folder)
    for lesson in LESSONS:
        if lesson not in WHOLE:
            graded_cells_only(folder / "source" / lesson / f"{lesson}.ipynb")
        nbgrader(folder, "generate_assignment", lesson, "--force")
    for student in STUDENTS:
        nbgrader(folder, "db", "student", "add", student)
    for lesson in LESSONS:
        release = nbformat.read(folder / "release" / lesson / f"{lesson}.ipynb", as_version=4)
        ours = [e for e in EXERCISES if e.lesson == lesson]
        for student, functions in zip(STUDENTS, ({e.function_name for e in ours}, set(), {ours[0].function_name}),
                                      strict=True):
            (folder / "submitted" / student / lesson).mkdir(parents=True)
            nbformat.write(solved(release, lesson, functions),
                           folder / "submitted" / student / lesson / f"{lesson}.ipynb")
        nbgrader(folder, "autograde", lesson)
    nbgrader(folder, "export", "--to", str(folder / "grades.csv"))
    scores: dict[str, dict[str, tuple[float, float]]] = {}
    with open(folder / "grades.csv") as handle:
        for row in csv.DictReader(handle):
            scores.setdefault(row["assignment"], {})[row["student_id"]] = (float(row["score"]), float(row["max_score"]))
    return scores, folder


@pytest.mark.parametrize("lesson", LESSONS)
def test_nbgrader_scores_the_solutions_full_the_release_zero_and_one_exercise_its_points(exported, lesson):
    scores, folder = exported
    ours = [e for e in EXERCISES if e.lesson == lesson]
    full = sum(e.points for e in ours)
    one = sum(e.points for e in ours if e.function_name == ours[0].function_name)
    autograded = {student: score for student, (score, _) in scores[lesson].items()}
    assert autograded == {"solved": full, "untouched": 0, "one": one}, scores[lesson]
    name = f"{lesson}.ipynb"
    release = (folder / "release" / lesson / name).read_text()
    assert "HIDDEN TESTS" not in release and "BEGIN SOLUTION" not in release
    graded = nbformat.read(folder / "autograded" / "untouched" / lesson / name, as_version=4)
    failing = [c.metadata.get("nbgrader", {}).get("grade_id") for c in graded.cells if c.cell_type == "code"
               and any(o.output_type == "error" for o in c.outputs)]
    assert sorted(failing) == sorted(f"check_{e.name}" for e in ours)  # only the checks fail: the lesson ran on
