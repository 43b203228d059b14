"""What a stream reports: why it ended (:class:`StopReason`), each cycle, and the outcome.

Rules: plain data, no I/O. A :class:`StreamResult` is built once, when the run has ended
(the controlled stop, if any, is over and the servos are in their final state); its
``trace`` holds every cycle when the streamer was asked to record one (``sim.replay``
always does).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from drivers._samples import Samples
from drivers.bus import JointState

if TYPE_CHECKING:
    from drivers.run_log import RunTrace

__all__ = ["MISSED_DEADLINES_ALLOWED", "CycleInfo", "StopReason", "StreamResult"]

FloatArray = NDArray[np.float64]

#: Fraction of a run's cycles that may miss their deadline (one at least) for the run to
#: have kept its rate (:attr:`StreamResult.kept_rate`).
MISSED_DEADLINES_ALLOWED = 0.01


class StopReason(str, enum.Enum):
    """Why a run ended.

    ``completed``: within every tolerance. With a controlled stop: ``path_tolerance``,
    ``communication`` (reads failing longer than the failure window), ``hardware_fault``,
    ``interrupted`` (a stop signal; the message names it), ``stop_requested``
    (:meth:`Streamer.stop`, or a replacement no move can reach), ``log_failed`` (the
    message names the file), ``callback_failed`` (``on_cycle`` raised), ``stalled`` (no
    move from rest rejoins the trajectory after a host stall). At once: ``goal_tolerance``
    (at rest, off the goal), ``watchdog`` (the servos stopped themselves), ``port_lost``.
    """

    COMPLETED = "completed"
    PATH_TOLERANCE = "path_tolerance"
    GOAL_TOLERANCE = "goal_tolerance"
    COMMUNICATION = "communication"
    HARDWARE_FAULT = "hardware_fault"
    WATCHDOG = "watchdog"
    PORT_LOST = "port_lost"
    INTERRUPTED = "interrupted"
    STOP_REQUESTED = "stop_requested"
    LOG_FAILED = "log_failed"
    CALLBACK_FAILED = "callback_failed"
    STALLED = "stalled"


@dataclass(frozen=True)
class CycleInfo:
    """What one cycle did (passed to the ``on_cycle`` callback).

    Attributes
    ----------
    index : int
    time : float
        Timeline time, s (0 = first cycle).
    command : ndarray (J,)
        Goal sent this cycle (rad), for ``time + period``.
    reference : ndarray (J,)
        Reference at ``time`` (rad).
    state : JointState or None
        Read-back, None when every attempt failed.
    stopping : bool
        A controlled stop is in progress.
    """

    index: int
    time: float
    command: FloatArray
    reference: FloatArray
    state: JointState | None
    stopping: bool


@dataclass(frozen=True)
class StreamResult:
    """The outcome of :meth:`Streamer.run`.

    Attributes
    ----------
    reason : StopReason
    message : str
        Human-readable detail (names joints / servo IDs).
    joint_names : tuple of str
    cycles : int
        Cycles run (= rows in the log).
    duration : float
        Timeline time of the last cycle, s.
    rms_error, max_error : ndarray (J,)
        Tracking error |reference − measured| while playing, rad.
    path_margin : ndarray (J,) or None
        Smallest ``path_tolerance − |error|`` while playing (negative = violated).
    final_error : ndarray (J,)
        |goal − measured| at the last good read, rad.
    period_p50, period_p99, period_max : float
        Absolute period error |actual − nominal| percentiles, s, measured on the
        streamer's ``timing_clock`` (wall time when paced by a
        :class:`~drivers.clock.PacedClock`).
    missed_deadlines : int
        Cycles that woke up more than one period late: skipped to keep the grid; with a
        separate timing clock (paced simulation), played late on it.
    overruns : int
        Cycles whose work did not finish before the next deadline (timing clock).
    retries : int
        Extra read attempts.
    read_failures : int
        Failed read attempts (retried or not).
    write_failures : int
        Cycles whose goal write failed (the run goes on; such a cycle has no read-back and
        is flagged ``read_failed`` in the log).
    cpu_time : float
        Process CPU seconds spent in the loop.
    log_path : Path or None
    trace : drivers.run_log.RunTrace or None
        Every cycle (time, command, reference, measured, flags), when the run was recorded
        (``Streamer.run(..., record=True)``; :func:`sim.replay` always records).
    path_tolerance : ndarray (J,) or None
        The path tolerance the run was judged by, rad (NaN: not checked; None: off).
    signal : int or None
        The signal (``signal.SIGTERM``...) that asked for the stop, if one did.
    forced : bool
        A repeated signal ended the run before its controlled stop was over: the servos
        were told to hold where they were (torque left on), not braked to rest.
    periods : Samples
        Measured wake-to-wake periods on the timing clock, s: an exact multiset
        (:class:`drivers._samples.Samples`: ``percentile``, ``median``, ``max``, ``size``;
        ``numpy.asarray`` gives them sorted), bounded in memory on a virtual clock.
    lateness : Samples
        How late each cycle woke after its deadline on the timing clock, s (after
        skipping missed ones), the same kind of multiset.
    holding : tuple of bool
        Per joint, at the last good read: holding an object at its current cap (a
        current-limited gripper); such a joint is not judged by its path or goal tolerance.
        Empty when the bus does not tell.
    """

    reason: StopReason
    message: str
    joint_names: tuple[str, ...]
    cycles: int
    duration: float
    rms_error: FloatArray
    max_error: FloatArray
    path_margin: FloatArray | None
    final_error: FloatArray
    period_p50: float
    period_p99: float
    period_max: float
    missed_deadlines: int
    overruns: int
    retries: int
    read_failures: int
    cpu_time: float
    rate: float
    log_path: Path | None = None
    periods: Samples = field(default_factory=Samples, repr=False)
    lateness: Samples = field(default_factory=Samples, repr=False)
    trace: RunTrace | None = field(default=None, repr=False)
    path_tolerance: FloatArray | None = field(default=None, repr=False)
    signal: int | None = None
    forced: bool = False
    holding: tuple[bool, ...] = ()
    write_failures: int = 0

    @property
    def ok(self) -> bool:
        """True when the run completed within every tolerance."""
        return self.reason is StopReason.COMPLETED

    @property
    def kept_rate(self) -> bool:
        """True when at most :data:`MISSED_DEADLINES_ALLOWED` of the cycles (one at least)
        missed their deadline.

        A missed deadline is played late (the timeline waits, and after a gap the servos
        start again from rest), so a run that did not keep its rate can complete within its
        tolerances and still not be the motion that was planned, in time.
        """
        return self.missed_deadlines <= max(1.0, MISSED_DEADLINES_ALLOWED * self.cycles)

    @property
    def succeeded(self) -> bool:
        """:attr:`ok` and :attr:`kept_rate`: the run is the planned motion, on time (what
        ``hermite stream`` and ``hermite demo`` exit with status 0 for)."""
        return self.ok and self.kept_rate

    def verdict(self) -> str | None:
        """One line saying why the run did not succeed, None when it did.

        ``"<reason>: <message>"`` for a run that stopped early; for a completed run that
        did not keep its rate, how many deadlines it missed.
        """
        if not self.ok:
            return f"{self.reason.value}: {self.message}"
        if not self.kept_rate:
            return (
                f"{self._lateness()}: the motion was played late; use a lower --rate or a "
                "less loaded machine"
            )
        return None

    def _lateness(self) -> str:
        share = self.missed_deadlines / max(self.cycles, 1)
        return (
            f"rate not kept: {self.missed_deadlines} deadlines missed in {self.cycles} cycles "
            f"at {self.rate:g} Hz ({share:.0%} of the cycles; at most "
            f"{MISSED_DEADLINES_ALLOWED:.0%} may)"
        )

    def summary(self) -> str:
        """A short table: stop reason, timing, and per-joint tracking errors.

        Columns per joint (rad): ``rms err`` and ``max err`` (tracking), ``margin`` (path
        tolerance left, ``-`` without one) and ``goal err`` (:attr:`final_error`,
        |goal − last measured position|, not a position).
        """
        names = [
            f"{name} (holding)" if self.holding and self.holding[k] else name
            for k, name in enumerate(self.joint_names)
        ]
        width = max(14, *(len(n) + 2 for n in names))
        lines = [
            f"stop: {self.reason.value}" + (f" ({self.message})" if self.message else ""),
            f"cycles {self.cycles} at {self.rate:g} Hz over {self.duration:.3f} s; "
            f"period error p50 {self.period_p50 * 1e3:.3f} ms, p99 {self.period_p99 * 1e3:.3f}"
            f" ms, max {self.period_max * 1e3:.3f} ms; missed deadlines {self.missed_deadlines}"
            f", overruns {self.overruns}; read retries {self.retries}, failures "
            f"{self.read_failures}"
            + (f"; write failures {self.write_failures}" if self.write_failures else ""),
        ]
        if not self.kept_rate:
            lines.append(self._lateness())
        lines.append(
            f"{'joint':<{width}}{'rms err':>10}{'max err':>10}{'margin':>10}{'goal err':>10}  (rad)"
        )
        for k, name in enumerate(names):
            margin = "-" if self.path_margin is None else f"{self.path_margin[k]:10.4f}"
            lines.append(
                f"{name:<{width}}{self.rms_error[k]:10.4f}{self.max_error[k]:10.4f}"
                f"{margin:>10}{self.final_error[k]:10.4f}"
            )
        return "\n".join(lines)
