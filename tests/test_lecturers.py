"""The lecturers' guide says what the catalogue and the solutions say: every exercise and question
with its points, and each open question's rubric as its answer cell has it."""

from __future__ import annotations

import re

import nbformat
import pytest

from tsnvae_lite.paths import ROOT, SOLUTIONS
from tsnvae_lite.teaching.catalogue import EXERCISES, QUESTIONS

GUIDE = (ROOT / "LECTURERS.md").read_text()


def test_the_guide_lists_every_exercise_and_question_with_its_points_in_its_lesson():
    lessons_table = GUIDE.split("<!-- lesson-times: begin -->")[0]  # the lessons' table, not the times'
    rows = {line.split("|")[1].strip(" `"): line for line in lessons_table.splitlines() if line.startswith("| `0")}
    for item in EXERCISES + QUESTIONS:
        assert f"`{item.name}` ({item.points})" in rows[item.lesson], item.name


def test_the_guide_repeats_each_rubric_exactly():
    for question in QUESTIONS:
        solution = nbformat.read(SOLUTIONS / f"{question.lesson}.ipynb", as_version=4)
        cell = next(c.source for c in solution.cells if f"question: {question.name}" in c.source)
        rubric = cell[cell.index("**Rubric."):cell.index("### END SOLUTION")].strip()
        in_guide = re.search(rf"<!-- rubric: {question.name} -->\n(.*?)\n<!-- rubric: end -->", GUIDE, re.S)
        assert in_guide and in_guide.group(1).strip() == rubric


def test_the_readme_links_the_guide_on_its_first_screen():
    assert "(LECTURERS.md)" in "\n".join((ROOT / "README.md").read_text().splitlines()[:20])


def test_a_generated_section_is_written_between_its_markers_and_nowhere_else(tmp_path):
    from tsnvae_lite.teaching import guide

    page = tmp_path / "guide.md"
    page.write_text("intro\n<!-- times: begin -->\nold\n<!-- times: end -->\noutro\n")
    guide.write_section("times", "| new |", page)
    assert page.read_text() == "intro\n<!-- times: begin -->\n| new |\n<!-- times: end -->\noutro\n"
    assert guide.section("times", page) == "| new |"
    page.write_text("no markers here\n")
    with pytest.raises(ValueError, match="<!-- times: begin -->"):
        guide.write_section("times", "| new |", page)


def test_the_guide_shows_the_committed_answer_key():
    from tsnvae_lite.teaching import answer_key, guide

    assert guide.section("answer-key") == answer_key.table(answer_key.load())


def test_the_readme_lists_the_lessons_as_declared():
    from tsnvae_lite.teaching import guide, lessons

    assert guide.section("lessons", ROOT / "README.md") == lessons.table()  # `notebooks build` writes it
    assert all(lesson.available for lesson in lessons.LESSONS)
