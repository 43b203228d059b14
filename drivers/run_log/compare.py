"""What ``hermite replay RUN.csv`` reports about a recorded run: its reference as a
trajectory, the lookahead it was streamed with, how a replay compares, and the plot.

Rules: pure analysis of :class:`~drivers.run_log.trace.RunTrace` objects (no I/O but the
figure matplotlib returns); every search bound is a named constant; memory per cycle is
bounded: the reference is a knots-only motion, work on long runs goes in blocks of named
size, and a replay is compared row by row (:class:`ReplayComparer`), not kept.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.run_log.chunks import CHUNK_ROWS, LogChunk
from drivers.run_log.rows import LogRow
from drivers.run_log.trace import STOPPING, RunTrace
from drivers.run_log.window import (
    LogScan,
    knot_blocks,
    lead_span,
    live_rows,
    reference_rows,
    reordered_chunks,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from trajectory.hermite import Motion
    from trajectory.hermite_compact import CompactHermite

__all__ = [
    "ReplayComparer",
    "TraceComparison",
    "compare_traces",
    "plot_cycles",
    "plot_run",
    "plot_step",
    "recorded_lookahead",
    "reference_trajectory",
]

FloatArray = NDArray[np.float64]


def reference_trajectory(trace: RunTrace) -> CompactHermite:
    """The reference a recorded run played, as a motion (Catmull–Rom through its samples).

    Only the cycles before a controlled stop count (during a stop there is no reference).
    The result is a :class:`~trajectory.hermite_compact.CompactHermite` (the knots only, no
    tables: an hour at 200 Hz is 720 000 knots); its times and positions are views of the
    trace's columns when the cycles kept are its first ones (the usual case), so the trace's
    columns must not be written afterwards.

    Raises
    ------
    trajectory.errors.InvalidInput
        When the log has fewer than two cycles with a reference.
    """
    from trajectory.errors import InvalidInput
    from trajectory.hermite_compact import CompactHermite

    keep = reference_rows(trace)
    n_keep = int(keep.sum())
    if keep[:n_keep].all():  # the cycles before a stop: views, no copies
        times, q = trace.time[:n_keep], trace.reference[:n_keep]
    else:
        times, q = trace.time[keep], trace.reference[keep]
    if times.size < 2:
        raise InvalidInput("the run log has fewer than two cycles with a reference to replay")
    v = _catmull_rom(times, q)
    return CompactHermite(times, q, v, joint_names=trace.joint_names, copy=False)


#: Knots per call of :func:`trajectory.tangents` in :func:`reference_trajectory` (its
#: temporaries are a few times its input).
TANGENT_BLOCK = 8192


def _catmull_rom(times: FloatArray, q: FloatArray) -> FloatArray:
    """:func:`trajectory.tangents` ``"catmull-rom"`` over blocks of knots (the same values:
    each tangent depends on its two neighbours only, when the times are distinct)."""
    from trajectory import tangents

    n = times.size
    if n <= TANGENT_BLOCK or not bool((np.diff(times) > 0).all()):
        return tangents(times, q, "catmull-rom")
    v = np.empty_like(q)
    for a in range(0, n, TANGENT_BLOCK):
        b = min(a + TANGENT_BLOCK, n)
        lo, hi = max(a - 2, 0), min(b + 2, n)
        v[a:b] = tangents(times[lo:hi], q[lo:hi], "catmull-rom")[a - lo : b - lo]
    return v


#: Cycles of a long run :func:`recorded_lookahead` fits on (spread over it).
LEAD_FIT_CYCLES = 2000
#: Grid step of the lookahead search before its golden-section refinement, s.
LEAD_GRID_STEP = 5e-4
#: Reference evaluations per batch of the lookahead search (bounds its scratch memory).
LEAD_QUERIES = 16_384


def recorded_lookahead(trace: RunTrace, period: float, reference: Motion | None = None) -> float:
    """How much further than one period ahead of its reference a recorded run sampled its
    commands (the ``lookahead`` it was streamed with), s.

    The streamer sends, each cycle at time ``t``, the reference at ``t + period +
    lookahead`` (clamped to the limits); the lead that best maps the logged reference onto
    the logged commands (least squares over the cycles that were neither clamped nor part
    of a stop, searched up to :data:`MAX_RECORDED_LEAD`) minus the period is the lookahead.
    A run at rest throughout gives 0.

    Parameters
    ----------
    trace : RunTrace
        The recorded run.
    period : float
        Its cycle period, s.
    reference : Motion, optional
        ``reference_trajectory(trace)``, when the caller has it already.

    Returns
    -------
    float
        The lookahead, s (>= 0, to 0.1 ms).
    """
    ref = reference_trajectory(trace) if reference is None else reference
    live = live_rows(trace)
    max_lead = lead_span(ref.start_time, ref.end_time)
    live &= trace.time + max_lead <= ref.end_time
    t, cmd = trace.time[live], trace.command[live]
    if t.size < 2 or max_lead <= 0.0:
        return 0.0
    if t.size > LEAD_FIT_CYCLES:  # a long run: cycles spread over it are plenty for one number
        pick = _lead_picks(t.size)
        t, cmd = t[pick], cmd[pick]
    return _fit_lead(t, cmd, ref, max_lead, period)


def _lead_picks(n_live: int) -> NDArray[np.intp]:
    """Which of ``n_live`` candidate cycles the lookahead is fitted on (spread evenly)."""
    if n_live <= LEAD_FIT_CYCLES:
        return np.arange(n_live)
    out: NDArray[np.intp] = np.linspace(0, n_live - 1, LEAD_FIT_CYCLES).round().astype(np.intp)
    return out


def _lead_grid(max_lead: float) -> FloatArray:
    """The leads tried before the golden-section refinement, s."""
    step = LEAD_GRID_STEP
    out: FloatArray = np.arange(0.0, max_lead + 0.5 * step, step)
    return out


def _fit_lead(t: FloatArray, cmd: FloatArray, ref: Motion, max_lead: float, period: float) -> float:
    """The lead in ``[0, max_lead]`` that best maps ``ref`` at ``t`` onto ``cmd``, minus the
    period, rounded to 0.1 ms; ``ref`` is only evaluated in ``[t, t + max_lead]`` (and up to
    the last grid lead)."""

    def cost(leads: Any) -> Any:
        leads = np.atleast_1d(np.asarray(leads, dtype=float))
        q = ref.position((t[None, :] + leads[:, None]).ravel()).reshape(leads.size, t.size, -1)
        return np.mean((q - cmd[None]) ** 2, axis=(1, 2))

    step = LEAD_GRID_STEP
    grid = _lead_grid(max_lead)
    per_chunk = max(1, LEAD_QUERIES // t.size)  # leads evaluated together (bounded scratch)
    costs = np.concatenate([cost(grid[a : a + per_chunk]) for a in range(0, grid.size, per_chunk)])
    best = float(grid[int(np.argmin(costs))])
    lo, hi = max(0.0, best - step), min(max_lead, best + step)
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(40):  # golden-section search on the bracketing grid cells
        a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
        ca, cb = cost([a, b])
        lo, hi = (lo, b) if ca <= cb else (a, hi)
    lead = 0.5 * (lo + hi)
    return max(0.0, round(lead - period, 4))


def logged_lookahead(scan: LogScan, period: float, *, chunk_rows: int = CHUNK_ROWS) -> float:
    """:func:`recorded_lookahead` of a run log too long to hold, from its scan: the same
    value, from one more pass over the log.

    The pass keeps the fitted cycles (at most :data:`LEAD_FIT_CYCLES`) and the reference
    knots within their reach (``max_lead`` after each, about ``max_lead x rate + 3`` knots
    a cycle: for a long 200 Hz log of ``J`` joints, ``2000 x 103 x 8 (1 + 2J)`` bytes, 21 MB
    at six joints), whatever the length of the log.
    """
    max_lead = scan.max_lead
    if scan.n_live < 2 or max_lead <= 0.0:
        return 0.0
    picks = _lead_picks(scan.n_live)
    reach = max(float(_lead_grid(max_lead)[-1]), max_lead)
    near = _NearKnots(scan.n_knots, reach)
    seen = 0  # live cycles before this chunk
    chunks = reordered_chunks(scan.source, scan.joint_names, chunk_rows)
    for chunk, index, kt, kq, kv in knot_blocks(chunks):
        tr = chunk.trace
        live = np.flatnonzero(live_rows(tr) & (tr.time + max_lead <= scan.end_time))
        a, b = np.searchsorted(picks, [seen, seen + live.size])
        rows = live[picks[a:b] - seen]
        near.picks(tr.time[rows], tr.command[rows])
        seen += live.size
        near.knots(index, kt, kq, kv)
    t, cmd, ref = near.finish(scan.joint_names)
    return _fit_lead(t, cmd, ref, max_lead, period)


class _NearKnots:
    """The fitted cycles of :func:`logged_lookahead` and the knots their queries need.

    A query ``x`` in ``[t_p, t_p + reach]`` of pick ``p`` evaluates the segment of ``x``:
    knot ``k`` is kept when some pick has ``s(t_p) <= k <= s(t_p + reach) + 1`` (``s`` the
    segment of a time), that is ``t_p < times[k+1]`` (or ``k >= K-2``) and
    ``times[k-1] <= t_p + reach`` (or ``k <= 1``); a knot is decided once the next one is
    read (every pick before it is known then).
    """

    def __init__(self, n_knots: int, reach: float) -> None:
        self.n_knots, self.reach = n_knots, reach
        self._pick_t: list[FloatArray] = []
        self._pick_cmd: list[FloatArray] = []
        self._kept: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        self._undecided: tuple[int, FloatArray, FloatArray, FloatArray] | None = None
        self._before = -math.inf  # time of the knot before the undecided ones

    def picks(self, t: FloatArray, cmd: FloatArray) -> None:
        self._pick_t.append(t)
        self._pick_cmd.append(cmd)

    def knots(self, index: int, t: FloatArray, q: FloatArray, v: FloatArray) -> None:
        if not t.size:
            return
        if self._undecided is not None:
            self._decide(float(t[0]))
        self._undecided = (index, t, q, v)

    def _decide(self, next_time: float) -> None:
        if self._undecided is None:
            return
        index, t, q, v = self._undecided
        k = index + np.arange(t.size)
        after = np.where(k >= self.n_knots - 2, math.inf, np.r_[t[1:], next_time])
        before = np.r_[self._before, t[:-1]]
        pick_t = np.concatenate(self._pick_t) if self._pick_t else np.zeros(0)
        self._pick_t = [pick_t]
        n_before = np.searchsorted(pick_t, after, side="left")  # picks with t_p < times[k+1]
        # the last pick before times[k+1] (-inf when none, also before any pick is known)
        reach_of_last = np.r_[-math.inf, pick_t][n_before]
        keep = (n_before > 0) & ((k <= 1) | (before <= reach_of_last + self.reach))
        if keep.any():
            self._kept.append((t[keep], q[keep], v[keep]))
        self._before = float(t[-1])
        self._undecided = None

    def finish(self, names: tuple[str, ...]) -> tuple[FloatArray, FloatArray, CompactHermite]:
        self._decide(math.inf)
        t = np.concatenate(self._pick_t) if self._pick_t else np.zeros(0)
        cmd = np.concatenate(self._pick_cmd) if self._pick_cmd else np.zeros((0, len(names)))
        from trajectory.hermite_compact import CompactHermite

        kt, kq, kv = (np.concatenate([k[i] for k in self._kept]) for i in range(3))
        return t, cmd, CompactHermite(kt, kq, kv, joint_names=names, copy=False)


@dataclass(frozen=True)
class TraceComparison:
    """How far a replay's measured positions are from a recorded run's, per joint.

    Attributes
    ----------
    joint_names : tuple of str
    cycles : int
        Recorded cycles compared (neither run stopping).
    rms, max : ndarray (J,)
        RMS and max of ``|replay - recorded|``, rad; NaN where no cycle had both readings.
    """

    joint_names: tuple[str, ...]
    cycles: int
    rms: FloatArray
    max: FloatArray


def compare_traces(recorded: RunTrace, replayed: RunTrace) -> TraceComparison:
    """Compare ``replayed`` with ``recorded`` at the recorded cycle times.

    The replay is resampled linearly; the cycles where either run was stopping are left
    out. (:class:`ReplayComparer` over the replay's rows, in blocks.)

    Parameters
    ----------
    recorded : RunTrace
        The recorded run (its log), cycle times non-decreasing.
    replayed : RunTrace
        A run of the same reference (e.g. on the simulator), same joint order.
    """
    comparer = ReplayComparer(recorded)
    for a in range(0, replayed.n_cycles, COMPARE_BLOCK):
        b = a + COMPARE_BLOCK
        comparer.feed(replayed.time[a:b], replayed.measured[a:b], replayed.stopping[a:b])
    return comparer.comparison()


#: Replay rows :class:`ReplayComparer` gathers before it compares them.
COMPARE_BLOCK = 4096


@dataclass(frozen=True)
class PlotRows:
    """The cycles of a run :func:`plot_run` draws (every :func:`plot_step`-th), and where
    its controlled stop began: all a plot needs of a run too long to hold.

    Attributes
    ----------
    joint_names : tuple of str
    time : ndarray (P,)
        s.
    reference, measured : ndarray (P, J)
        rad.
    stop_time : float or None
        The first cycle of a controlled stop (not necessarily a plotted one), s.
    stop_reason : str
    """

    joint_names: tuple[str, ...]
    time: FloatArray
    reference: FloatArray
    measured: FloatArray
    stop_time: float | None
    stop_reason: str

    @classmethod
    def of(cls, trace: RunTrace) -> PlotRows:
        """The plotted cycles of a whole trace."""
        cycles = plot_cycles(trace)
        return cls(
            trace.joint_names,
            trace.time[cycles],
            trace.reference[cycles],
            trace.measured[cycles],
            trace.stop_time,
            trace.stop_reason,
        )


class _RecordedRows:
    """Rows ``[base, base + n)`` of a recorded run, read forward chunk by chunk; the
    plotted rows are copied out as they pass, the stopping-free ones counted as they go."""

    def __init__(
        self, chunks: Iterator[LogChunk], n_cycles: int, n_joints: int, scan: LogScan | None
    ) -> None:
        self._chunks: Iterator[LogChunk] | None = chunks
        self.base = 0
        self.time = np.zeros(0)
        self.measured = np.zeros((0, n_joints))
        self.stopping = np.zeros(0, dtype=bool)
        self.step = plot_step(n_cycles)
        n_plot = len(range(0, n_cycles, self.step))
        self.plot_time = np.full(n_plot, np.nan)
        self.plot_ref, self.plot_meas = (
            np.full((n_plot, n_joints), np.nan),
            np.full((n_plot, n_joints), np.nan),
        )
        self.counted = 0  # rows dropped that count as compared cycles
        self.names: tuple[str, ...] = ()
        self.stop_reason = "" if scan is None else scan.stop_reason

    def read_past(self, x: float) -> None:
        """Read until the last row held is later than ``x`` (or the log ends)."""
        while not (self.time.size and self.time[-1] > x) and self._read_one():
            pass

    def _read_one(self) -> bool:
        """Read the next chunk; False at the log's end."""
        chunk = None if self._chunks is None else next(self._chunks, None)
        if chunk is None:
            self._chunks = None
            return False
        self._append(chunk)
        return True

    def _append(self, chunk: LogChunk) -> None:
        tr = chunk.trace
        self.names, self.stop_reason = tr.joint_names, tr.stop_reason or self.stop_reason
        plotted = np.arange(-(-chunk.start // self.step) * self.step, chunk.end, self.step)
        rows, at = plotted - chunk.start, plotted // self.step
        self.plot_time[at] = tr.time[rows]
        self.plot_ref[at], self.plot_meas[at] = tr.reference[rows], tr.measured[rows]
        self.time = np.r_[self.time, tr.time]
        self.measured = np.vstack([self.measured, tr.measured])
        self.stopping = np.r_[self.stopping, tr.stopping]

    def drop_before(self, index: int, stop: float) -> None:
        """Forget rows before ``index``, counting those not stopping and before ``stop``."""
        n = index - self.base
        if n <= 0:
            return
        self.counted += int((~self.stopping[:n] & (self.time[:n] < stop)).sum())
        self.time, self.measured, self.stopping = (
            self.time[n:],
            self.measured[n:],
            self.stopping[n:],
        )
        self.base = index

    def drain(self, stop: float) -> None:
        """Read and count every row left, a chunk at a time."""
        self.drop_before(self.base + self.time.size, stop)
        while self._read_one():
            self.drop_before(self.base + self.time.size, stop)


class ReplayComparer:
    """Compares a replay with a recorded run while the replay runs: a run-log sink.

    Give it to the replay's streamer (``sinks=[comparer]``) and the replay's own trace need
    not be kept: each replay row is used once, in blocks of :data:`COMPARE_BLOCK`, and only
    per-joint sums and the replay at the plotted cycles (:func:`plot_cycles`) are kept.
    :meth:`comparison` is then :func:`compare_traces` of the two runs (to rounding of the
    RMS sums): the replay's measured positions linearly interpolated per joint at the
    recorded cycle times (gaps bridged, NaN outside its readings), cycles where the
    recording was stopping, or at or after the replay's first stopping cycle, left out.

    Parameters
    ----------
    recorded : RunTrace or LogScan
        The recorded run, cycle times non-decreasing (as a run log's are): a whole trace,
        or the scan of a log (:func:`~drivers.run_log.window.scan_run_log`), then read in
        chunks of ``chunk_rows`` as the replay advances, only the rows around the replay's
        time held (memory independent of the log's length).
    chunk_rows : int
        Rows per chunk read of a log.
    """

    def __init__(self, recorded: RunTrace | LogScan, *, chunk_rows: int = CHUNK_ROWS) -> None:
        if isinstance(recorded, RunTrace):
            chunks = iter([LogChunk(0, np.zeros(0, dtype=np.int64), recorded)])
            n_cycles, scan = recorded.n_cycles, None
            self._stop_time = recorded.stop_time
        else:
            chunks = reordered_chunks(recorded.source, recorded.joint_names, chunk_rows)
            n_cycles, scan = recorded.n_cycles, recorded
            self._stop_time = recorded.stop_time
        self.joint_names = recorded.joint_names
        n_j = len(recorded.joint_names)
        self._rec = _RecordedRows(chunks, n_cycles, n_j, scan)
        self._sum_sq = np.zeros(n_j)
        self._max = np.full(n_j, -np.inf)
        self._count = np.zeros(n_j, dtype=np.int64)
        self._next = np.zeros(n_j, dtype=np.intp)  # first recorded cycle not yet resampled
        self._last = np.full((2, n_j), np.nan)  # the latest valid replay reading: time, value
        self._stop = math.inf
        self._step = self._rec.step
        self._plot = np.full((self._rec.plot_time.shape[0], n_j), np.nan)
        self._time = np.empty(COMPARE_BLOCK)
        self._meas = np.empty((COMPARE_BLOCK, n_j))
        self._stopping = np.zeros(COMPARE_BLOCK, dtype=bool)
        self._fill = 0

    def write(self, row: LogRow) -> None:
        """Take one replay row (the :class:`~drivers.run_log.LogSink` interface)."""
        i = self._fill
        self._time[i] = row.time
        self._meas[i] = np.nan if row.measured is None else row.measured
        self._stopping[i] = STOPPING in row.flags
        self._fill += 1
        if self._fill == COMPARE_BLOCK:
            self._flush()

    def close(self) -> None:
        """Compare the rows still gathered."""
        self._flush()

    def _flush(self) -> None:
        n, self._fill = self._fill, 0
        if n:
            self.feed(self._time[:n], self._meas[:n], self._stopping[:n])

    def feed(self, time: FloatArray, measured: FloatArray, stopping: NDArray[np.bool_]) -> None:
        """Take the next replay rows: times ``(M,)`` s (increasing, later than the rows
        before), measured ``(M, J)`` rad, stopping."""
        if not time.size:
            return
        if stopping.any() and math.isinf(self._stop):
            self._stop = float(time[int(np.argmax(stopping))])
        rec = self._rec
        rec.read_past(float(time[-1]))
        for k in range(self._sum_sq.shape[0]):
            ok = np.isfinite(measured[:, k])
            if not ok.any():
                continue
            xs, ys = time[ok], measured[ok, k]
            first = self._next[k]
            if math.isnan(self._last[0, k]):  # nothing before the first reading
                found = rec.base + int(np.searchsorted(rec.time, xs[0], side="left"))
                first = max(first, found)
            else:
                xs = np.concatenate(([self._last[0, k]], xs))
                ys = np.concatenate(([self._last[1, k]], ys))
            end = rec.base + int(np.searchsorted(rec.time, xs[-1], side="right"))
            self._last[:, k] = xs[-1], ys[-1]
            self._next[k] = max(end, self._next[k])
            if end > first:
                a, b = first - rec.base, end - rec.base
                self._take(k, first, end, np.interp(rec.time[a:b], xs, ys))
        # rows before the latest replay time, and resampled for every joint with a reading,
        # are never looked at again
        low = rec.base + int(np.searchsorted(rec.time, time[-1], side="left"))
        for k in range(self._sum_sq.shape[0]):
            if not math.isnan(self._last[0, k]):
                low = min(low, int(self._next[k]))
        rec.drop_before(low, self._stop)

    def _take(self, k: int, first: int, end: int, values: FloatArray) -> None:
        """Replay values of joint ``k`` at recorded cycles ``first .. end - 1``."""
        rec = self._rec
        a, b = first - rec.base, end - rec.base
        d = values - rec.measured[a:b, k]
        live = ~rec.stopping[a:b] & (rec.time[a:b] < self._stop) & np.isfinite(d)
        if live.any():
            d = d[live]
            self._sum_sq[k] += float(np.sum(d * d))
            self._max[k] = max(self._max[k], float(np.max(np.abs(d))))
            self._count[k] += d.size
        step = self._step
        plotted = np.arange(-(-first // step) * step, end, step)
        self._plot[plotted // step, k] = values[plotted - first]

    def comparison(self) -> TraceComparison:
        """The :class:`TraceComparison` of the rows so far (call :meth:`close` first; the
        rest of the recorded log is read, so no replay row may follow)."""
        self._rec.drain(self._stop)
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.where(self._count > 0, np.sqrt(self._sum_sq / self._count), np.nan)
        mx = np.where(self._count > 0, self._max, np.nan)
        return TraceComparison(self.joint_names, self._rec.counted, rms, mx)

    def resampled(self) -> FloatArray:
        """The replay's measured positions at the recorded run's plotted cycles
        (:func:`plot_cycles`), ``(P, J)`` rad: what :func:`plot_run` overlays."""
        return self._plot

    def recorded_plot(self) -> PlotRows:
        """The recorded run's plotted cycles (after :meth:`comparison`)."""
        rec = self._rec
        return PlotRows(
            self.joint_names,
            rec.plot_time,
            rec.plot_ref,
            rec.plot_meas,
            self._stop_time,
            rec.stop_reason,
        )


#: Cycles :func:`plot_run` draws at most (a longer run is drawn every k-th cycle).
PLOT_POINTS = 20_000


def plot_step(n_cycles: int) -> int:
    """:func:`plot_run` draws every ``plot_step(n)``-th of ``n`` cycles."""
    return max(1, -(-n_cycles // PLOT_POINTS))


def plot_cycles(trace: RunTrace) -> slice:
    """The cycles :func:`plot_run` draws, as a slice of the trace's columns."""
    return slice(None, None, plot_step(trace.n_cycles))


def plot_run(
    trace: RunTrace | PlotRows,
    *,
    tolerance: ArrayLike | None = None,
    compare: Mapping[str, RunTrace | FloatArray] | None = None,
    title: str | None = None,
    label: str = "measured",
) -> Figure:
    """Reference vs measured position per joint and the tracking error, as one figure.

    Parameters
    ----------
    trace : RunTrace or PlotRows
        The run; its reference is drawn dashed, its measured positions as ``label``
        (:class:`PlotRows`: its plotted cycles only, e.g.
        :meth:`ReplayComparer.recorded_plot` of a log too long to hold).
    tolerance : array_like, shape (J,), optional
        Path tolerance per joint (rad), drawn as a band around zero error (NaN: none).
    compare : mapping of label to RunTrace or ndarray, optional
        Further runs of the same reference (e.g. a replay of a recorded run) overlaid;
        each is resampled onto ``trace``'s cycle times. An array is such a resampling
        already: measured positions ``(P, J)`` at the cycles :func:`plot_cycles` picks
        (:meth:`ReplayComparer.resampled`).
    title : str, optional
        Figure title (the worst error is appended).
    label : str
        Legend label of ``trace``'s measured positions.

    A run longer than :data:`PLOT_POINTS` cycles is drawn every k-th cycle (an hour at
    200 Hz would otherwise be 720 000 points per line).

    Returns
    -------
    matplotlib.figure.Figure
        See :func:`trajectory.plot.plot_tracking`; a controlled stop is marked with the
        stop reason.
    """
    from trajectory.plot import plot_tracking

    rows = PlotRows.of(trace) if isinstance(trace, RunTrace) else trace  # every k-th cycle
    time = rows.time
    measured: dict[str, FloatArray] = {label: rows.measured}
    for name, other in (compare or {}).items():
        measured[name] = other.measured_at(time) if isinstance(other, RunTrace) else other
    events: list[tuple[float, str]] = []
    if rows.stop_time is not None:
        why = rows.stop_reason or "stop"
        events.append((rows.stop_time, f"controlled stop: {why}"))
    return plot_tracking(
        time,
        rows.reference,
        measured,
        joint_names=rows.joint_names,
        tolerance=tolerance,
        events=events,
        title=title,
    )
