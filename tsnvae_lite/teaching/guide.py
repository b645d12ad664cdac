"""The lecturers' guide's generated sections: the text between ``<!-- NAME: begin -->`` and ``<!-- NAME: end -->``
in LECTURERS.md, written from measured records so the guide never holds a typed-in figure."""

from __future__ import annotations

from pathlib import Path

from tsnvae_lite import files, paths

GUIDE = paths.ROOT / "LECTURERS.md"


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}: begin -->", f"<!-- {name}: end -->"


def write_section(name: str, text: str, guide: Path = GUIDE) -> None:
    """Replace section ``name`` of ``guide`` with ``text``."""
    begin, end = markers(name)
    content = guide.read_text() if guide.is_file() else ""
    if content.count(begin) != 1 or content.count(end) != 1:
        raise ValueError(f"{guide}: needs one {begin} and one {end} line to write the {name} section between; "
                         f"add them where the section belongs.")
    head, rest = content.split(begin, 1)
    files.write_text(guide, f"{head}{begin}\n{text}\n{end}{rest.split(end, 1)[1]}")


def section(name: str, guide: Path = GUIDE) -> str:
    """The text of section ``name``."""
    begin, end = markers(name)
    return guide.read_text().split(begin, 1)[1].split(end, 1)[0].strip()
