"""What ``hermite replay RUN.csv`` reports about a recorded run: its reference as a
trajectory, the lookahead it was streamed with, how a replay compares, and the plot.

Rules: pure analysis of :class:`~drivers.run_log.trace.RunTrace` objects (no I/O but the
figure matplotlib returns); every search bound is a named constant; memory per cycle is
bounded: the reference is a knots-only motion, work on long runs goes in blocks of named
size, and a replay is compared row by row (:class:`ReplayComparer`), not kept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.run_log.rows import LogRow
from drivers.run_log.trace import STOPPING, RunTrace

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

    keep = ~trace.stopping & np.isfinite(trace.reference).all(axis=1)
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


#: Longest lookahead :func:`recorded_lookahead` searches for, s.
MAX_RECORDED_LEAD = 0.5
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
    live = ~trace.stopping & np.isfinite(trace.command).all(axis=1)
    if len(trace.flags) == live.shape[0]:
        live &= ~trace.flags.has("clamped")
    max_lead = min(MAX_RECORDED_LEAD, 0.5 * ref.duration)
    live &= trace.time + max_lead <= ref.end_time
    t, cmd = trace.time[live], trace.command[live]
    if t.size < 2 or max_lead <= 0.0:
        return 0.0
    if t.size > LEAD_FIT_CYCLES:  # a long run: cycles spread over it are plenty for one number
        pick = np.linspace(0, t.size - 1, LEAD_FIT_CYCLES).round().astype(int)
        t, cmd = t[pick], cmd[pick]

    def cost(leads: Any) -> Any:
        leads = np.atleast_1d(np.asarray(leads, dtype=float))
        q = ref.position((t[None, :] + leads[:, None]).ravel()).reshape(leads.size, t.size, -1)
        return np.mean((q - cmd[None]) ** 2, axis=(1, 2))

    step = LEAD_GRID_STEP
    grid = np.arange(0.0, max_lead + 0.5 * step, step)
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
    recorded : RunTrace
        The recorded run, cycle times non-decreasing (as a run log's are).
    """

    def __init__(self, recorded: RunTrace) -> None:
        self._rec = recorded
        n_j = len(recorded.joint_names)
        self._sum_sq = np.zeros(n_j)
        self._max = np.full(n_j, -np.inf)
        self._count = np.zeros(n_j, dtype=np.int64)
        self._next = np.zeros(n_j, dtype=np.intp)  # first recorded cycle not yet resampled
        self._last = np.full((2, n_j), np.nan)  # the latest valid replay reading: time, value
        self._stop = math.inf
        self._step = plot_step(recorded.n_cycles)
        self._plot = np.full((len(range(0, recorded.n_cycles, self._step)), n_j), np.nan)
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
        """Take the next replay rows: times ``(M,)`` s, measured ``(M, J)`` rad, stopping."""
        if stopping.any() and math.isinf(self._stop):
            self._stop = float(time[int(np.argmax(stopping))])
        rec = self._rec
        for k in range(self._sum_sq.shape[0]):
            ok = np.isfinite(measured[:, k])
            if not ok.any():
                continue
            xs, ys = time[ok], measured[ok, k]
            first = self._next[k]
            if math.isnan(self._last[0, k]):  # nothing before the first reading
                first = max(first, int(np.searchsorted(rec.time, xs[0], side="left")))
            else:
                xs = np.concatenate(([self._last[0, k]], xs))
                ys = np.concatenate(([self._last[1, k]], ys))
            end = int(np.searchsorted(rec.time, xs[-1], side="right"))
            self._last[:, k] = xs[-1], ys[-1]
            self._next[k] = max(end, self._next[k])
            if end > first:
                self._take(k, first, end, np.interp(rec.time[first:end], xs, ys))

    def _take(self, k: int, first: int, end: int, values: FloatArray) -> None:
        """Replay values of joint ``k`` at recorded cycles ``first .. end - 1``."""
        rec = self._rec
        d = values - rec.measured[first:end, k]
        live = ~rec.stopping[first:end] & (rec.time[first:end] < self._stop) & np.isfinite(d)
        if live.any():
            d = d[live]
            self._sum_sq[k] += float(np.sum(d * d))
            self._max[k] = max(self._max[k], float(np.max(np.abs(d))))
            self._count[k] += d.size
        step = self._step
        plotted = np.arange(-(-first // step) * step, end, step)
        self._plot[plotted // step, k] = values[plotted - first]

    def comparison(self) -> TraceComparison:
        """The :class:`TraceComparison` of the rows so far (call :meth:`close` first)."""
        rec = self._rec
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.where(self._count > 0, np.sqrt(self._sum_sq / self._count), np.nan)
        mx = np.where(self._count > 0, self._max, np.nan)
        cycles = int((~rec.stopping & (rec.time < self._stop)).sum())
        return TraceComparison(rec.joint_names, cycles, rms, mx)

    def resampled(self) -> FloatArray:
        """The replay's measured positions at the recorded run's plotted cycles
        (:func:`plot_cycles`), ``(P, J)`` rad: what :func:`plot_run` overlays."""
        return self._plot


#: Cycles :func:`plot_run` draws at most (a longer run is drawn every k-th cycle).
PLOT_POINTS = 20_000


def plot_step(n_cycles: int) -> int:
    """:func:`plot_run` draws every ``plot_step(n)``-th of ``n`` cycles."""
    return max(1, -(-n_cycles // PLOT_POINTS))


def plot_cycles(trace: RunTrace) -> slice:
    """The cycles :func:`plot_run` draws, as a slice of the trace's columns."""
    return slice(None, None, plot_step(trace.n_cycles))


def plot_run(
    trace: RunTrace,
    *,
    tolerance: ArrayLike | None = None,
    compare: Mapping[str, RunTrace | FloatArray] | None = None,
    title: str | None = None,
    label: str = "measured",
) -> Figure:
    """Reference vs measured position per joint and the tracking error, as one figure.

    Parameters
    ----------
    trace : RunTrace
        The run; its reference is drawn dashed, its measured positions as ``label``.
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

    cycles = plot_cycles(trace)  # a long run: every k-th cycle
    time = trace.time[cycles]
    measured: dict[str, FloatArray] = {label: trace.measured[cycles]}
    for name, other in (compare or {}).items():
        measured[name] = other.measured_at(time) if isinstance(other, RunTrace) else other
    events: list[tuple[float, str]] = []
    if trace.stop_time is not None:
        why = trace.stop_reason or "stop"
        events.append((trace.stop_time, f"controlled stop: {why}"))
    return plot_tracking(
        time,
        trace.reference[cycles],
        measured,
        joint_names=trace.joint_names,
        tolerance=tolerance,
        events=events,
        title=title,
    )
