"""nbgrader itself, on the kit's lesson 02: generate the assignment, autograde three submissions, export."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from tsnvae_lite.teaching import course
from tsnvae_lite.teaching.catalogue import EXERCISES

pytestmark = pytest.mark.xdist_group("nbgrader")
LESSON = "02_gelsight_sensor_model"


def nbgrader(folder, *args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=folder, capture_output=True, text=True,
                          env={**os.environ, "TSNVAE_LITE_TEST": "1", "MPLBACKEND": "Agg",  # nbgrader runs alembic
                               "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


def solved(release: nbformat.NotebookNode, source: nbformat.NotebookNode, names: set[str]) -> nbformat.NotebookNode:
    """The release notebook with the exercise cells ``names`` answered as in the source."""
    answers = {c.metadata["nbgrader"]["grade_id"]: c.source for c in source.cells if "nbgrader" in c.metadata}
    nb = nbformat.from_dict(release)
    for cell in nb.cells:
        if cell.metadata.get("nbgrader", {}).get("grade_id") in names:
            cell.source = answers[cell.metadata["nbgrader"]["grade_id"]]
    return nb


def test_nbgrader_scores_the_solutions_full_the_release_zero_and_one_exercise_its_points(tmp_path):
    folder = tmp_path / "course"
    course.write(folder)
    nbgrader(folder, "generate_assignment", LESSON, "--force")
    name = f"{LESSON}.ipynb"
    release = nbformat.read(folder / "release" / LESSON / name, as_version=4)
    source = nbformat.read(folder / "source" / LESSON / name, as_version=4)
    assert "HIDDEN TESTS" not in nbformat.writes(release) and "BEGIN SOLUTION" not in nbformat.writes(release)
    exercises = [e for e in EXERCISES if e.lesson == LESSON]
    first = exercises[0]
    submissions = {"solved": {e.name for e in exercises}, "untouched": set(), "one": {first.name}}
    for student, names in submissions.items():
        nbgrader(folder, "db", "student", "add", student)
        (folder / "submitted" / student / LESSON).mkdir(parents=True)
        nbformat.write(solved(release, source, names), folder / "submitted" / student / LESSON / name)
    nbgrader(folder, "autograde", LESSON)
    nbgrader(folder, "export", "--to", str(tmp_path / "grades.csv"))
    with open(tmp_path / "grades.csv") as handle:
        scores = {row["student_id"]: (float(row["score"]), float(row["max_score"])) for row in csv.DictReader(handle)}
    full = sum(e.points for e in exercises)
    assert scores == {"solved": (full, full), "untouched": (0, full), "one": (first.points, full)}
    graded = nbformat.read(folder / "autograded" / "untouched" / LESSON / name, as_version=4)
    failing = [c.metadata.get("nbgrader", {}).get("grade_id") for c in graded.cells if c.cell_type == "code"
               and any(o.output_type == "error" for o in c.outputs)]
    assert failing == [f"check_{e.name}" for e in exercises]  # only the checks fail: the lesson ran on
