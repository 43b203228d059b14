"""The run log's format on the writing side: one :class:`LogRow` per cycle, and its sinks.

Rules: the streamer makes one row per cycle and hands it to every sink; the CSV writer
flushes each row (append-only: the file is complete up to the last cycle even when the
process dies) and reports a failed write as :class:`LogWriteFailed`, naming the file; a file
it opened itself is then cut back to its last whole row (a full disk takes part of a row);
the in-memory recorder gives the same :class:`~drivers.run_log.trace.RunTrace` the reader
gives for the file.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Protocol

import numpy as np
from numpy.typing import NDArray

from drivers.errors import DriverError
from drivers.run_log.trace import COLUMN_GROUPS, RunTrace, _Columns

__all__ = ["LogRow", "LogSink", "LogWriteFailed", "RunLogWriter", "TraceRecorder"]

FloatArray = NDArray[np.float64]


class LogWriteFailed(DriverError, OSError):
    """Writing the run log failed (a full disk, a lost network share); names the file.

    Attributes
    ----------
    path : Path
        The log file.
    cause : OSError
        What the write raised.
    """

    def __init__(self, path: Path, cause: OSError) -> None:
        detail = cause.strerror or str(cause) or type(cause).__name__
        super().__init__(f"cannot write the run log {path}: {detail}")
        self.path = path
        self.cause = cause


@dataclass(frozen=True)
class LogRow:
    """One cycle of a run, as the streamer hands it to its sinks.

    Attributes
    ----------
    cycle : int
    time : float
        Timeline time, s (0 = first cycle).
    clock : float
        The streamer clock's ``now()`` when the row was made, s.
    command : ndarray (J,)
        Goal sent this cycle (rad), meant for one period later.
    reference, measured, velocity : ndarray (J,) or None
        Reference at ``time`` (rad), read-back position (rad) and velocity (rad/s); None
        where unknown (no reading, or a row that ends the run before the read).
    flags : tuple of str
        ``"stopping"``, ``"clamped"``, ``"read_failed"``, ``"splice"``, ``"done"``...
    stop : str
        The stop reason on the run's last row, else ``""``.
    """

    cycle: int
    time: float
    clock: float
    command: FloatArray
    reference: FloatArray | None = None
    measured: FloatArray | None = None
    velocity: FloatArray | None = None
    flags: tuple[str, ...] = ()
    stop: str = ""


class LogSink(Protocol):
    """Where the streamer sends its rows (:class:`RunLogWriter`, :class:`TraceRecorder`)."""

    def write(self, row: LogRow) -> None:
        """Take one row."""
        ...

    def close(self) -> None:
        """No more rows."""
        ...


class RunLogWriter:
    """The CSV run log: header at once, then one row per :meth:`write`, each flushed.

    Parameters
    ----------
    path : path
        The file (created or replaced).
    joint_names : sequence of str
    file : text file, optional
        Write there instead of opening ``path`` (``path`` still names it in errors). The
        writer owns it: :meth:`close`, or a failed write, closes it (it is not cut back to
        whole rows, as a file opened here is).

    Raises
    ------
    LogWriteFailed
        From the constructor or :meth:`write`, when the file cannot be written.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        joint_names: Sequence[str],
        *,
        file: IO[str] | None = None,
    ) -> None:
        self.path = Path(path)
        self._n = len(joint_names)
        self._own = False  # a file opened here is cut back to whole rows on failure
        self._whole = 0  # bytes of whole rows flushed so far (header included)
        self._line = io.StringIO()  # one row's CSV text, written to the file in one piece
        self._rows = csv.writer(self._line)
        self._f: IO[str] | None = None
        try:
            f = file if file is not None else open(self.path, "w", newline="", encoding="utf-8")  # noqa: SIM115
            self._f, self._own = f, file is None
            header = ["cycle", "time", "clock", "flags", "stop"]
            for suffix in COLUMN_GROUPS:
                header += [f"{name}:{suffix}" for name in joint_names]
            self._put(f, header)
        except OSError as exc:
            self._abandon()
            raise LogWriteFailed(self.path, exc) from exc

    def _put(self, f: IO[str], cells: list[str]) -> None:
        """Write one row to ``f`` and flush it; count its bytes once they are in the file."""
        self._line.seek(0)
        self._line.truncate()
        self._rows.writerow(cells)
        text = self._line.getvalue()
        f.write(text)
        f.flush()
        self._whole += len(text.encode("utf-8"))

    def _fmt(self, a: FloatArray | None) -> list[str]:
        return [""] * self._n if a is None else [f"{x:.6f}" for x in a]

    def write(self, row: LogRow) -> None:
        """Append ``row`` and flush it (after a failure, every further write is skipped)."""
        if self._f is None:
            return
        err = (
            None if row.reference is None or row.measured is None else row.reference - row.measured
        )
        cells = [
            str(row.cycle),
            f"{row.time:.6f}",
            f"{row.clock:.6f}",
            ";".join(row.flags),
            row.stop,
        ]
        for values in (row.command, row.reference, row.measured, row.velocity, err):
            cells += self._fmt(values)
        try:
            self._put(self._f, cells)
        except OSError as exc:
            self._abandon()
            raise LogWriteFailed(self.path, exc) from exc

    def _abandon(self) -> None:
        f, self._f = self._f, None
        if f is None:
            return
        fd = -1
        if self._own:  # the same file after close, whatever its path names by then
            with contextlib.suppress(OSError, ValueError, AttributeError):  # no descriptor: no cut
                fd = os.dup(f.fileno())
        with contextlib.suppress(OSError):  # what did not fit is lost; the first error says so
            f.close()
        if fd >= 0:  # the part of a row the disk took: the log ends on its last whole row
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self._whole)
            os.close(fd)

    def close(self) -> None:
        """Close the file.

        Raises
        ------
        LogWriteFailed
            When the last buffered bytes cannot be written.
        """
        f, self._f = self._f, None
        if f is None:
            return
        try:
            f.close()
        except OSError as exc:
            raise LogWriteFailed(self.path, exc) from exc


class TraceRecorder:
    """The in-memory sink: keeps every row, gives the :class:`RunTrace` of the run.

    Parameters
    ----------
    joint_names : sequence of str
    """

    def __init__(self, joint_names: Sequence[str]) -> None:
        self.joint_names = tuple(joint_names)
        self._columns = _Columns(len(self.joint_names))
        self._stop = ""

    def write(self, row: LogRow) -> None:
        """Keep ``row``."""
        self._columns.append(
            row.time, row.command, row.reference, row.measured, ";".join(row.flags)
        )
        self._stop = row.stop or self._stop

    def close(self) -> None:
        """Nothing to release."""

    def trace(self) -> RunTrace:
        """Every row so far as a :class:`RunTrace`."""
        return self._columns.trace(self.joint_names, self._stop, False)
