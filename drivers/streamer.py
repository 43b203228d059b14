"""Play a trajectory on a :class:`~drivers.bus.ServoBus` at a fixed rate, safely.

The loop, once per period on absolute deadlines of the injected clock::

    sleep_until(deadline) → sample the reference one period ahead → clamp (position limits,
    per-cycle step from the velocity limit) → write → read back (retried within the
    cycle budget) → tolerances / faults → log row (flushed) → deadline += period

Before the first cycle the trajectory is checked against the limits (refused with the
report), and its first point must match the measured position within ``start_tolerance``
(or, with ``approach=True``, a move from the current position is planned and prepended).

Stops follow the ROS ``joint_trajectory_controller`` vocabulary: path tolerance while
moving, goal tolerance within the goal-time tolerance at the end. Every other way a run
ends goes through one path, the *controlled stop*: the commanded motion decelerates along
its current direction within the acceleration limits and then holds. It is taken for reads
or goal writes failing longer than ``failure_window``, a hardware error (that servo's
torque goes off), SIGINT/SIGTERM/SIGHUP/SIGQUIT, :meth:`Streamer.stop`, an exception in
``on_cycle``, a log that cannot be written and a stall no move from rest can recover from.
The same signal again before the stop is over ends the run at once with the servos holding
where they are (never torque off on a moving joint). A lost port or a tripped Bus Watchdog
end the run at once (the servos have already stopped or cannot be reached), and so does a
controlled stop whose goal writes fail for ``failure_window`` (the servos hold the last goal
written). One bad packet never ends the run. Torque and watchdog at the end are the bus's
:meth:`close` (off, or hold).

A cycle that wakes late is played late: missed deadlines are skipped to keep the grid and
the timeline waits, so the commands stay continuous; after a gap of
:data:`SERVOS_AT_REST_AFTER` the servos rest at their last goal and the run goes on from
rest within the acceleration limits (a splice back onto the timeline).

:meth:`Streamer.replace` splices a new trajectory in at the next cycle with continuous
position and velocity (a cubic blend from the commanded state onto the new trajectory).

Every cycle becomes one :class:`~drivers.run_log.LogRow` for the run's sinks: the CSV log
(``log=``, written and flushed as the run goes, so it is complete up to the last cycle even
when the process dies) and the in-memory trace (``record=True``, :attr:`StreamResult.trace`);
the last row carries the stop reason. The kinematics of braking and splicing are
:mod:`trajectory.blends`; what one run decides per cycle is :mod:`drivers._run`.

Examples
--------
With any bus (here a tiny perfect one) and a virtual clock:

>>> import numpy as np
>>> from trajectory import CubicHermite, JointLimits
>>> from drivers.bus import JointState
>>> class Clock:
...     t = 0.0
...     def now(self): return self.t
...     def sleep_until(self, d): self.t = max(self.t, d)
>>> class PerfectBus:
...     joint_names = ("a",)
...     limits = JointLimits([[-1.0, 1.0]], 2.0, 10.0, joint_names=("a",))
...     def __init__(self, clock): self.clock, self.q = clock, np.zeros(1)
...     def write_positions(self, q): self.q = np.array(q, dtype=float)
...     def read_state(self):
...         return JointState(self.clock.t, self.q.copy(), np.zeros(1), np.zeros(1), (0,))
...     def set_torque(self, enable, joints=None): pass
...     def hold(self): pass
>>> clock = Clock()
>>> traj = CubicHermite([0.0, 1.0], [[0.0], [0.5]], [[0.0], [0.0]], joint_names=("a",))
>>> result = Streamer(PerfectBus(clock), clock, rate=50).run(traj)
>>> result.reason.value, result.ok, result.cycles > 50
('completed', True, True)
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from dataclasses import replace as _replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers._heap import frozen_heap
from drivers._run import Run, Timeline
from drivers._signals import STOP_SIGNALS, SignalRequests
from drivers.bus import JointState, ServoBus
from drivers.clock import Clock, MonotonicClock, PacedClock
from drivers.errors import BusError, PortError, StartMismatch, StreamRefused, WatchdogTripped
from drivers.progress import ProgressBar
from drivers.run_log import LogRow, LogSink, LogWriteFailed, RunLogWriter, TraceRecorder
from drivers.stream_checks import (
    check_lookahead,
    check_motion,
    check_rate,
    check_watchdog,
    joint_array,
    tolerances_from_config,
)
from drivers.stream_result import CycleInfo, StopReason, StreamResult
from trajectory.blends import splice
from trajectory.errors import InvalidInput, TrajectoryError

if TYPE_CHECKING:
    from trajectory import JointLimits, Motion

__all__ = [
    "SERVOS_AT_REST_AFTER",
    "STOP_SIGNALS",
    "CycleInfo",
    "StopReason",
    "StreamResult",
    "Streamer",
    "check_rate",
    "tolerances_from_config",
]

FloatArray = NDArray[np.float64]

#: After a gap this long between two cycles (s) the servos have reached their last goal
#: and stopped (a position servo settles in tens of ms): the run goes on from rest.
SERVOS_AT_REST_AFTER = 0.05

#: Read attempts per cycle at most (the budget usually ends them first: a real read costs at
#: least its wire time). The bound holds where failures cost no time, e.g. a bus that raises
#: at once on a virtual clock, which would otherwise retry forever inside one cycle.
_MAX_READ_ATTEMPTS = 8


class Streamer:
    """Fixed-rate trajectory playback on a servo bus.

    Parameters
    ----------
    bus : ServoBus
        Opened (configured, torque on) bus.
    clock : Clock, optional
        Same clock the bus uses (the simulated chain's clock in tests); default
        :class:`~drivers.clock.MonotonicClock`.
    rate : float
        Cycles per second (default 100).
    limits : trajectory.JointLimits, optional
        Default ``bus.limits``.
    path_tolerance, goal_tolerance : float or array_like (J,), optional
        rad; NaN entries disable a joint. Path tolerance default None (off); goal
        tolerance default 0.05 rad.
    goal_time_tolerance : float
        Seconds after the trajectory's end within which the goal tolerance must be met.
    start_tolerance : float
        Largest |measured − first point| (rad) accepted at the start.
    approach : bool
        When the start is off by more than ``start_tolerance``, plan and prepend a move
        from the measured position instead of refusing.
    failure_window : float
        Reads, or goal writes, failing continuously for this long (s) trigger a controlled
        stop; goal writes failing this long during the stop end the run.
    on_fault : {"torque_off", "hold"}
        What a servo reporting a hardware error gets.
    log : path, optional
        CSV log file (one row per cycle, flushed as it goes; :mod:`drivers.run_log`).
    record : bool
        Keep every cycle in memory as :attr:`StreamResult.trace` (default False). A log
        that cannot be written stops the run in control (``log_failed``, the file named).
    progress : bool, optional
        Progress bar on stderr; default only when stderr is a terminal.
    precheck : bool
        Refuse trajectories that violate the limits (default True; the per-cycle clamp
        applies either way).
    handle_signals : bool
        While a run is in progress (in the main thread), turn SIGINT (Ctrl-C), SIGTERM,
        SIGHUP and SIGQUIT into a controlled stop (``interrupted``); the same signal again
        before the stop is over makes the servos hold where they are and ends the run
        (``StreamResult.forced``; torque is not touched); a third raises
        :class:`KeyboardInterrupt`.
    sinks : sequence of LogSink
        Further receivers of every row (:mod:`drivers.run_log`), besides ``log``; a sink
        whose ``write`` raises :class:`~drivers.run_log.LogWriteFailed` is dropped and
        the run stops in control (``log_failed``).
    lookahead : float
        Extra seconds to sample ahead beyond one period (default 0, as ROS does). A
        position-controlled servo lags its goal by roughly ``2ζ/ω_n`` (tens of ms on an
        XM430 with factory gains); sampling that much further ahead cancels most of the
        velocity-proportional tracking error. Limits and the per-cycle clamp still apply.
    timing_clock : Clock, optional
        The clock the period statistics, lateness and overruns are measured on (its
        ``now()`` on the same timeline as ``clock``); deadlines and every decision still run
        on ``clock``. Default ``clock``, except that a :class:`~drivers.clock.PacedClock`
        (a virtual clock paced to wall time, whose ``now()`` is always exactly on the
        deadline) is timed on its :attr:`~drivers.clock.PacedClock.wall_timeline`, so the
        figures are the real wall-clock lateness.

    Attributes
    ----------
    splices : list of (float, float)
        ``(timeline time, blend duration)`` of each :meth:`replace` applied in the last run.
    """

    def __init__(
        self,
        bus: ServoBus,
        clock: Clock | None = None,
        *,
        rate: float = 100.0,
        limits: JointLimits | None = None,
        path_tolerance: float | ArrayLike | None = None,
        goal_tolerance: float | ArrayLike | None = 0.05,
        goal_time_tolerance: float = 1.0,
        start_tolerance: float = 0.05,
        approach: bool = False,
        failure_window: float = 0.05,
        on_fault: Literal["torque_off", "hold"] = "torque_off",
        log: str | os.PathLike[str] | None = None,
        record: bool = False,
        progress: bool | None = None,
        precheck: bool = True,
        handle_signals: bool = True,
        sinks: Sequence[LogSink] = (),
        lookahead: float = 0.0,
        timing_clock: Clock | None = None,
    ) -> None:
        check_rate(rate)
        if not (math.isfinite(failure_window) and failure_window > 0):
            raise InvalidInput(
                f"failure_window must be > 0 s and finite, got {failure_window!r}: reads "
                "failing for longer than it stop the run in control (an infinite one never "
                "would)",
                argument="failure_window",
            )
        if on_fault not in ("torque_off", "hold"):
            raise InvalidInput(
                f"on_fault must be 'torque_off' or 'hold', got {on_fault!r}", argument="on_fault"
            )
        self.bus = bus
        self.clock: Clock = clock if clock is not None else MonotonicClock()
        if timing_clock is None and isinstance(self.clock, PacedClock):
            timing_clock = self.clock.wall_timeline
        self.timing_clock: Clock = timing_clock if timing_clock is not None else self.clock
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self.limits = limits if limits is not None else bus.limits
        self.joint_names = tuple(bus.joint_names)
        n = len(self.joint_names)
        if self.limits.n_joints != n:
            raise InvalidInput(
                f"limits have {self.limits.n_joints} joints, the bus has {n}", argument="limits"
            )
        self.path_tolerance = joint_array(path_tolerance, n, "path_tolerance")
        self.goal_tolerance = joint_array(goal_tolerance, n, "goal_tolerance")
        for key, value in (
            ("goal_time_tolerance", goal_time_tolerance),
            ("start_tolerance", start_tolerance),
        ):  # NaN compares false: a NaN start tolerance used to accept any start
            if not (math.isfinite(value) and value >= 0.0):
                raise InvalidInput(f"{key} must be a number >= 0, got {value!r}", argument=key)
        self.goal_time_tolerance = float(goal_time_tolerance)
        self.start_tolerance = float(start_tolerance)
        check_watchdog(bus, self.period)
        self.approach = approach
        self.failure_window = float(failure_window)
        self.on_fault = on_fault
        self.log_path = Path(log) if log is not None else None
        self.record = record
        self.progress = progress
        self.precheck = precheck
        self.handle_signals = handle_signals
        self.sinks = tuple(sinks)
        self.lookahead = check_lookahead(lookahead, self.period)
        self._lock = threading.Lock()
        self._pending: Motion | None = None
        self._run: Run | None = None  # the run in progress, under _lock
        self._stop_requested: StopReason | None = None
        self._signal: int | None = None  # the stop signal received in this run
        self._forced: int | None = None  # the signal received again
        self.splices: list[tuple[float, float]] = []  # (time, blend duration)
        self._read_cost = 0.0

    # ------------------------------------------------------------------ public control
    def replace(self, motion: Motion) -> None:
        """Splice ``motion`` in at the next cycle (thread-safe).

        The new trajectory is played from the next cycle on, its local time starting at
        its ``start_time``; a cubic blend joins the commanded position and velocity to it
        so neither jumps. It is checked against the limits first. A run that has reached its
        goal when the replacement arrives plays it before it ends. A controlled stop wins
        over a replacement still pending when the stop begins.

        Raises
        ------
        StreamRefused
            Joint names differ or it violates the limits; no run is in progress (before
            :meth:`run`, or after it ended: the replacement would be lost); the run is
            already in a controlled stop.
        """
        self._validate(motion)
        with self._lock:
            run = self._run
            if run is None:
                raise StreamRefused(
                    "replace(): no run in progress (it has ended or not started); pass the "
                    "trajectory to run() instead"
                )
            if run.stopping:
                why = run.reason.value if run.reason is not None else "stopping"
                raise StreamRefused(
                    f"replace(): the run is in a controlled stop ({why}: {run.message}); "
                    "nothing was replaced"
                )
            self._pending = motion

    def stop(self) -> None:
        """Request a controlled stop (thread-safe)."""
        with self._lock:
            self._stop_requested = StopReason.STOP_REQUESTED

    # ------------------------------------------------------------------ checks
    def _validate(self, motion: Motion) -> None:
        check_motion(motion, self.joint_names, self.limits, precheck=self.precheck)

    # ------------------------------------------------------------------ helpers
    def _read(self, budget_end: float, stats: dict[str, int]) -> tuple[JointState | None, str]:
        """Read with retries while the cycle budget allows; (state, last error text)."""
        last = ""
        for attempt in range(1, _MAX_READ_ATTEMPTS + 1):
            start = self.clock.now()
            try:
                state = self.bus.read_state()
            except PortError:
                raise
            except WatchdogTripped:
                raise
            except BusError as exc:
                stats["read_failures"] += 1
                last = str(exc)
                # retry when a good read (not another timeout) still fits before the budget ends
                fits = self.clock.now() + 1.5 * self._read_cost < budget_end
                if not (fits and attempt < _MAX_READ_ATTEMPTS):
                    break
                stats["retries"] += 1
                continue
            self._read_cost = 0.8 * self._read_cost + 0.2 * (self.clock.now() - start)
            return state, ""
        return None, last

    def run(
        self,
        motion: Motion,
        *,
        on_cycle: Callable[[CycleInfo], None] | None = None,
    ) -> StreamResult:
        """Play ``motion``; return how it went (never raises for run-time faults).

        While it plays, the objects that existed when it began are kept out of the garbage
        collector (:func:`drivers._heap.frozen_heap`): a full collection of a big
        program's heap cannot stall a cycle.

        Raises
        ------
        StreamRefused
            Before moving: limits violated, joints mismatched, or (:class:`StartMismatch`)
            start too far without ``approach``.
        BusError
            When the initial read fails (nothing moved).
        """
        self._validate(motion)
        with self._lock:
            self._pending = None
            self._stop_requested = None
            self._signal = self._forced = None
        self._read_cost = 0.0
        self.splices = []
        state0 = self._initial_state()
        timeline = Timeline()
        start = np.asarray(motion.position(motion.start_time), dtype=float)
        dev = np.abs(state0.position - start)
        begin = 0.0
        if np.any(dev > self.start_tolerance):
            worst = int(np.argmax(dev))
            if not self.approach:
                raise StartMismatch(
                    self.joint_names[worst], float(dev[worst]), float(self.start_tolerance)
                )
            from trajectory import plan

            approach_move = plan(
                np.vstack([np.clip(state0.position, self.limits.lower, self.limits.upper), start]),
                self.limits,
                joint_names=self.joint_names,
            )
            timeline.append(approach_move, 0.0)
            begin = float(approach_move.duration)
        timeline.append(motion, begin)
        goal = np.asarray(motion.position(motion.end_time), dtype=float)
        return self._loop(timeline, goal, state0, on_cycle)

    def _initial_state(self) -> JointState:
        last: BusError | None = None
        for _ in range(5):
            try:
                return self.bus.read_state()
            except PortError:
                raise
            except WatchdogTripped as exc:
                # the bus sat idle since it was opened: nothing moves yet, so clear the trip
                # (the servos hold where they are) and take over
                last = exc
                self.bus.hold()
            except BusError as exc:
                last = exc
        assert last is not None
        raise last

    def _ends(self, run: Run) -> bool:
        """Whether a run that :meth:`Run.finished` ends now; from then on replace() refuses.

        A replacement that arrived since the cycle began keeps a run that reached (or
        missed) its goal going: the next cycle splices it in.
        """
        with self._lock:
            if self._pending is not None and not run.stopping:
                run.reason, run.message = None, ""
                return False
            self._run = None
            return True

    def _take_requests(self, run: Run, t: float, flags: list[str]) -> bool:
        """Apply a stop request or a pending replacement (from other threads, callbacks or
        signals); True when a repeated signal forces the run to end now."""
        with self._lock:
            pending, self._pending = self._pending, None
            requested, forced = self._stop_requested, self._forced
        if forced is not None:
            return True
        if requested is not None and not run.stopping:
            # the message names the source, the reason says what happened:
            # 'stop: stop_requested (Streamer.stop())', 'stop: interrupted (Ctrl-C)'
            run.begin_stop(requested, _source(requested, self._signal))
        if pending is not None and not run.stopping:
            try:
                # the last command was meant for timeline time t + lookahead: join there
                at = t + self.lookahead
                v = (run.last_cmd - run.prev_cmd) / self.period
                segments, blend = splice(pending, at, run.last_cmd, v, self.limits)
            except TrajectoryError as exc:  # no way onto it within the limits: stop instead
                run.begin_stop(
                    StopReason.STOP_REQUESTED,
                    f"replace(): cannot reach the new trajectory within the limits ({exc})",
                )
                return False
            run.timeline.splice(at)
            run.timeline.extend(segments)
            self.splices.append((at, blend))
            run.goal = np.asarray(pending.position(pending.end_time), dtype=float)
            flags.append("splice")
        return False

    # ------------------------------------------------------------------ the loop
    def _on_signal(self, signum: signal.Signals) -> bool:
        """A stop signal during a run: the first asks for a controlled stop, a second forces
        the run to end holding position, a third escalates (:class:`KeyboardInterrupt`)."""
        with self._lock:
            if self._forced is not None:
                return True
            if self._signal is not None:
                self._forced = int(signum)
                return False
            self._signal = int(signum)
            self._stop_requested = StopReason.INTERRUPTED
            return False

    def _loop(
        self,
        timeline: Timeline,
        goal: FloatArray,
        state0: JointState,
        on_cycle: Callable[[CycleInfo], None] | None,
    ) -> StreamResult:
        """Run the cycles with the run's sinks, progress bar and signal handlers in place."""
        run = Run(self, timeline, goal, state0)
        with self._lock:
            self._run = run
        recorder = TraceRecorder(self.joint_names) if self.record else None
        sinks: list[LogSink] = [*self.sinks, *([] if recorder is None else [recorder])]
        bar = ProgressBar(timeline.end, enabled=self.progress)
        cpu0 = time.process_time()
        try:
            if self.log_path is not None:  # a file that cannot be created: nothing moved yet
                sinks.append(RunLogWriter(self.log_path, self.joint_names))
            with (
                SignalRequests(STOP_SIGNALS, self._on_signal, enabled=self.handle_signals),
                frozen_heap(),
            ):
                self._cycles(run, sinks, bar, on_cycle)
        except KeyboardInterrupt:
            # a signal no handler turned into a stop (or a third one): hold where the servos
            # are (never torque off on a moving joint) and leave; the log ends saying so
            with contextlib.suppress(BusError):
                self.bus.hold()
            flags = ["interrupted"]
            self._emit(sinks, run, run.t, run.last_cmd, None, None, flags, StopReason.INTERRUPTED)
            raise
        finally:
            with self._lock:
                self._run = None
            bar.close()
            self._close_sinks(run, sinks)
        result = run.result(time.process_time() - cpu0, self.log_path)
        trace = None if recorder is None else recorder.trace()
        return _replace(
            result,
            trace=trace,
            path_tolerance=self.path_tolerance,
            signal=self._signal,
            forced=run.forced,
        )

    def _close_sinks(self, run: Run, sinks: list[LogSink]) -> None:
        """Close every sink; a log that cannot be completed makes a completed run fail."""
        for sink in sinks:
            try:
                sink.close()
            except LogWriteFailed as exc:
                if run.reason in (None, StopReason.COMPLETED):
                    run.reason, run.message = StopReason.LOG_FAILED, str(exc)

    def _emit(
        self,
        sinks: list[LogSink],
        run: Run,
        t: float,
        cmd: FloatArray,
        ref: FloatArray | None,
        state: JointState | None,
        flags: list[str],
        reason: StopReason | None,
    ) -> None:
        """Hand this cycle's row to every sink; a sink that fails is dropped and the run
        stops in control (``log_failed``)."""
        row = LogRow(
            cycle=run.cycles,
            time=t,
            clock=self.clock.now(),
            command=cmd,
            reference=ref,
            measured=None if state is None else state.position,
            velocity=None if state is None else state.velocity,
            flags=tuple(flags),
            stop="" if reason is None else reason.value,
        )
        for sink in list(sinks):
            try:
                sink.write(row)
            except LogWriteFailed as exc:
                sinks.remove(sink)
                run.stop_or_end(reason is not None, StopReason.LOG_FAILED, str(exc))

    def _cycles(
        self,
        run: Run,
        sinks: list[LogSink],
        bar: ProgressBar,
        on_cycle: Callable[[CycleInfo], None] | None,
    ) -> None:
        """The timing skeleton: absolute deadlines, missed ones skipped to keep the grid.

        The run's timeline waits for a late cycle (it is played late, the command sequence
        stays continuous); after a gap of :data:`SERVOS_AT_REST_AFTER` or more the servos
        have reached their last goal and stopped, and :meth:`Run.rejoin` takes them on
        from rest within the acceleration limits.
        """
        period = self.period
        timing = self.timing_clock
        separate_timing = timing is not self.clock
        t0 = self.clock.now()
        deadline = t0
        prev_wake: float | None = None
        while True:
            self.clock.sleep_until(deadline)
            wake = self.clock.now()
            late = wake - deadline
            if late >= period:  # woke up cycles late: skip, keep the grid, play late
                skip = int(late // period)
                run.missed += skip
                deadline += skip * period
                run.delay += skip * period
            if separate_timing:  # statistics on the timing (wall) clock
                wake = timing.now()
                if wake - deadline >= period:  # late in real time: played late
                    run.missed += 1
            run.lateness.append(wake - deadline)
            if prev_wake is not None:
                run.periods.append(wake - prev_wake)
            prev_wake = wake
            cycle = _Cycle(deadline - t0 - run.delay, deadline, late if late >= period else 0.0)
            if self._cycle(run, cycle, sinks, bar, on_cycle):
                return
            if timing.now() > deadline + period:
                run.overruns += 1
            deadline += period

    def _cycle(
        self,
        run: Run,
        cycle: _Cycle,
        sinks: list[LogSink],
        bar: ProgressBar,
        on_cycle: Callable[[CycleInfo], None] | None,
    ) -> bool:
        """One cycle: command, write, read back, judge, call back, log; True if it ends the run."""
        t = cycle.t
        flags: list[str] = []
        if self._take_requests(run, t, flags):
            self._force_hold(run, t, sinks)
            return True
        rested = run.rested(cycle.late, cycle.deadline)  # a late wake-up, failed writes
        if rested >= SERVOS_AT_REST_AFTER:
            run.rejoin(t, rested, flags)
        before, cmd = len(flags), run.command(t, flags)
        if rested < SERVOS_AT_REST_AFTER:  # a stall while the command was computed
            rested = run.rested(cycle.late, cycle.deadline)
            if rested >= SERVOS_AT_REST_AFTER:
                del flags[before:]
                run.rejoin(t, rested, flags)
                cmd = run.command(t, flags)
        if "splice" in flags or "rejoin" in flags:
            bar.duration = max(run.timeline.end, 1e-9)
        try:
            self.bus.write_positions(cmd)
            run.sent(cmd, t + self.period)
            state, err_text = self._read(cycle.deadline + self.period * 0.9, run.stats)
        except (WatchdogTripped, PortError) as exc:
            self._lost(run, exc, flags)
            self._emit(sinks, run, t, cmd, None, None, flags, run.reason)
            run.cycles += 1
            return True
        except BusError as exc:  # a write failed (rare): counted, no read-back this cycle
            run.stats["write_failures"] += 1
            state, err_text = None, str(exc)
            run.write_failed(err_text)
        ref = run.observe(t, state, err_text, flags)
        done = run.finished(t, state) and self._ends(run)
        if on_cycle is not None and not run.callback_failed:
            info = CycleInfo(run.cycles, t, cmd, ref, state, run.stopping)
            try:
                on_cycle(info)
            except Exception as exc:  # the callback's failure is the run's: stop in control
                run.callback_failed = True
                text = f"the on_cycle callback raised {type(exc).__name__}: {exc}"
                run.stop_or_end(done, StopReason.CALLBACK_FAILED, text)
        if done:
            flags.append("done")
        self._emit(sinks, run, t, cmd, ref, state, flags, run.reason if done else None)
        run.cycles += 1
        bar.update(t, run.worst)
        return done

    def _lost(self, run: Run, exc: BusError, flags: list[str]) -> None:
        """End at once: a tripped Bus Watchdog (the servos stopped) or a lost port."""
        if isinstance(exc, WatchdogTripped):
            flags.append("watchdog")
            run.end(StopReason.WATCHDOG, str(exc))
            with contextlib.suppress(BusError):
                self.bus.hold()  # release the trip; the servos hold where they are
        else:
            flags.append("port_lost")
            run.end(StopReason.PORT_LOST, str(exc))

    def _force_hold(self, run: Run, t: float, sinks: list[LogSink]) -> None:
        """A repeated signal: the servos hold where they are now (torque stays on), the run
        ends (not a controlled stop: ``forced``)."""
        with contextlib.suppress(BusError):
            self.bus.hold()
        run.forced = True
        again = _source(StopReason.INTERRUPTED, self._forced)
        run.end(
            StopReason.INTERRUPTED,
            f"{again} again during the controlled stop ({run.message}): the servos hold "
            "where they were, torque on",
        )
        self._emit(sinks, run, t, run.last_cmd, None, None, ["forced"], run.reason)
        run.cycles += 1


@dataclass(frozen=True)
class _Cycle:
    """When a cycle runs: timeline time ``t`` (s), its deadline on the streamer's clock and
    how late it woke when it skipped missed ones (0 otherwise), s."""

    t: float
    deadline: float
    late: float


def _source(reason: StopReason, signum: int | None) -> str:
    """What asked for a stop, for the stop message ('Ctrl-C', 'SIGTERM', 'Streamer.stop()')."""
    if reason is StopReason.STOP_REQUESTED or signum is None:
        return "Streamer.stop()" if reason is StopReason.STOP_REQUESTED else "a signal"
    if signum == signal.SIGINT:
        return "Ctrl-C"
    return signal.Signals(signum).name
