"""The run log's format on the reading side: the CSV read in chunks of rows, or whole.

Rules: one parser (:func:`iter_chunks`) reads a log front to back in chunks of a fixed
number of rows, each a :class:`LogChunk` (a :class:`~drivers.run_log.trace.RunTrace` of
those rows, where they start, and the line of each); :func:`read_run_log` is those chunks
joined into one trace (sized from the file's line count). Every malformed cell, ragged row
or missing column is a :class:`~drivers.run_log.trace.RunLogError` naming the file, the
line and the column, raised in file order whatever the chunk size; a last line without a
newline (a writer stopped mid-row) is left out and marks the log ``truncated``. A chunk's
memory is its rows' (:data:`CHUNK_ROWS` rows: about ``(8 + 24 J)`` bytes each), whatever
the length of the log.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from drivers.run_log.trace import RunLogError, RunTrace, _Columns

__all__ = ["CHUNK_ROWS", "LogChunk", "is_run_log", "iter_chunks", "read_run_log"]

#: Rows per chunk of :func:`iter_chunks` (the streaming replay's unit of reading).
CHUNK_ROWS = 4096


@dataclass(frozen=True)
class LogChunk:
    """Consecutive rows of a run log.

    Attributes
    ----------
    start : int
        Index of the first row among the log's rows (0 = the first after the header).
    lines : ndarray of int, shape (M,)
        The file line of each row (1 = the first line, comments counted).
    trace : RunTrace
        The rows; ``stop_reason`` is the last non-empty ``stop`` cell read so far, and
        ``truncated`` is set on the last chunk of a log cut off mid-row.
    """

    start: int
    lines: NDArray[np.int64]
    trace: RunTrace

    @property
    def end(self) -> int:
        """Index after the last row."""
        return self.start + self.trace.n_cycles


def read_run_log(source: str | os.PathLike[str] | IO[str]) -> RunTrace:
    """Read the streamer's CSV log into a :class:`RunTrace`.

    Parameters
    ----------
    source : path or text file
        The log (``hermite stream --log RUN.csv``).

    Returns
    -------
    RunTrace

    Raises
    ------
    RunLogError
        Missing columns, a non-numeric cell or a ragged row; the message names the file,
        the line and the column. A last line with no newline after it is not read (the
        writer was stopped mid-row, and a number in it may be cut short): that row is left
        out and ``truncated`` is set.

    Examples
    --------
    >>> import io
    >>> log = "time,flags,stop,a:cmd,a:ref,a:meas,a:vel,a:err\\n0,,,0,0,0,0,0\\n0.01,,,0.1,0"
    >>> trace = read_run_log(io.StringIO(log))
    >>> trace.time.size, trace.truncated
    (1, True)
    """
    hint = _line_count(Path(source)) if isinstance(source, (str, os.PathLike)) else None
    chunks = iter_chunks(source)
    last = next(chunks).trace  # there is one chunk at least
    columns = _Columns(len(last.joint_names), hint)
    columns.extend(last)
    for chunk in chunks:
        last = chunk.trace
        columns.extend(last)
    return columns.trace(last.joint_names, last.stop_reason, last.truncated)


def iter_chunks(
    source: str | os.PathLike[str] | IO[str], chunk_rows: int = CHUNK_ROWS
) -> Iterator[LogChunk]:
    """The rows of a run log, front to back, ``chunk_rows`` at a time.

    Every chunk but the last has ``chunk_rows`` rows; the last may have fewer, or none: a
    log with a header only gives one empty chunk, and a cut last line that follows a full
    chunk gives an empty last chunk that says so (``truncated``). A path is opened here and
    closed when the iteration ends (or the generator is closed).

    Raises
    ------
    RunLogError
        As :func:`read_run_log`, when the chunk holding the bad row is read.
    """
    if chunk_rows < 1:
        raise ValueError(f"chunk_rows must be at least 1, got {chunk_rows}")
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        with open(path, newline="", encoding="utf-8") as f:
            yield from _chunks(f, str(path), chunk_rows)
    else:
        yield from _chunks(source, getattr(source, "name", "<log>"), chunk_rows)


def _line_count(path: Path) -> int | None:
    """Lines in the file (an upper bound of its rows, so the trace is one block), or None."""
    try:
        with open(path, "rb") as f:
            return sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b"")) + 1
    except OSError:
        return None


def is_run_log(path: str | os.PathLike[str]) -> bool:
    """Whether the file at ``path`` starts with a run log's header (comments skipped)."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next((row for row in reader if not _skipped(row)), None)
            _layout(header, os.fspath(path), reader.line_num)
    except (OSError, UnicodeDecodeError, RunLogError, csv.Error):
        return False
    return True


def _skipped(row: list[str]) -> bool:
    """A blank line or a ``#`` comment line (no cell of a run log starts with ``#``)."""
    return not row or row[0].lstrip().startswith("#")


class _Lines:
    """A text file's lines, remembering whether the last one read ended with a newline."""

    def __init__(self, f: IO[str]) -> None:
        self._f = f
        self.ended = True

    def __iter__(self) -> Iterator[str]:
        for line in self._f:
            self.ended = line.endswith(("\n", "\r"))
            yield line


@dataclass
class _Layout:
    """Where a log's columns are (from its header)."""

    where: str
    header: list[str]
    names: tuple[str, ...]
    index: dict[str, int]
    cols: dict[str, list[int]] = field(default_factory=dict)

    def cell(self, row: list[str], i: int, lineno: int) -> float:
        text = row[i].strip()
        if not text:
            return math.nan
        try:
            return float(text)
        except ValueError:
            raise RunLogError(
                f"{self.where}: line {lineno}, column {self.header[i]!r}: {text!r} is not a number"
            ) from None

    def values(self, row: list[str], kind: str, lineno: int) -> list[float]:
        return [self.cell(row, i, lineno) for i in self.cols[kind]]


def _layout(header: list[str] | None, where: str, line: int) -> _Layout:
    if not header:
        raise RunLogError(f"{where}: empty file; expected the streamer's CSV log header")
    at = f"{where}: line {line}"  # the header's line, comment lines counted
    index = {name: i for i, name in enumerate(header)}
    for key in ("time", "flags", "stop"):
        if key not in index:
            raise RunLogError(f"{at}: no {key!r} column; is this a run log?")
    names = tuple(h[: -len(":cmd")] for h in header if h.endswith(":cmd"))
    if not names:
        raise RunLogError(f"{at}: no '<joint>:cmd' columns; is this a run log?")
    layout = _Layout(where, header, names, index)
    for kind in ("cmd", "ref", "meas"):
        missing = [f"{n}:{kind}" for n in names if f"{n}:{kind}" not in index]
        if missing:
            raise RunLogError(f"{at}: missing column(s) {', '.join(missing)}")
        layout.cols[kind] = [index[f"{n}:{kind}"] for n in names]
    return layout


def _chunks(f: IO[str], where: str, chunk_rows: int) -> Iterator[LogChunk]:
    lines = _Lines(f)
    reader = csv.reader(lines)
    header = next((row for row in reader if not _skipped(row)), None)
    layout = _layout(header, where, reader.line_num)
    n_joints, vocabulary = len(layout.names), dict[str, int]()
    columns = _Columns(n_joints, chunk_rows, vocabulary)
    numbers = np.empty(chunk_rows, dtype=np.int64)
    start, stop = 0, ""
    i_time, i_flags, i_stop = (layout.index[k] for k in ("time", "flags", "stop"))
    for row in reader:
        lineno = reader.line_num
        if _skipped(row):
            continue
        if not lines.ended:
            # The streamer ends every row with a newline: a line without one is the file's
            # last, cut off mid-row (its last number may be cut short too), so it is left out.
            yield _chunk(columns, numbers, start, layout.names, stop, True)
            return
        if len(row) != len(layout.header):
            raise RunLogError(
                f"{where}: line {lineno}: {len(row)} cells, the header has {len(layout.header)}"
            )
        numbers[columns.size] = lineno
        columns.append(
            layout.cell(row, i_time, lineno),
            layout.values(row, "cmd", lineno),
            layout.values(row, "ref", lineno),
            layout.values(row, "meas", lineno),
            row[i_flags],
        )
        stop = row[i_stop] or stop
        if columns.full:
            yield _chunk(columns, numbers, start, layout.names, stop, False)
            start += columns.size
            columns = _Columns(n_joints, chunk_rows, vocabulary)
            numbers = np.empty(chunk_rows, dtype=np.int64)
    if columns.size or start == 0:
        yield _chunk(columns, numbers, start, layout.names, stop, False)


def _chunk(
    columns: _Columns,
    numbers: NDArray[np.int64],
    start: int,
    names: tuple[str, ...],
    stop: str,
    truncated: bool,
) -> LogChunk:
    return LogChunk(start, numbers[: columns.size], columns.trace(names, stop, truncated))
