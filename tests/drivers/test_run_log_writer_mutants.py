"""The CSV run log's cut back to whole rows when a write fails, pinned where mutation
testing found it loose (tools/mutation.py, module ``run_log``).

Oracles: the file's bytes against the CSV text of the rows written, worked out by hand
(the header and each row as :mod:`csv` writes them, ``\\r\\n`` line ends); a disk that takes
part of a write and then refuses (a short write, then ENOSPC, as the kernel does); the
descriptors of the process (none leaked, none of the caller's touched).
"""

from __future__ import annotations

import errno
import io
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import drivers.run_log.rows as rows_module
from drivers.run_log import LogRow, LogWriteFailed, RunLogWriter

HEADER = "cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas,a:vel,a:err\r\n"


def _row(i: int) -> LogRow:
    return LogRow(i, i / 100, 0.0, np.array([0.5]))


def _text(i: int) -> str:
    return f"{i},{i / 100:.6f},0.000000,,,0.500000,,,,\r\n"


class _Disk(io.FileIO):
    """A file on a disk with ``room`` bytes free: a write takes what fits, the next fails."""

    room = 0

    def write(self, data: Any) -> int:
        left = self.room - self.tell()
        if left <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(bytes(data)[:left])


def _opener(room: int, disk: type[io.FileIO] = _Disk):  # type: ignore[no-untyped-def]
    def open_(path: Any, mode: str, newline: str, encoding: str) -> io.TextIOWrapper:
        raw = disk(path, mode)
        raw.room = room  # type: ignore[attr-defined]
        return io.TextIOWrapper(io.BufferedWriter(raw), encoding=encoding, newline=newline)

    return open_


def _open_fds() -> set[int]:
    return {int(fd) for fd in os.listdir("/proc/self/fd")}


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc/self/fd")
def test_a_full_disk_leaves_the_header_and_the_whole_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # room for the header, two rows and half of the third: the file keeps exactly the
    # header and two rows (the half row the disk took is cut), no descriptor is left open
    whole = HEADER + _text(0) + _text(1)
    room = len(whole) + len(_text(2)) // 2
    monkeypatch.setattr(rows_module, "open", _opener(room), raising=False)
    path = tmp_path / "run.csv"
    before = _open_fds()
    writer = RunLogWriter(path, ("a",))
    writer.write(_row(0))
    writer.write(_row(1))
    with pytest.raises(LogWriteFailed, match="No space left on device") as info:
        writer.write(_row(2))
    assert info.value.path == path
    assert path.read_bytes() == whole.encode()
    writer.write(_row(3))  # skipped after the failure
    writer.close()
    assert path.read_bytes() == whole.encode()
    assert _open_fds() == before


def test_a_header_the_disk_takes_in_part_leaves_an_empty_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(rows_module, "open", _opener(10), raising=False)
    path = tmp_path / "run.csv"
    with pytest.raises(LogWriteFailed):
        RunLogWriter(path, ("a",))
    assert path.read_bytes() == b""


class _NullDevice(io.FileIO):
    """A character device (``/dev/null``): no truncation; the writes fail from the 3rd."""

    room = 0
    _writes = 0

    def write(self, data: Any) -> int:
        self._writes += 1
        if self._writes >= 3:
            raise OSError(errno.EIO, "Input/output error")
        return super().write(data)


def test_a_log_that_cannot_be_truncated_still_reports_the_write_failure(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # the cut fails (a device cannot be truncated): the write's own failure is reported
    if not Path("/dev/null").exists():
        pytest.skip("needs /dev/null")
    monkeypatch.setattr(rows_module, "open", _opener(0, _NullDevice), raising=False)
    writer = RunLogWriter("/dev/null", ("a",))
    writer.write(_row(0))
    with pytest.raises(LogWriteFailed, match="Input/output error"):
        writer.write(_row(1))


class _NoDescriptor(io.TextIOWrapper):
    """An opened log whose writes fail and which has no descriptor to cut (``fileno``
    raises ``error``, or is missing altogether)."""

    error: BaseException | None = None

    def write(self, text: str) -> int:
        if text.startswith("0,"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(text)

    def fileno(self) -> int:
        if self.error is None:
            raise AttributeError("fileno")
        raise self.error


@pytest.mark.parametrize(
    "error",
    [
        OSError(errno.EBADF, "Bad file descriptor"),
        ValueError("I/O operation on closed file"),
        None,  # no fileno at all
    ],
    ids=["oserror", "valueerror", "attributeerror"],
)
def test_a_log_without_a_descriptor_is_not_cut_and_the_failure_reported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: BaseException | None
) -> None:
    def open_(path: Any, mode: str, newline: str, encoding: str) -> io.TextIOWrapper:
        f = _NoDescriptor(io.BytesIO(), encoding=encoding, newline=newline)
        f.error = error
        return f

    monkeypatch.setattr(rows_module, "open", open_, raising=False)
    writer = RunLogWriter(tmp_path / "run.csv", ("a",))
    with pytest.raises(LogWriteFailed, match="No space left on device"):
        writer.write(_row(0))


def test_a_callers_file_is_neither_cut_nor_its_descriptor_closed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a file handed in (file=) that fails: the writer does not truncate or close any
    # descriptor (the caller's file is the caller's)
    calls: list[tuple[str, tuple[Any, ...]]] = []
    for name in ("ftruncate", "close", "dup"):
        real = getattr(os, name)

        def spy(*args: Any, _name: str = name, _real: Any = real) -> Any:
            calls.append((_name, args))
            return _real(*args)

        monkeypatch.setattr(os, name, spy)
    raw = _Disk(tmp_path / "given.csv", "w")
    raw.room = len(HEADER) + 5
    given = io.TextIOWrapper(io.BufferedWriter(raw), encoding="utf-8", newline="")
    writer = RunLogWriter(tmp_path / "given.csv", ("a",), file=given)
    with pytest.raises(LogWriteFailed):
        writer.write(_row(0))
    assert calls == []


def test_the_cut_works_in_a_process_without_stdin(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a daemon may run with descriptor 0 closed: the duplicate the cut is made through is
    # then descriptor 0, a valid one
    whole = HEADER + _text(0)
    monkeypatch.setattr(rows_module, "open", _opener(len(whole) + 3), raising=False)
    path = tmp_path / "run.csv"
    writer = RunLogWriter(path, ("a",))
    writer.write(_row(0))
    saved = os.dup(0)
    try:
        os.close(0)
        with pytest.raises(LogWriteFailed):
            writer.write(_row(1))
        with pytest.raises(OSError, match="Bad file descriptor"):
            os.fstat(0)  # the duplicate was closed after the cut
    finally:
        os.dup2(saved, 0)
        os.close(saved)
    assert path.read_bytes() == whole.encode()
