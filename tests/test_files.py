import pytest

from tsnvae_lite import files


def test_an_interrupted_write_leaves_the_old_file_and_no_debris(tmp_path):
    target = files.write_text(tmp_path / "run" / "metrics.json", "old\n")
    with pytest.raises(KeyboardInterrupt):
        with files.atomic_open(target, "w") as handle:
            handle.write("half of the new")
            raise KeyboardInterrupt
    assert target.read_text() == "old\n"
    assert [p.name for p in target.parent.iterdir()] == ["metrics.json"]


def test_json_is_written_whole(tmp_path):
    path = files.write_json(tmp_path / "rows.json", [{"offset_mm": 0.5, "success_rate": 1.0}])
    assert path.read_text() == '[\n {\n  "offset_mm": 0.5,\n  "success_rate": 1.0\n }\n]\n'
    assert oct(path.stat().st_mode & 0o777) != oct(0o600)  # not left private like a temporary file
