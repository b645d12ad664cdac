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


def test_a_figure_that_fails_to_save_leaves_the_old_file_and_no_debris(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    target = files.write_text(tmp_path / "plot.png", "old")
    figure = plt.figure()
    with pytest.raises(TypeError):
        files.savefig(figure, target, no_such_option=1)
    plt.close(figure)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["plot.png"]


def test_check_outputs_compares_resolved_paths_and_kinds(tmp_path):
    data_file = tmp_path / "d.npz"
    data_file.write_bytes(b"PK")
    with pytest.raises(files.OutputError, match="also an input"):
        files.check_outputs([(tmp_path / "." / "d.npz", "json")], [data_file])
    files.check_outputs([(tmp_path / "new" / "deeper" / "t.json", "json")], [data_file])  # folders it would make
    assert not (tmp_path / "new").exists()  # checking writes nothing
    with pytest.raises(files.OutputError, match="--force"):
        files.check_outputs([(data_file, "npz")])
    files.check_outputs([(data_file, "npz")], force=True)


def test_processes_filling_one_folder_take_turns_or_the_later_one_is_refused(tmp_path, capsys):
    import subprocess
    import sys
    import time

    folder = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import pathlib, sys, time\nfrom tsnvae_lite import files\nfolder = pathlib.Path(sys.argv[1])\n"
        "with files.one_at_a_time(folder):\n    folder.mkdir()\n    time.sleep(2)\n"
        "    (folder / 'done').write_text('')\n"),
        str(folder)])
    deadline = time.monotonic() + 60
    while not folder.is_dir():
        assert holder.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    with pytest.raises(files.OutputError) as refused:  # one that must not queue is told at once who holds it
        with files.one_at_a_time(folder, refusal="pass another --out"):
            pass
    assert str(refused.value).startswith(f"{folder}: process {holder.pid} (")
    assert str(refused.value).endswith("; pass another --out.") and not (folder / "done").exists()
    with files.one_at_a_time(folder):  # waits for the holder to finish its work
        assert (folder / "done").is_file()
    assert holder.wait(timeout=60) == 0
    said = capsys.readouterr().out
    assert f"{folder}: process {holder.pid} (" in said and "waiting for it to finish" in said  # the wait is said


def test_a_full_disk_is_one_line_naming_the_path_and_errno_and_the_old_file_survives(tmp_path, monkeypatch):
    from tests.conftest import full_disk

    target = files.write_text(tmp_path / "metrics.json", "old\n")
    full_disk(monkeypatch, room=100)
    with pytest.raises(files.OutputError) as refused:
        files.write_text(target, "new " * 1000)
    said = str(refused.value)
    assert said == (f"{target}: not written: No space left on device (ENOSPC, errno 28); free space on that disk, "
                    f"or give a path on another; a file there before is as it was")
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_a_name_too_long_for_the_file_system_is_one_short_line(tmp_path):
    long = tmp_path / ("a" * 4000) / "rows.json"
    with pytest.raises(files.OutputError) as written:
        files.write_text(long, "x")
    with pytest.raises(files.OutputError) as checked:
        files.check_outputs([(long, "json")])
    for said in (str(written.value), str(checked.value)):
        assert f"{tmp_path}/aaaaaaaaaaaaaaaa...(4000 bytes)/rows.json: " in said and len(said) < 400, said
        assert "File name too long (ENAMETOOLONG, errno 36)" in said
        assert "; shorten it: each folder or file name at most 255 bytes" in said
    files.check_outputs([(tmp_path / "out.json", "json")], [long])  # an input it cannot look up is not the output
    assert list(tmp_path.iterdir()) == []


def test_a_name_near_the_longest_is_written_though_its_temporary_file_has_a_longer_one(tmp_path):
    target = files.write_text(tmp_path / ("b" * 250 + ".json"), "{}")
    assert target.read_text() == "{}" and [p.name for p in tmp_path.iterdir()] == [target.name]
    stale = tmp_path / f".{target.name[:files.TEMP_NAME]}.999999999.x.tmp"  # a dead process's
    stale.write_text("")
    assert files.remove_stale_temps(target) == [stale]


def test_a_thread_taking_a_folder_it_holds_again_is_told_not_left_waiting_on_itself(tmp_path):
    import threading

    folder = tmp_path / "run"
    (tmp_path / "alias").symlink_to(tmp_path)
    said = []

    def nest() -> None:
        with files.one_at_a_time(folder):
            try:
                with files.one_at_a_time(tmp_path / "alias" / "run"):  # another spelling of the same folder
                    pass
            except RuntimeError as err:
                said.append(str(err))
            with files.one_at_a_time(folder / "runs" / "ts-nvae"):  # a folder inside it has its own lock
                pass
        with files.one_at_a_time(folder):  # free again once the block ends
            said.append("done")

    worker = threading.Thread(target=nest, daemon=True)  # a wait on itself would block it, not the test
    worker.start()
    worker.join(timeout=30)
    assert len(said) == 2 and "holds it already" in said[0] and said[1] == "done", said


def test_a_killed_holders_lock_is_taken_over_at_once_and_never_named(tmp_path, capsys):
    import os
    import signal
    import subprocess
    import sys

    folder = tmp_path / "run"
    take = ("import pathlib, sys, time\nfrom tsnvae_lite import files\n"
            "with files.one_at_a_time(pathlib.Path(sys.argv[1]), refusal='pass another --out'):\n"
            "    print('holding', flush=True)\n    time.sleep(60)\n")
    killed = subprocess.Popen([sys.executable, "-c", take, str(folder)], stdout=subprocess.PIPE, text=True)
    assert killed.stdout.readline() == "holding\n"
    lock = tmp_path / ".run.lock"
    left = lock.read_text()
    assert left.startswith(f"process {killed.pid} (")  # what a killed holder leaves behind
    killed.send_signal(signal.SIGKILL)
    killed.wait(timeout=60)
    with files.one_at_a_time(folder, refusal="pass another --out"):  # taken at once: no wait, not refused
        assert lock.read_text().startswith(f"process {os.getpid()} (")
        refused = subprocess.run([sys.executable, "-c", take, str(folder)], capture_output=True, text=True, timeout=60)
        assert refused.returncode == 1 and f"OutputError: {folder}: process {os.getpid()} (" in refused.stderr
        lock.write_text(left)  # the moment after a takeover, before the new holder has written its name
        refused = subprocess.run([sys.executable, "-c", take, str(folder)], capture_output=True, text=True, timeout=60)
        assert f"OutputError: {folder}: another process is writing it; pass another --out." in refused.stderr
        assert str(killed.pid) not in refused.stderr
    assert "waiting" not in capsys.readouterr().out
