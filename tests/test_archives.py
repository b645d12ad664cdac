"""Crafted archives are refused from their headers: one line naming the file, the member and what it declares,
at a cost of memory far below what the file declares (measured in a fresh interpreter)."""

from __future__ import annotations

import io
import json
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import synthetic_dataset
from tsnvae_lite import archives, data
from tsnvae_lite.paths import ROOT

MIB = 2 ** 20
GIB = 2 ** 30
PEAK_MB = 200  # the most a refused file may add to the process's peak memory
SMALL_MACHINE = 2 * GIB  # the memory the measuring process is told is available, the same on every machine


def npy_header(shape: tuple[int, ...], dtype: str | np.dtype) -> bytes:
    """The .npy header numpy writes before an array of ``shape`` and ``dtype``."""
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": np.lib.format.dtype_to_descr(np.dtype(dtype)),
                                                  "fortran_order": False, "shape": shape})
    return buffer.getvalue()


def _deflate_zeros(head: bytes, zeros: int) -> bytes:
    """A raw deflate stream of ``head`` then ``zeros`` zero bytes, made without compressing them all: after a
    full flush the compressor starts afresh, so each MiB of zeros deflates to the same bytes."""
    squeeze = zlib.compressobj(9, zlib.DEFLATED, -15)
    out = [squeeze.compress(head), squeeze.flush(zlib.Z_FULL_FLUSH)]
    if zeros >= MIB:
        block = squeeze.compress(bytes(MIB)) + squeeze.flush(zlib.Z_FULL_FLUSH)
        out.append(block * (zeros // MIB))
    out += [squeeze.compress(bytes(zeros % MIB)), squeeze.flush()]
    return b"".join(out)


def write_zip(path: Path, members: dict[str, tuple[bytes, int]], declared: dict[str, int] | None = None) -> Path:
    """A zip64 archive of deflated members: name -> (its first bytes, then this many zero bytes). ``declared``
    overrides a member's inflated size in the zip's directory (a lie). A member with zeros beyond 64 MiB gets
    no true CRC: computing it would read them all, and a loader that refuses the file never gets that far."""
    declared = declared or {}
    central = []
    with path.open("wb") as out:
        for name, (head, zeros) in members.items():
            stream = _deflate_zeros(head, zeros)
            crc = zlib.crc32(bytes(zeros), zlib.crc32(head)) if zeros <= 64 * MIB else 0
            size = declared.get(name, len(head) + zeros)
            offset = out.tell()
            encoded = name.encode()
            out.write(struct.pack("<IHHHHHIIIHH", 0x04034B50, 45, 0, 8, 0, 33, crc, 0xFFFFFFFF, 0xFFFFFFFF,
                                  len(encoded), 20) + encoded + struct.pack("<HHQQ", 1, 16, size, len(stream)))
            out.write(stream)
            central.append(struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 45, 45, 0, 8, 0, 33, crc, 0xFFFFFFFF,
                                       0xFFFFFFFF, len(encoded), 28, 0, 0, 0, 0, 0xFFFFFFFF)
                           + encoded + struct.pack("<HHQQQ", 1, 24, size, len(stream), offset))
        start = out.tell()
        out.write(b"".join(central))
        end = out.tell()
        out.write(struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, 45, 45, 0, 0, len(central), len(central), end - start,
                              start))
        out.write(struct.pack("<IIQI", 0x07064B50, 0, end, 1))
        out.write(struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0))
    return path


def dataset_members(episodes: int = 2, steps: int = 3) -> dict[str, tuple[bytes, int]]:
    """The members of a true data file, each as (its whole .npy bytes, no zeros)."""
    dataset = synthetic_dataset(episodes=episodes, steps=steps, tactile="rgb")
    buffer = io.BytesIO()
    np.savez(buffer, meta=np.array(json.dumps(dataset.meta)), **dataset.arrays())
    with zipfile.ZipFile(buffer) as archive:
        return {info.filename: (archive.read(info), 0) for info in archive.infolist()}


def zeros(shape: tuple[int, ...], dtype: str) -> tuple[bytes, int]:
    """A member holding an array of zeros of ``shape`` and ``dtype``: its header, then its bytes of zeros."""
    return npy_header(shape, dtype), int(np.prod(shape, dtype=object)) * np.dtype(dtype).itemsize


def bombs(folder: Path) -> dict[str, tuple[Path, str]]:
    """Each crafted data file, and the words its refusal must hold. Sizes are scaled to :data:`SMALL_MACHINE`:
    what passes half of its memory here passes half of a larger machine's at a larger scale, by the same code."""
    n, h, r = 7_750, 20, 64  # episodes of 20 steps that make 2 GB of 64 px camera images
    whole = {"camera.npy": zeros((n, h + 1, r, r, 3), "u1"), "tactile.npy": zeros((n, r, r, 3), "u1"),
             "action.npy": zeros((n, h, 2), "<f4"), "eval_position.npy": zeros((n, h + 1, 2), "<f8"),
             "eval_insertion_position.npy": zeros((n, 2), "<f8"), "eval_grasp.npy": zeros((n, 3), "<f8")}
    true = dataset_members()
    r50 = 45_650  # px: the 2 episodes' 4 camera images each at this resolution make 50 GB
    huge = npy_header((2, 4, r50, r50, 3), "u1")
    endless = b"\x93NUMPY\x02\x00" + struct.pack("<I", 2 ** 32 - 1)  # an .npy 2.0 header 4 GB long, all zeros
    declared = archives.size(2 * 4 * r50 ** 2 * 3)
    return {
        "50 GB declared, nothing held": (
            write_zip(folder / "declared.npz", {**true, "camera.npy": (huge, 0)}),
            f"'camera.npy' declares shape (2, 4, {r50}, {r50}, 3) of uint8 ({declared}), but the archive holds "
            f"0 bytes for it"),
        "50 GB declared, the zip's directory lying too": (
            write_zip(folder / "lying.npz", {**true, "camera.npy": (huge, 0)},
                      declared={"camera.npy": len(huge) + 2 * 4 * r50 ** 2 * 3}),
            f"its arrays declare {declared}, more than half of the 2.0 GiB of memory available now"),
        "2 GB of zeros, every shape the protocol's": (
            write_zip(folder / "zeros2.npz", {"meta.npy": true["meta.npy"], **whole}),
            f"its arrays declare {archives.size(sum(n for _, n in whole.values()))}, more than half of the 2.0 GiB"),
        "4 GB of zeros with a shape of its own": (
            write_zip(folder / "zeros4.npz", {**true, "camera.npy": zeros((3, 4, 10_600, 10_600, 3), "u1")}),
            "'camera' has shape (3, 4, 10600, 10600, 3), expected (2, 4, R, R, 3)"),
        "an object array": (
            write_zip(folder / "objects.npz", {**true, "action.npy": zeros((2, 3, 2), "O")}),
            "'action.npy' declares shape (2, 3, 2) of object: Python objects, which only pickle can load"),
        "1 GB of metadata": (
            write_zip(folder / "meta.npz", {**true, "meta.npy": zeros((), "<U250000000")}),
            "'meta.npy' declares shape () of <U250000000, and the metadata is a 0-d str of at most 1.0 MiB"),
        "a 4 GB header": (
            write_zip(folder / "header.npz", {**true, "camera.npy": (endless, 4 * GIB - 1)}),
            "'camera.npy' is not an .npy array (EOF: reading array header"),
    }


MEASURE = """
import importlib, json, sys, time
from tsnvae_lite import archives

kind, path, memory = sys.argv[1:]
module = importlib.import_module(f"tsnvae_lite.{kind}")  # only what that load needs: the peak is the whole process's
archives.available_memory = lambda: int(memory)


def peak_mb():  # this interpreter's peak RSS; ru_maxrss would also count the parent's RSS at the fork (pytest's)
    return next(int(line.split()[1]) for line in open("/proc/self/status") if line.startswith("VmHWM:")) / 1024


before = peak_mb()
started = time.perf_counter()
try:
    module.load(path) if kind == "data" else module.read(path, "f", 1, "train one")
    said = None
except ValueError as err:
    said = str(err)
seconds = time.perf_counter() - started
print(json.dumps({"said": said, "peak_mb": peak_mb(), "added_mb": peak_mb() - before, "seconds": seconds}))
"""


def load_measured(kind: str, path: Path) -> dict:
    """What loading ``path`` (``kind``: "data" or "checkpoints", the module that reads it) in a fresh interpreter
    said (``said``), the process's peak memory (``peak_mb``), what the load added to it (``added_mb``) and its
    ``seconds``."""
    done = subprocess.run([sys.executable, "-c", MEASURE, kind, str(path), str(SMALL_MACHINE)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    print(f"{path.name}: {path.stat().st_size / MIB:.1f} MiB on disk, refused in {result['seconds']:.3f} s at a peak "
          f"of {result['peak_mb']:.0f} MB ({result['added_mb']:.1f} MB for the load)")
    return result


@pytest.fixture(scope="module")
def crafted(tmp_path_factory):
    return bombs(tmp_path_factory.mktemp("bombs"))


@pytest.mark.parametrize("bomb", ["50 GB declared, nothing held", "50 GB declared, the zip's directory lying too",
                                  "2 GB of zeros, every shape the protocol's", "4 GB of zeros with a shape of its own",
                                  "an object array", "1 GB of metadata", "a 4 GB header"])
def test_a_crafted_data_file_is_refused_from_its_headers(crafted, bomb):
    path, words = crafted[bomb]
    assert path.stat().st_size < 10 * MIB
    measured = load_measured("data", path)
    said = measured["said"]
    assert said is not None and said.startswith(f"{path}: ") and words in said and "Fix: " in said, said
    assert "\n" not in said
    assert measured["peak_mb"] < PEAK_MB  # the whole process, numpy and the kit included


def test_a_checkpoint_that_inflates_past_memory_is_refused_before_torch_reads_it(tmp_path):
    path = write_zip(tmp_path / "checkpoint.pt", {"archive/data.pkl": (b"\x80\x02}q\x00.", 0),
                                                   "archive/data/0": (b"", 2 * GIB)})
    assert path.stat().st_size < 10 * MIB
    measured = load_measured("checkpoints", path)
    assert measured["said"] == (f"{path}: its members declare 2.0 GiB, more than half of the 2.0 GiB of memory "
                                f"available now; {archives.MEMORY_FIX}.")
    assert measured["added_mb"] < PEAK_MB  # torch alone takes more than that: the load itself is judged


def test_the_command_line_says_a_crafted_file_in_one_line(crafted, tmp_path, capsys):
    from tsnvae_lite import cli

    lying = write_zip(tmp_path / "checkpoint.pt", {"archive/data.pkl": (b"\x80\x02}q\x00.", 0)},
                      declared={"archive/data.pkl": 2 ** 50})  # a directory that declares a PiB: no machine has it
    commands = {"train": ["train", "--data", str(crafted["an object array"][0]), "--out", str(tmp_path / "run")],
                "evaluate": ["evaluate", "--method", "ts-nvae", "--checkpoint", str(lying), "--trials", "1",
                             "--json", str(tmp_path / "trials.json")],
                "a long name": ["train", "--data", str(tmp_path / ("a" * 4000 + ".npz")), "--out", str(tmp_path / "r")]}
    words = {"train": "Python objects", "evaluate": "its members declare 1024.0 TiB",
             "a long name": "File name too long (ENAMETOOLONG, errno 36)"}
    for name, argv in commands.items():
        assert cli.main(argv) == 2, name
        said = capsys.readouterr().err
        assert said.startswith("error: ") and said.count("\n") == 1 and words[name] in said, (name, said)
    # the run folders' locks
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix != ".lock") == ["checkpoint.pt"]


def test_the_crafted_files_are_what_they_claim(tmp_path):
    """The builder's archives read as their headers say, so the refusals above are the checks' doing."""
    members = {"camera.npy": zeros((2, 3, 4), "u1"), "meta.npy": (npy_header((), "<U2") + "ok".encode("utf-32-le"), 0)}
    path = write_zip(tmp_path / "small.npz", members)
    with np.load(path, allow_pickle=False) as npz:
        assert npz["camera"].shape == (2, 3, 4) and not npz["camera"].any() and str(npz["meta"]) == "ok"
    assert archives.npy_members(path)["camera"] == archives.Member("camera", (2, 3, 4), np.dtype("u1"))
    assert archives.inflated_size(path) == sum(len(head) + n for head, n in members.values())


def test_a_header_is_judged_against_the_bytes_its_member_holds(tmp_path):
    """What a grader or loader sees of any .npz: 50 GB declared over a tiny body is refused, not allocated."""
    path = write_zip(tmp_path / "answers.npz", {"x.npy": (npy_header((50_000_000_000,), "u1") + bytes(10), 0)})
    with pytest.raises(archives.ArchiveError, match=r"^'x.npy' declares shape \(50000000000,\) of uint8 \(46.6 GiB\), "
                                                    r"but the archive holds 10 bytes for it: truncated or crafted$"):
        archives.npy_members(path)
    assert archives.inflated_size(path) == len(npy_header((50_000_000_000,), "u1")) + 10


def test_a_true_data_file_passes_the_header_checks(tmp_path):
    path = data.save(synthetic_dataset(episodes=2, steps=3, tactile="rgb"), tmp_path / "d.npz")
    members = archives.npy_members(path)
    assert members["camera"].shape == (2, 4, 64, 64, 3) and members["camera"].nbytes == 2 * 4 * 64 * 64 * 3
    assert data.load(path).camera.shape == (2, 4, 64, 64, 3)


def test_memory_is_judged_against_what_is_available(monkeypatch):
    monkeypatch.setattr(archives, "available_memory", lambda: 4 * GIB)
    archives.check_memory(2 * GIB, "its arrays")
    with pytest.raises(archives.ArchiveError, match="its arrays declare 2.0 GiB, more than half of the 3.0 GiB") as err:
        monkeypatch.setattr(archives, "available_memory", lambda: 3 * GIB)
        archives.check_memory(2 * GIB, "its arrays")
    assert err.value.fix == archives.MEMORY_FIX


def test_the_memory_available_is_known_on_linux():
    free = archives.available_memory()
    total = next(line for line in Path("/proc/meminfo").read_text().splitlines() if line.startswith("MemTotal:"))
    assert isinstance(free, int) and 0 < free <= int(total.split()[1]) * 1024
