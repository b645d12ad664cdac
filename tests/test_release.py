"""The students' handout: built into a new folder, free of solutions and rubrics, its notebooks run there."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.conftest import run_kit
from tsnvae_lite import paths

pytestmark = pytest.mark.xdist_group("release")
LEAKS = ("### BEGIN SOLUTION", "### BEGIN HIDDEN TESTS", "**Rubric")


@pytest.fixture(scope="module")
def handout(tmp_path_factory):
    out = tmp_path_factory.mktemp("handout") / "kit"
    done = run_kit("release", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


def test_the_release_holds_no_solution_no_rubric_and_no_test(handout):
    names = {p.relative_to(handout).parts[0] for p in handout.rglob("*")}
    assert {"notebooks", "tsnvae_lite", "assets", "environment.txt", "Makefile"} <= names
    assert not names & {"solutions", "tests", "LECTURERS.md", "DEVELOPERS.md", "record", ".ci"}
    leaked = [f"{p.relative_to(handout)}: {leak}" for p in handout.rglob("*")  # the library names the markers
              if p.is_file() and p.suffix not in (".py", ".pyc")
              for leak in LEAKS if leak in p.read_text(errors="ignore")]
    assert not leaked, leaked


def test_release_refuses_a_folder_that_is_not_empty(handout):
    done = run_kit("release", "--out", str(handout))
    assert done.returncode == 2 and "not an empty folder" in done.stderr


def test_the_released_notebooks_run_in_the_release_with_its_own_library(handout):
    # The release trains into this checkout's lesson runs, which the solution notebooks fill in this same
    # test session: a run is named by the digest of its settings and data, so the side that comes second
    # reuses what the first trained instead of training it again (CI's two cores then finish sooner).
    paths.LESSON_RUNS.mkdir(parents=True, exist_ok=True)
    (handout / "runs").mkdir()
    (handout / "runs" / "lessons").symlink_to(paths.LESSON_RUNS, target_is_directory=True)
    env = {**os.environ, "PYTHONPATH": str(handout), "TSNVAE_LITE_TEST": "1", "MPLBACKEND": "Agg"}
    where = subprocess.run([sys.executable, "-c", "import tsnvae_lite; print(tsnvae_lite.__file__)"], cwd=handout,
                           env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(handout)), where
    done = subprocess.run([sys.executable, "-m", "pytest", "--nbmake", "notebooks", "-p", "no:cacheprovider", "-q",
                           "-n", "2", "--nbmake-timeout=900"],  # often the last test left: both cores
                          cwd=handout, env=env, capture_output=True, text=True, timeout=3000)
    assert done.returncode == 0, done.stdout[-4000:]
    assert any((handout / "runs" / "lessons").iterdir())  # the lessons' runs, trained by whichever side came first
