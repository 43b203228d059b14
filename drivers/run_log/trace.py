"""A run in memory: :class:`RunTrace`, its columns and flags.

Rules: a trace is columns of numpy arrays (8 bytes a number, one small integer a cycle for
its flags, however long the run; no Python object per cycle). The CSV reader is
:mod:`drivers.run_log.chunks`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.errors import DriverError
from trajectory.errors import InvalidInput

__all__ = ["BLOCK_ROWS", "COLUMN_GROUPS", "STOPPING", "FlagColumn", "RunLogError", "RunTrace"]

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

    def __init__(
        self, n_joints: int, capacity: int | None = None, vocabulary: dict[str, int] | None = None
    ) -> None:
        self.n = n_joints
        self.size = 0  # rows in all blocks
        self._done: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray, NDArray[Any]]] = []
        self._fill = 0
        # flag string -> code; shared by the chunks of one log, so their codes agree
        self._vocabulary: dict[str, int] = {} if vocabulary is None else vocabulary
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

    @property
    def full(self) -> bool:
        """The current block is full (a chunk of its capacity is complete)."""
        return self._fill == self._time.shape[0]

    def extend(self, chunk: RunTrace) -> None:
        """Append the rows of ``chunk``: the next chunk of one log (its flag names extend
        this vocabulary, in order, so its codes are this vocabulary's)."""
        for name in chunk.flags.names[len(self._vocabulary) :]:
            self._vocabulary[name] = len(self._vocabulary)
        n = chunk.n_cycles
        if self._fill + n > self._time.shape[0]:
            self._done.append(self._block())
            self._new_block(max(n, BLOCK_ROWS))
        a, b = self._fill, self._fill + n
        self._time[a:b], self._cmd[a:b] = chunk.time, chunk.command
        self._ref[a:b], self._meas[a:b] = chunk.reference, chunk.measured
        codes = chunk.flags.codes
        if codes.dtype.itemsize > self._codes.dtype.itemsize:
            self._codes = self._codes.astype(codes.dtype)
        self._codes[a:b] = codes
        self._fill, self.size = b, self.size + n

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
