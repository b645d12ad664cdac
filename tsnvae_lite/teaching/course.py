"""An nbgrader course folder made from the kit: the lessons as nbgrader's source notebooks, and its settings.

``source/<lesson>/<lesson>.ipynb`` is each solution notebook with nbgrader's cell metadata
(:func:`tsnvae_lite.teaching.notebooks.nbgrader_source`): exercise cells are solution cells, check
cells autograded test cells with hidden tests, answer cells manually graded. From there nbgrader's
own commands take over (``generate_assignment``, ``autograde``, ``formgrader``, ``export``).
"""

from __future__ import annotations

from pathlib import Path

import nbformat

from tsnvae_lite import files
from tsnvae_lite.teaching import notebooks

CONFIG = '''\
# nbgrader's settings for a course on tsnvae-lite (written by `python -m tsnvae_lite course`).
c = get_config()  # noqa: F821 (nbgrader defines it)
c.CourseDirectory.course_id = "tsnvae-lite"
c.Execute.timeout = 1800  # s a cell: in full mode a lesson's training cell runs for minutes
'''


def write(out: str | Path, layout: notebooks.Layout = notebooks.Layout()) -> list[Path]:
    """Write the course folder ``out`` (nbgrader_config.py and source/); returns the source notebooks."""
    out = Path(out)
    written = []
    for solution in layout.sources():
        text = nbformat.writes(notebooks.nbgrader_source(solution)) + "\n"
        written.append(files.write_text(out / "source" / solution.stem / solution.name, text))
    files.write_text(out / "nbgrader_config.py", CONFIG)
    return written
