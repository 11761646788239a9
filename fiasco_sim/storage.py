"""Atomic, durable file writes (a result file is either complete or absent, never half-written)
and the check commands make on an output location before they start."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from fiasco_sim.errors import FiascoError


class AtomicFile:
    """A temporary file beside ``path`` that replaces ``path`` on :meth:`commit`, or vanishes
    on :meth:`discard` — the one temp-and-rename in the package.

    :meth:`commit` makes the write durable: the temporary file is fsync'd before the rename
    and the directory after it, so after a crash ``path`` holds either the old or the new
    content, complete. For writers that outlive a ``with`` block (a video encoder); everything
    else uses :func:`atomic_path` / :func:`atomic_open`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.path.name}.", suffix=".tmp" + self.path.suffix, dir=self.path.parent
        )
        os.close(fd)
        self.tmp = Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.tmp, 0o666 & ~umask)  # mkstemp makes 0600; results should read like any file

    def commit(self) -> Path:
        """Flush the temporary file to disk, rename it onto ``path``, flush the directory.

        On failure the temporary file is removed and ``path`` is left as it was.
        """
        try:
            fd = os.open(self.tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(self.tmp, self.path)
        except BaseException:
            self.discard()
            raise
        _fsync_directory(self.path.parent)
        return self.path

    def discard(self) -> None:
        """Remove the temporary file; ``path`` is untouched."""
        with contextlib.suppress(FileNotFoundError):
            self.tmp.unlink()


def _fsync_directory(directory: Path) -> None:
    """Make a rename in ``directory`` durable. Some file systems refuse to fsync a directory
    (EINVAL); the rename itself has happened then, so that is not an error."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is fsync'd and renamed onto ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    target = AtomicFile(path)
    try:
        yield target.tmp
    except BaseException:
        target.discard()
        raise
    target.commit()


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike[str],
    mode: str = "w",
    encoding: str | None = None,
    newline: str | None = None,
) -> Iterator[IO[Any]]:  # IO[str] or IO[bytes], as ``mode`` says
    """Open a temporary file for writing; it replaces ``path`` only if the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, mode, encoding=encoding, newline=newline) as fh:
        yield fh


def check_output_dir(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """Fail now, in one line, if ``path`` cannot be (created as) a directory to write into.

    Commands call this before any work, so a bad output location is not found only when the
    results are written. ``option`` names the argument in the message.
    """
    path = Path(path)
    _check_writable(path, path, option)
    return path


def check_output_file(path: str | os.PathLike[str], option: str) -> Path:
    """Fail now, in one line, if the file ``path`` cannot be written (atomically, beside itself)."""
    path = Path(path)
    if path.is_dir():
        raise FiascoError(f"{option} {str(path)!r} is a directory")
    _check_writable(path.parent, path, option)
    return path


def _check_writable(directory: Path, shown: Path, option: str) -> None:
    existing = directory
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent  # the nearest ancestor that exists: the one mkdir starts from
    if not existing.is_dir():
        raise FiascoError(
            f"{option} {str(shown)!r}: {str(existing)!r} exists and is not a directory"
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        raise FiascoError(f"{option} {str(shown)!r}: directory {str(existing)!r} is not writable")


def write_json(path: str | os.PathLike[str], obj: object) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, sort_keys=False, default=_json_default)
        fh.write("\n")


def as_plain_json(obj: object) -> Any:
    """``obj`` as :func:`write_json` stores it and ``json.load`` reads it back (tuples as lists,
    paths and numpy values as the file holds them), for comparing with what a file holds."""
    return json.loads(json.dumps(obj, default=_json_default))


def write_csv(
    path: str | os.PathLike[str], rows: Iterable[Mapping[str, object]], columns: Sequence[str]
) -> Path:
    """Write ``rows`` as CSV with the header ``columns``, atomically.

    Floats get 6 decimals (``nan`` as ``nan``), so reruns compare byte for byte; a column a
    row lacks is left empty and keys outside ``columns`` are ignored.
    """

    def cell(value: object) -> object:
        return f"{value:.6f}" if isinstance(value, float) else value

    with atomic_open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: cell(row.get(k)) for k in columns})
    return Path(path)


def write_npz(path: str | os.PathLike[str], **arrays: np.ndarray) -> None:
    """Write arrays to an ``.npz`` file, atomically."""
    with atomic_open(path, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]  # (numpy's stub types **kwds as its allow_pickle flag)


def _json_default(o: object) -> object:
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
