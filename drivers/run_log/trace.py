"""The run log's format on the reading side: :class:`RunTrace` and :func:`read_run_log`.

Rules: a trace is columns of numpy arrays (8 bytes a number, one small integer a cycle for
its flags, however long the run; no Python object per cycle); the reader sizes its columns
from the file's line count, names the file, the line and the column of anything malformed,
and leaves out a last line that has no newline (a writer stopped mid-row).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.errors import DriverError
from trajectory.errors import InvalidInput

__all__ = [
    "BLOCK_ROWS",
    "COLUMN_GROUPS",
    "STOPPING",
    "FlagColumn",
    "RunLogError",
    "RunTrace",
    "is_run_log",
    "read_run_log",
]

FloatArray = NDArray[np.float64]

#: The per-joint column groups of a row, in file order (``err`` is ``ref - meas``).
COLUMN_GROUPS = ("cmd", "ref", "meas", "vel", "err")
#: The flag that marks a cycle of a controlled stop.
STOPPING = "stopping"


class RunLogError(DriverError, InvalidInput):
    """A run log CSV is malformed; the message names the file, the line and the column."""


#: Rows per storage block of a trace whose length is not known in advance.
BLOCK_ROWS = 16_384


class FlagColumn(Sequence[str]):
    """The per-cycle flags of a trace, stored as one small integer a cycle.

    Behaves as a tuple of the ``;``-joined flag strings (``""``, ``"read_failed"``,
    ``"stopping;done"`` ...): indexing, iteration and ``==`` with a tuple or list work;
    :meth:`has` tests every cycle for one flag at once.

    Parameters
    ----------
    codes : ndarray of unsigned int, shape (N,)
        Index into ``names`` per cycle.
    names : tuple of str
        The distinct flag strings.
    """

    __slots__ = ("codes", "names")

    def __init__(self, codes: NDArray[np.unsignedinteger], names: tuple[str, ...]) -> None:
        self.codes = codes
        self.names = names

    @classmethod
    def of(cls, flags: Iterable[str]) -> FlagColumn:
        """The column of the flag strings ``flags`` (one per cycle)."""
        vocabulary: dict[str, int] = {}
        codes = [vocabulary.setdefault(f, len(vocabulary)) for f in flags]
        return cls(np.asarray(codes, dtype=_code_type(len(vocabulary))), tuple(vocabulary))

    def has(self, flag: str) -> NDArray[np.bool_]:
        """Per cycle, whether its flags include ``flag`` (one of the ``;``-separated words)."""
        per_name = np.array([flag in name.split(";") for name in self.names], dtype=bool)
        if not per_name.size:
            return np.zeros(self.codes.shape[0], dtype=bool)
        out: NDArray[np.bool_] = per_name[self.codes]
        return out

    def __len__(self) -> int:
        return int(self.codes.shape[0])

    @overload
    def __getitem__(self, index: int) -> str: ...
    @overload
    def __getitem__(self, index: slice) -> FlagColumn: ...
    def __getitem__(self, index: int | slice) -> str | FlagColumn:
        if isinstance(index, slice):
            return FlagColumn(self.codes[index], self.names)
        return self.names[int(self.codes[index])]

    def __iter__(self) -> Iterator[str]:
        names = self.names
        return (names[c] for c in self.codes.tolist())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, FlagColumn | tuple | list):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"FlagColumn({tuple(self)!r})" if len(self) <= 8 else f"FlagColumn(<{len(self)}>)"


def _code_type(n_names: int) -> type[np.unsignedinteger]:
    return np.uint8 if n_names <= 1 << 8 else np.uint16 if n_names <= 1 << 16 else np.uint32


class _Columns:
    """Rows of a trace gathered into numpy blocks (8 bytes a number, a small code a flag).

    With ``capacity`` (the row count, when known) one block holds everything and the trace
    is a view of it; otherwise blocks of :data:`BLOCK_ROWS` rows are joined once, by
    :meth:`trace`, which then keeps the joined arrays as its only block.
    """

    def __init__(self, n_joints: int, capacity: int | None = None) -> None:
        self.n = n_joints
        self.size = 0  # rows in all blocks
        self._done: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[Any]]] = []
        self._fill = 0
        self._vocabulary: dict[str, int] = {}
        self._new_block(max(1, capacity if capacity is not None else BLOCK_ROWS))

    def _new_block(self, rows: int) -> None:
        self._time = np.empty(rows)
        self._cmd, self._ref, self._meas = (np.empty((rows, self.n)) for _ in range(3))
        self._codes: NDArray[Any] = np.empty(rows, dtype=np.uint8)
        self._fill = 0

    def _block(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[Any]]:
        n = self._fill
        return self._time[:n], self._cmd[:n], self._ref[:n], self._meas[:n], self._codes[:n]

    def append(
        self,
        time: float,
        command: ArrayLike,
        reference: ArrayLike | None,
        measured: ArrayLike | None,
        flags: str,
    ) -> None:
        if self._fill == self._time.shape[0]:
            self._done.append(self._block())
            self._new_block(BLOCK_ROWS)
        i = self._fill
        code = self._vocabulary.setdefault(flags, len(self._vocabulary))
        if code > np.iinfo(self._codes.dtype).max:
            self._codes = self._codes.astype(_code_type(code + 1))
        self._time[i] = time
        self._cmd[i] = command
        self._ref[i] = np.nan if reference is None else reference
        self._meas[i] = np.nan if measured is None else measured
        self._codes[i] = code
        self._fill += 1
        self.size += 1

    def trace(self, joint_names: tuple[str, ...], stop_reason: str, truncated: bool) -> RunTrace:
        blocks = [*self._done, self._block()]
        if len(blocks) > 1:  # join once; the joined arrays become the only block
            kind = _code_type(len(self._vocabulary))
            joined = tuple(np.concatenate([b[k] for b in blocks]) for k in range(4))
            codes = np.concatenate([b[4].astype(kind) for b in blocks])
            self._done = []
            self._time, self._cmd, self._ref, self._meas = joined
            self._codes, self._fill = codes, codes.shape[0]
            blocks = [self._block()]
        time, cmd, ref, meas, codes = blocks[0]
        flags = FlagColumn(codes, tuple(self._vocabulary))
        return RunTrace(
            joint_names=joint_names,
            time=time,
            command=cmd,
            reference=ref,
            measured=meas,
            stopping=flags.has(STOPPING),
            flags=flags,
            stop_reason=stop_reason,
            truncated=truncated,
        )


@dataclass(frozen=True, eq=False)
class RunTrace:
    """Per-cycle record of a run: what was commanded, what was meant, what was measured.

    Attributes
    ----------
    joint_names : tuple of str
        Joint order of the columns.
    time : ndarray, shape (N,)
        Timeline time of each cycle, s (0 = first cycle).
    command : ndarray, shape (N, J)
        Goal positions sent (rad), each meant for one period later.
    reference : ndarray, shape (N, J)
        Reference positions at ``time`` (rad); NaN where unknown.
    measured : ndarray, shape (N, J)
        Read-back positions (rad); NaN where every read of the cycle failed.
    stopping : ndarray of bool, shape (N,)
        The cycle belongs to a controlled stop (tracking is not judged there).
    flags : FlagColumn, length N
        The streamer's flags per cycle (``"clamped"``, ``"read_failed"``, ``"splice"``...),
        ``;``-joined, one small integer a cycle (a tuple of str is converted).
    stop_reason : str
        Why the run ended (a :class:`drivers.StopReason` value), or ``""`` if unknown (a
        log cut short).
    truncated : bool
        The file's last line had no newline after it: cut off mid-row (a process killed while
        writing it), so it is left out; :func:`read_run_log` sets it.
    """

    joint_names: tuple[str, ...]
    time: FloatArray
    command: FloatArray
    reference: FloatArray
    measured: FloatArray
    stopping: NDArray[np.bool_]
    flags: FlagColumn = field(default_factory=lambda: FlagColumn.of(()))
    stop_reason: str = ""
    truncated: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.flags, FlagColumn):  # a tuple or list of str
            object.__setattr__(self, "flags", FlagColumn.of(self.flags))

    @property
    def error(self) -> FloatArray:
        """Tracking error ``reference - measured`` per cycle and joint, rad (NaN where
        unknown); the sign convention of the streamer's log and of ROS."""
        out: FloatArray = self.reference - self.measured
        return out

    @property
    def n_cycles(self) -> int:
        """Number of cycles ``N``."""
        return int(self.time.shape[0])

    @property
    def stop_time(self) -> float | None:
        """Time of the first cycle of a controlled stop, s (None when there was none)."""
        idx = np.flatnonzero(self.stopping)
        return float(self.time[idx[0]]) if idx.size else None

    def reorder(self, joint_names: Sequence[str], *, what: str = "the run log") -> RunTrace:
        """This trace with its joint columns in the order of ``joint_names`` (same set).

        Raises
        ------
        trajectory.errors.InvalidInput
            When a joint is missing on either side (the message lists them).
        """
        from dataclasses import replace

        from trajectory.waypoints import match_joints

        names = tuple(joint_names)
        if names == self.joint_names:
            return self
        perm = match_joints(self.joint_names, names, what=what)
        return replace(
            self,
            joint_names=names,
            command=self.command[:, perm],
            reference=self.reference[:, perm],
            measured=self.measured[:, perm],
        )

    def measured_at(self, times: ArrayLike) -> FloatArray:
        """Measured positions linearly interpolated at ``times`` (s), shape ``(M, J)``.

        NaN outside the span of valid readings of a joint (gaps inside are bridged).
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        out = np.full((t.size, len(self.joint_names)), np.nan)
        for k in range(len(self.joint_names)):
            col = self.measured[:, k]
            ok = np.isfinite(col)
            if ok.sum() >= 2:
                t_ok = self.time[ok]
                inside = (t >= t_ok[0]) & (t <= t_ok[-1])
                out[inside, k] = np.interp(t[inside], t_ok, col[ok])
        return out

    @classmethod
    def from_rows(
        cls,
        joint_names: Sequence[str],
        rows: Iterable[tuple[float, ArrayLike, ArrayLike | None, ArrayLike | None, bool]],
        *,
        stop_reason: str = "",
    ) -> RunTrace:
        """Build a trace from ``(time, command, reference, measured, stopping)`` rows.

        ``reference`` or ``measured`` may be None (NaN in the trace).
        """
        names = tuple(joint_names)
        columns = _Columns(len(names))
        for time, command, reference, measured, stopping in rows:
            columns.append(time, command, reference, measured, STOPPING if stopping else "")
        return columns.trace(names, stop_reason, False)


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
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        with open(path, newline="", encoding="utf-8") as f:
            return _parse(f, str(path), _line_count(path))
    return _parse(source, getattr(source, "name", "<log>"))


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


def _parse(f: IO[str], where: str, lines_hint: int | None = None) -> RunTrace:
    lines = _Lines(f)
    reader = csv.reader(lines)
    header = next((row for row in reader if not _skipped(row)), None)
    layout = _layout(header, where, reader.line_num)
    columns = _Columns(len(layout.names), lines_hint)
    stop = ""
    truncated = False
    for row in reader:
        lineno = reader.line_num
        if _skipped(row):
            continue
        if not lines.ended:
            # The streamer ends every row with a newline: a line without one is the file's
            # last, cut off mid-row (its last number may be cut short too), so it is left out.
            truncated = True
            break
        if len(row) != len(layout.header):
            raise RunLogError(
                f"{where}: line {lineno}: {len(row)} cells, the header has {len(layout.header)}"
            )
        columns.append(
            layout.cell(row, layout.index["time"], lineno),
            layout.values(row, "cmd", lineno),
            layout.values(row, "ref", lineno),
            layout.values(row, "meas", lineno),
            row[layout.index["flags"]],
        )
        stop = row[layout.index["stop"]] or stop
    return columns.trace(layout.names, stop, truncated)
