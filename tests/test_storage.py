"""Atomic writes: fsync'd before and after the rename, nothing left on failure, one code path;
output locations checked before any work."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from fiasco_sim import storage
from fiasco_sim.errors import FiascoError
from fiasco_sim.storage import (
    AtomicFile,
    atomic_open,
    atomic_path,
    check_output_dir,
    check_output_file,
    write_json,
    write_npz,
)

PACKAGE = Path(storage.__file__).parent


@pytest.fixture
def events(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, str]]:
    """Record every fsync (of a file or a directory) and rename, in order."""
    seen: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        target = Path(os.readlink(f"/proc/self/fd/{fd}"))
        seen.append(("fsync-dir" if target.is_dir() else "fsync-file", target.name))
        real_fsync(fd)

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        seen.append(("replace", Path(dst).name))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    return seen


def _write(kind: str, path: Path) -> None:
    if kind == "json":
        write_json(path, {"a": 1})
    elif kind == "npz":
        write_npz(path, x=np.arange(3))
    elif kind == "open":
        with atomic_open(path, "w") as fh:
            fh.write("text")
    else:
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"bytes")


@pytest.mark.parametrize("kind", ["json", "npz", "open", "path"])
def test_writes_fsync_file_then_rename_then_directory(
    tmp_path: Path, events: list, kind: str
) -> None:
    path = tmp_path / "out" / "result.bin"
    _write(kind, path)
    assert path.is_file()
    kinds = [kind for kind, _ in events]
    assert kinds == ["fsync-file", "replace", "fsync-dir"]
    assert events[0][1].startswith(".result.bin.") and events[1][1] == "result.bin"
    assert events[2][1] == "out"
    assert [p.name for p in path.parent.iterdir()] == ["result.bin"]


def test_atomic_path_leaves_nothing_when_the_block_fails(tmp_path: Path, events: list) -> None:
    path = tmp_path / "result.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("crash while writing")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["result.txt"]
    assert events == []


def test_commit_leaves_nothing_when_fsync_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "result.txt"
    path.write_text("old")

    def broken(fd: int) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "fsync", broken)
    with pytest.raises(OSError, match="Input/output"), atomic_open(path, "w") as fh:
        fh.write("new")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["result.txt"]


def test_atomic_file_commit_and_discard(tmp_path: Path, events: list) -> None:
    kept, dropped = AtomicFile(tmp_path / "a.mp4"), AtomicFile(tmp_path / "b.mp4")
    assert kept.tmp.suffix == ".mp4" and kept.tmp.parent == tmp_path
    kept.tmp.write_bytes(b"video")
    dropped.tmp.write_bytes(b"partial")
    assert kept.commit() == tmp_path / "a.mp4"
    dropped.discard()
    assert [p.name for p in tmp_path.iterdir()] == ["a.mp4"]
    assert oct((tmp_path / "a.mp4").stat().st_mode & 0o777) != oct(
        0o600
    )  # not mkstemp's private mode
    assert [kind for kind, _ in events] == ["fsync-file", "replace", "fsync-dir"]


def test_one_temp_and_rename_in_the_package() -> None:
    pattern = re.compile(r"os\.replace\(|os\.rename\(|\.rename\(|mkstemp\(|NamedTemporaryFile\(")
    offenders = [
        str(p.relative_to(PACKAGE))
        for p in PACKAGE.rglob("*.py")
        if p.name != "storage.py" and pattern.search(p.read_text(encoding="utf-8"))
    ]
    assert offenders == []


def test_check_output_locations(tmp_path: Path) -> None:
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checking creates nothing
    assert check_output_file(tmp_path / "new" / "x.png", "--out") == tmp_path / "new" / "x.png"
    for bad in (a_file / "x", a_file, a_file / "x" / "y"):
        with pytest.raises(FiascoError, match="file.txt' exists and is not a directory") as info:
            check_output_dir(bad, "--out")
        assert "\n" not in str(info.value) and str(info.value).startswith("--out ")
    with pytest.raises(FiascoError, match="is a directory"):
        check_output_file(tmp_path, "--video")
    with pytest.raises(FiascoError, match="exists and is not a directory"):
        check_output_file(a_file / "v.mp4", "--video")


def test_check_output_dir_not_writable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != tmp_path and real_access(p, mode))
    with pytest.raises(FiascoError, match="is not writable"):
        check_output_dir(tmp_path / "run" / "deeper")
