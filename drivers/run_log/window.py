"""A run log too long to hold: read in chunks, its reference played from a window of knots.

``hermite replay RUN.csv`` reads the log several times front to back instead of keeping it:
:func:`scan_run_log` once (every row parsed and checked; what the replay needs to know in
advance), then, while the replay runs, :class:`LogReference` (the recorded reference as a
motion) and :class:`RecordedRows` (the recorded rows the comparison needs), each through
its own :func:`~drivers.run_log.chunks.iter_chunks`.

Rules
-----
- Same answers as the whole-log functions, bit for bit: :class:`LogReference` evaluates
  the same segments, with the same Catmull–Rom tangents, as
  :func:`~drivers.run_log.compare.reference_trajectory` of the whole trace, whatever the
  chunk size (each tangent depends on its two neighbouring knots only).
- Memory independent of the log's length: a chunk of rows being read, the knots of the
  last :data:`WINDOW_HISTORY` seconds before the latest query and of the chunk ahead of it,
  and the three last knots (the goal). A query before the window (rare: after a splice or a
  rejoin looked back) reads the log again from its start.
- The bound, for ``J`` joints at ``R`` Hz (C = :data:`~drivers.run_log.chunks.CHUNK_ROWS`):
  a chunk of rows, ``C (8 + 24 J)`` bytes; the reference window, ``(C + 2 R) 8 (1 + 2 J)``;
  the comparison's window of recorded rows, ``2 C (9 + 8 J)``, and its plotted cycles,
  ``20 000 (8 + 24 J)``; and, before the replay starts, the lookahead fit's knots,
  ``2000 (R / 2 + 3) 8 (1 + 2 J)``. At six joints and 200 Hz: about 25 MB at the peak
  (the lookahead fit's 21 MB), for a log of any length.
- A log to replay must be in time order: row times non-decreasing, reference times (the
  cycles with a reference, before a stop) increasing; the scan names the line that is not.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import IO

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers._samples import Samples
from drivers.run_log.chunks import CHUNK_ROWS, LogChunk, iter_chunks
from drivers.run_log.trace import RunLogError, RunTrace
from trajectory.hermite import HermiteSampler, _DerivativeMethods
from trajectory.hermite_compact import CompactHermite

__all__ = [
    "MAX_RECORDED_LEAD",
    "WINDOW_HISTORY",
    "LogReference",
    "LogScan",
    "knot_blocks",
    "lead_span",
    "live_rows",
    "reference_rows",
    "reordered_chunks",
    "scan_run_log",
]

FloatArray = NDArray[np.float64]
Source = str | os.PathLike[str]

#: Longest lookahead :func:`~drivers.run_log.compare.recorded_lookahead` searches for, s.
MAX_RECORDED_LEAD = 0.5
#: Seconds of knots :class:`LogReference` keeps behind its latest query.
WINDOW_HISTORY = 2.0
#: A lookahead candidate this far (s) before the latest reference time is surely inside the
#: fitted span (the span's end is at least there, the lead at most MAX_RECORDED_LEAD).
_SURE_MARGIN = MAX_RECORDED_LEAD + 1.0


def reference_rows(tr: RunTrace) -> NDArray[np.bool_]:
    """Per row: it carries a reference knot (not stopping, reference known)."""
    kept: NDArray[np.bool_] = ~tr.stopping & np.isfinite(tr.reference).all(axis=1)
    return kept


def reordered_chunks(
    source: Source | IO[str], joint_names: Sequence[str] | None, chunk_rows: int = CHUNK_ROWS
) -> Iterator[LogChunk]:
    """:func:`iter_chunks` with each chunk's joints in the order of ``joint_names``."""
    what = os.fspath(source) if isinstance(source, (str, os.PathLike)) else "the run log"
    for chunk in iter_chunks(source, chunk_rows):
        if joint_names is None:
            yield chunk
        else:
            yield LogChunk(chunk.start, chunk.lines, chunk.trace.reorder(joint_names, what=what))


@dataclass(frozen=True)
class LogScan:
    """What a replay needs to know of a run log before it starts (one pass over it).

    Attributes
    ----------
    source : path
        The log.
    joint_names : tuple of str
        Column order of everything read from it (the config's when given).
    n_cycles : int
        Rows.
    stop_reason : str
        The last row's stop reason (``""``: a log cut short).
    truncated : bool
        The last line was cut off mid-row (left out).
    stop_time : float or None
        Time of the first ``stopping`` row, s.
    n_knots : int
        Rows with a reference (the reference's knots).
    start_time, end_time : float
        The first and last knot times, s.
    step : float
        The median knot spacing (exactly ``numpy.median(numpy.diff(times))``), s.
    n_live : int
        Rows the recorded lookahead is fitted on (not stopping, commanded, not clamped,
        at least :func:`lead_span` before the end).
    tail : CompactHermite
        The last three knots (two when there are only two), with their tangents: the
        reference from the second-to-last knot on.
    """

    source: Source
    joint_names: tuple[str, ...]
    n_cycles: int
    stop_reason: str
    truncated: bool
    stop_time: float | None
    n_knots: int
    start_time: float
    end_time: float
    step: float
    n_live: int
    tail: CompactHermite

    @property
    def max_lead(self) -> float:
        """The longest lead the lookahead search tries, s."""
        return lead_span(self.start_time, self.end_time)


def lead_span(start_time: float, end_time: float) -> float:
    """The longest lead fitted on a reference spanning ``[start_time, end_time]``, s."""
    return min(MAX_RECORDED_LEAD, 0.5 * float(end_time - start_time))


def live_rows(tr: RunTrace) -> NDArray[np.bool_]:
    """Rows that may fit the lookahead: not stopping, commanded, not clamped (the span's
    end is applied separately)."""
    live: NDArray[np.bool_] = ~tr.stopping & np.isfinite(tr.command).all(axis=1)
    if len(tr.flags) == live.shape[0]:
        live &= ~tr.flags.has("clamped")
    return live


class _Order:
    """Checks the time order of a log's rows and knots, chunk by chunk."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.last_row = -math.inf
        self.last_knot = -math.inf

    def check(self, chunk: LogChunk, kept: NDArray[np.bool_]) -> None:
        t = chunk.trace.time
        rows = np.r_[self.last_row, t]
        bad = np.flatnonzero(~(rows[1:] >= rows[:-1]))
        if bad.size:
            i = int(bad[0])
            raise RunLogError(
                f"{self.where}: line {int(chunk.lines[i])}: time {float(t[i])!r} is before "
                f"the previous row's {float(rows[i])!r}; a run log's cycles are in time order"
            )
        knots = np.r_[self.last_knot, t[kept]]
        bad = np.flatnonzero(~(knots[1:] > knots[:-1]))
        if bad.size:
            i = int(np.flatnonzero(kept)[bad[0]])
            raise RunLogError(
                f"{self.where}: line {int(chunk.lines[i])}: time {float(t[i])!r} repeats the "
                "previous cycle's; a run log's reference times increase"
            )
        if t.size:
            self.last_row = float(t[-1])
        if knots.size > 1:
            self.last_knot = float(knots[-1])


def scan_run_log(
    source: Source, joint_names: Sequence[str] | None = None, *, chunk_rows: int = CHUNK_ROWS
) -> LogScan:
    """Read the whole log once, checking every row; keep only what a replay needs first.

    Parameters
    ----------
    source : path
        The run log.
    joint_names : sequence of str, optional
        Put the joints in this order (the same set as the log's).
    chunk_rows : int
        Rows per chunk read.

    Raises
    ------
    RunLogError
        Malformed, or not in time order (the file and the line named).
    trajectory.errors.InvalidInput
        Fewer than two cycles with a reference, or the joints differ from ``joint_names``.
    """
    from trajectory.errors import InvalidInput

    order = _Order(os.fspath(source))
    steps = Samples()
    first = math.nan
    knots_t, knots_q = np.zeros(0), np.zeros((0, 0))
    n_knots = n_cycles = sure_live = 0
    pending = np.zeros(0)  # candidate times not yet known to be inside the span
    stop_time: float | None = None
    last: LogChunk | None = None
    for chunk in reordered_chunks(source, joint_names, chunk_rows):
        last, tr = chunk, chunk.trace
        kept = reference_rows(chunk.trace)
        order.check(chunk, kept)
        n_cycles += tr.n_cycles
        if stop_time is None and tr.stopping.any():
            stop_time = float(tr.time[int(np.argmax(tr.stopping))])
        t_new = tr.time[kept]
        if t_new.size:
            both = np.r_[knots_t[-1:], t_new]
            for d in np.diff(both).tolist():
                steps.append(d)
            if n_knots == 0:
                first = float(t_new[0])
            knots_t = np.r_[knots_t, t_new][-3:]
            knots_q = np.vstack([knots_q.reshape(-1, tr.reference.shape[1]), tr.reference[kept]])
            knots_q = knots_q[-3:]
            n_knots += int(t_new.size)
        pending = np.r_[pending, tr.time[live_rows(tr)]]
        if n_knots:
            sure = pending + _SURE_MARGIN <= knots_t[-1]
            sure_live += int(sure.sum())
            pending = pending[~sure]
    if last is None:  # pragma: no cover - iter_chunks yields one chunk at least
        raise RunLogError(f"{os.fspath(source)}: no rows")
    if n_knots < 2:
        raise InvalidInput("the run log has fewer than two cycles with a reference to replay")
    end = float(knots_t[-1])
    n_live = sure_live + int((pending + lead_span(first, end) <= end).sum())
    tail = _tail_motion(knots_t, knots_q, last.trace.joint_names)
    return LogScan(
        source=source,
        joint_names=last.trace.joint_names,
        n_cycles=n_cycles,
        stop_reason=last.trace.stop_reason,
        truncated=last.trace.truncated,
        stop_time=stop_time,
        n_knots=n_knots,
        start_time=first,
        end_time=end,
        step=steps.median(),
        n_live=n_live,
        tail=tail,
    )


def _tail_motion(t: FloatArray, q: FloatArray, names: tuple[str, ...]) -> CompactHermite:
    """The last knots as a motion: exact from the second-to-last knot on (its tangent has
    both neighbours; the last knot's is the end's, 0)."""
    from trajectory import tangents

    return CompactHermite(t, q, tangents(t, q, "catmull-rom"), joint_names=names)


def knot_blocks(
    chunks: Iterator[LogChunk],
) -> Iterator[tuple[LogChunk, int, FloatArray, FloatArray, FloatArray]]:
    """Per chunk: the chunk and the knots whose tangents are known once it is read, as
    ``(first knot index, times (M,), positions (M, J), velocities (M, J))``.

    A knot's Catmull–Rom tangent needs the next knot, so each block holds the knots up to
    the one before the last read (the last comes with the next block, or with the log's
    last chunk, where the end's zero tangent applies): the values of
    :func:`trajectory.tangents` over all the knots at once.
    """
    from trajectory import tangents

    ctx_t, ctx_q = np.zeros(0), np.zeros((0, 0))  # the last emitted knot (context)
    pend_t, pend_q = np.zeros(0), np.zeros((0, 0))  # the knot read but not emitted
    index = 0  # index of the first pending knot
    chunks = iter(chunks)
    chunk = next(chunks, None)
    while chunk is not None:
        nxt = next(chunks, None)
        kept = reference_rows(chunk.trace)
        new_t, new_q = chunk.trace.time[kept], chunk.trace.reference[kept]
        n_j = new_q.shape[1]
        all_t = np.r_[ctx_t, pend_t, new_t]
        all_q = np.vstack([ctx_q.reshape(-1, n_j), pend_q.reshape(-1, n_j), new_q])
        end = all_t.size if nxt is None else all_t.size - 1  # emit up to here
        lo = ctx_t.size
        if all_t.size >= 2 and end > lo:
            v = tangents(all_t, all_q, "catmull-rom")
            yield chunk, index, all_t[lo:end], all_q[lo:end], v[lo:end]
            index += end - lo
            ctx_t, ctx_q = all_t[end - 1 : end], all_q[end - 1 : end]
            pend_t, pend_q = all_t[end:], all_q[end:]
        else:
            yield chunk, index, all_t[:0], all_q[:0], np.zeros((0, n_j))
            if all_t.size > lo:
                pend_t, pend_q = all_t[lo:], all_q[lo:]
        chunk = nxt


class LogReference(_DerivativeMethods):
    """The reference a recorded run played, read from its log as the replay advances.

    The same motion as :func:`~drivers.run_log.compare.reference_trajectory` of the whole
    trace (its values bit for bit), holding only a window of knots (see the module rules).
    Queries are meant to come in time order (a replay's streamer); earlier ones are answered
    too, by reading the log again.

    Parameters
    ----------
    scan : LogScan
        The log's scan (:func:`scan_run_log`).
    chunk_rows : int
        Rows per chunk read.
    """

    def __init__(self, scan: LogScan, *, chunk_rows: int = CHUNK_ROWS) -> None:
        self._scan = scan
        self._chunk_rows = chunk_rows
        self.joint_names = scan.joint_names
        self.n_joints = len(scan.joint_names)
        self.start_time = scan.start_time
        self.end_time = scan.end_time
        self._tail_from = float(scan.tail.times[-2])  # the tail answers from here on
        self.rewinds = 0  # times the log was read again for an earlier query
        self._rewind()

    @property
    def duration(self) -> float:
        """``end_time - start_time``, s."""
        return float(self.end_time - self.start_time)

    def _rewind(self) -> None:
        chunks = reordered_chunks(self._scan.source, self.joint_names, self._chunk_rows)
        self._blocks = knot_blocks(chunks)
        self._base = 0  # knot index of the window's first knot
        self._t = np.zeros(0)
        self._q = self._v = np.zeros((0, self.n_joints))
        self._motion: CompactHermite | None = None

    def _read_block(self, history_from: float) -> bool:
        """Append the next block of knots (dropping those before ``history_from``); False
        at the log's end."""
        block = next(self._blocks, None)
        if block is None:
            return False
        _chunk, _index, t, q, v = block
        if not t.size:
            return True
        # knot j is still needed while the segment it starts may be queried: t[j+1] >= from
        both_t = np.r_[self._t, t]
        drop = max(0, int(np.searchsorted(both_t, history_from, side="left")) - 1)
        self._t = both_t[drop:]
        self._q = np.vstack([self._q, q])[drop:]
        self._v = np.vstack([self._v, v])[drop:]
        self._base += drop
        self._motion = None
        return True

    def window(self, x: float) -> CompactHermite:
        """A motion equal to this one at ``x`` (s) and after it, up to its returned
        window's last knot (or its end)."""
        x = min(max(x, self.start_time), self.end_time)
        if x >= self._tail_from:
            return self._scan.tail
        if self._base > 0 and x < self._t[0]:
            self.rewinds += 1
            self._rewind()
        while not (self._t.size >= 2 and x < self._t[-1]):
            if not self._read_block(x - WINDOW_HISTORY):  # pragma: no cover - x < tail_from
                raise RuntimeError(f"{self._scan.source}: the reference ended before {x}")
        if self._motion is None:
            self._motion = CompactHermite(
                self._t, self._q, self._v, joint_names=self.joint_names, copy=False
            )
        return self._motion

    def covered_until(self, motion: CompactHermite) -> float:
        """Queries below this time (s) are answered by ``motion`` (from :meth:`window`)."""
        return math.inf if motion is self._scan.tail else float(motion.end_time)

    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:
        """Derivative of order ``order`` at ``t`` (as :meth:`CompactHermite.evaluate`)."""
        tt = np.asarray(t, dtype=np.float64)
        flat = tt.reshape(-1)
        out = np.empty((flat.size, self.n_joints))
        sorter = np.argsort(flat, kind="stable")
        xs = flat[sorter]
        j = 0
        while j < xs.size:
            motion = self.window(float(xs[j]))
            k = max(j + 1, int(np.searchsorted(xs, self.covered_until(motion), side="left")))
            out[sorter[j:k]] = motion.evaluate(xs[j:k], order)
            j = k
        return out.reshape(*tt.shape, self.n_joints)

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position, velocity and acceleration at ``t``."""
        return self.window(t).state(t)

    def sampler(self) -> _LogSampler:
        """A per-tick sampler (``state(t)``), for queries in time order."""
        return _LogSampler(self)


class _LogSampler:
    """The samplers of a :class:`LogReference`'s windows, one at a time."""

    def __init__(self, reference: LogReference) -> None:
        self._reference = reference
        self._motion: CompactHermite | None = None
        self._sampler: HermiteSampler | None = None

    def _at(self, t: float) -> HermiteSampler:
        motion = self._reference.window(t)
        if motion is not self._motion or self._sampler is None:
            self._motion, self._sampler = motion, motion.sampler()
        return self._sampler

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(position, velocity, acceleration)`` at ``t``, each ``(J,)``."""
        p, v, a = self._at(t).state(t)
        return p, v, a

    def position(self, t: float) -> FloatArray:
        """Position at ``t``, ``(J,)`` rad."""
        return self._at(t).position(t)

    def velocity(self, t: float) -> FloatArray:
        """Velocity at ``t``, ``(J,)`` rad/s."""
        return self._at(t).velocity(t)

    def acceleration(self, t: float) -> FloatArray:
        """Acceleration at ``t``, ``(J,)`` rad/s²."""
        return self._at(t).acceleration(t)
