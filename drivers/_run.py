"""One run of the streamer: its timeline and the decisions each cycle makes.

:class:`Timeline` is what the run plays: motions back to back on the run's time axis
(0 = first cycle), its end state held after the last. :class:`Run` holds one run's state
and decides, per cycle, the command (clamped to the position limits and the per-cycle
step), the checks (tracking, path tolerance, hardware faults, read failures) and the end
(goal reached, goal time over, controlled stop done). The timing loop and the bus I/O are
the :class:`~drivers.streamer.Streamer`'s.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers._samples import Samples
from drivers.bus import JointState
from drivers.errors import BusError, decode_hardware_error
from drivers.stream_result import StopReason, StreamResult
from trajectory.blends import Braking, Segment, splice
from trajectory.errors import TrajectoryError
from trajectory.hermite import _DerivativeMethods

if TYPE_CHECKING:
    from drivers.streamer import Streamer
    from trajectory import Motion, Sampler

__all__ = ["Run", "Timeline"]

FloatArray = NDArray[np.float64]


class _Piece:
    """A motion played on ``[begin, end]`` of the timeline, local time = t − shift."""

    def __init__(self, motion: Motion, begin: float, end: float, shift: float) -> None:
        self.motion = motion
        self.begin = begin
        self.end = end
        self.shift = shift
        self._samplers: dict[str, Sampler] = {}

    def copy(self) -> _Piece:
        return _Piece(self.motion, self.begin, self.end, self.shift)

    def state(self, t: float, channel: str) -> tuple[FloatArray, FloatArray]:
        s = self._samplers.get(channel)
        if s is None:
            s = self._samplers[channel] = self.motion.sampler()
        tl = min(max(t, self.begin), self.end) - self.shift
        p, v, _a = s.state(tl)
        return np.asarray(p, dtype=float), np.asarray(v, dtype=float)


class Timeline:
    """Pieces back to back; after the last one, its end state holds."""

    def __init__(self) -> None:
        self.pieces: list[_Piece] = []

    def append(self, motion: Motion, begin: float) -> None:
        end = begin + float(motion.duration)
        self.pieces.append(_Piece(motion, begin, end, begin - float(motion.start_time)))

    def extend(self, segments: list[Segment]) -> None:
        """Play ``segments`` after the pieces there are (as :func:`trajectory.blends.splice`
        returns them)."""
        self.pieces += [_Piece(s.motion, s.begin, s.end, s.shift) for s in segments]

    def splice(self, at: float) -> None:
        """Drop everything after ``at`` (pieces starting later are removed, one is cut)."""
        self.pieces = [p for p in self.pieces if p.begin < at] or self.pieces[:1]
        last = self.pieces[-1]
        last.end = min(last.end, at)

    @property
    def end(self) -> float:
        return self.pieces[-1].end

    def piece_at(self, t: float) -> _Piece:
        for piece in self.pieces:
            if t <= piece.end:
                return piece
        return self.pieces[-1]

    def state(self, t: float, channel: str) -> tuple[FloatArray, FloatArray]:
        for piece in self.pieces:
            if t <= piece.end:
                return piece.state(t, channel)
        return self.pieces[-1].state(t, channel)


class TimelineMotion(_DerivativeMethods):
    """What a timeline plays from ``begin`` on, as a :class:`~trajectory.Motion` on the
    timeline's time axis (a frozen copy: later splices of the timeline do not change it).

    A rejoin after a stall splices onto it, as :meth:`Streamer.replace` splices onto a new
    trajectory.
    """

    def __init__(self, timeline: Timeline, begin: float, joint_names: tuple[str, ...]) -> None:
        self._timeline = Timeline()
        self._timeline.pieces = [p.copy() for p in timeline.pieces]
        self.joint_names = joint_names
        self.n_joints = len(joint_names)
        self.start_time = float(begin)
        self.end_time = max(self.start_time, timeline.end)

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    def _local(self, t: float) -> tuple[_Piece, float]:
        t = min(max(float(t), self.start_time), self.end_time)
        piece = self._timeline.piece_at(t)
        return piece, min(max(t, piece.begin), piece.end) - piece.shift

    def evaluate(self, t: ArrayLike, order: int = 0) -> FloatArray:
        times = np.asarray(t, dtype=float)
        values = []
        for ti in times.reshape(-1).tolist():
            piece, tl = self._local(ti)
            values.append(np.asarray(piece.motion.evaluate(tl, order), dtype=float))
        out = np.asarray(values, dtype=float).reshape(-1, self.n_joints)
        return out[0] if times.ndim == 0 else out

    def state(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.position(t), self.velocity(t), self.acceleration(t)

    def sampler(self) -> TimelineMotion:
        return self


class Run:
    """The state of one run and the decisions of each cycle (command, checks, end)."""

    def __init__(
        self, streamer: Streamer, timeline: Timeline, goal: FloatArray, state0: JointState
    ) -> None:
        self.s = streamer
        self.timeline = timeline
        self.goal = goal
        lim = streamer.limits
        self.period = streamer.period
        self.lower = np.asarray(lim.lower, dtype=float)
        self.upper = np.asarray(lim.upper, dtype=float)
        self.step_max = np.asarray(lim.velocity, dtype=float) * self.period
        n = len(streamer.joint_names)
        self.last_cmd = np.clip(state0.position, self.lower, self.upper)
        self.prev_cmd = self.last_cmd.copy()
        self.last_cmd_time = 0.0  # timeline time the last command was meant for
        self.stats = {"retries": 0, "read_failures": 0, "write_failures": 0}
        self.sq_err = np.zeros(n)
        self.max_err = np.zeros(n)
        self.n_err = 0
        tol = streamer.path_tolerance
        self.margin = None if tol is None else np.full(n, np.inf)
        self.final_err = np.abs(goal - state0.position)
        self.holding: tuple[bool, ...] = ()
        self.reason: StopReason | None = None
        self.message = ""
        self.stopping = False
        self.braking: Braking | None = None
        self.stop_begin = 0.0
        self.stop_end = 0.0
        self.periods = Samples()  # wake-to-wake periods on the timing clock, s
        self.lateness = Samples()  # wake-up after the deadline on the timing clock, s
        self.missed = 0
        self.overruns = 0
        self.cycles = 0
        self.worst = 0.0
        self.faulted: set[int] = set()
        self.t = 0.0
        self.last_good = streamer.clock.now()
        self.last_write = self.last_good  # when a goal write last reached the bus
        self.unreachable = False  # writes failed for failure_window during the stop
        self.a_step = np.asarray(lim.acceleration, dtype=float) * self.period**2
        self.delay = 0.0  # timeline time behind the streamer's clock: late cycles, failed writes, s
        self.forced = False  # a repeated signal ended the run holding position
        self.callback_failed = False

    # ---------------------------------------------------------------- stop
    def end(self, reason: StopReason, message: str) -> None:
        """End at once (no braking): the servos stopped already or cannot be reached."""
        self.reason, self.message = reason, message

    def begin_stop(self, reason: StopReason, message: str) -> None:
        """Start a controlled stop from the last command (first cause wins)."""
        if self.stopping:
            return
        self.stopping = True
        self.reason, self.message = reason, message
        v = (self.last_cmd - self.prev_cmd) / self.period
        self.braking = Braking.of(self.last_cmd, v, self.s.limits)
        self.stop_begin = self.last_cmd_time
        self.stop_end = self.last_cmd_time + self.braking.duration

    def stop_or_end(self, done: bool, reason: StopReason, message: str) -> None:
        """A failure at run time: a controlled stop, or the reason of a run ending anyway."""
        if done:
            self.reason, self.message = reason, message
        else:
            self.begin_stop(reason, message)

    def rested(self, late: float, deadline: float) -> float:
        """How long the servos have rested at their last goal before this cycle's write, s.

        The time since a goal last reached the bus, less the period that goal was meant
        for: long after a stall of the host, or after writes that failed; short for a late
        cycle right after a late write (the servos are still moving). Before the first
        write, the cycle's lateness ``late`` or the time since its ``deadline``.
        """
        now = self.s.clock.now()
        if self.cycles:
            return now - self.last_write - self.period + 1e-9
        return max(late, now - deadline)

    def rejoin(self, t: float, late: float, flags: list[str]) -> None:
        """After missed deadlines the servos rest at their last goal: go on from rest.

        The commanded velocity becomes 0 (the servos reached the last goal and waited
        there). When the next target is further than one acceleration-limited step from
        rest, the timeline is spliced from rest back onto itself (within the position,
        velocity and acceleration limits); when no such splice exists, a controlled stop
        (``stalled``). A controlled stop in progress is complete: the servos are at rest.
        """
        rest = np.zeros_like(self.last_cmd)
        self.prev_cmd = self.last_cmd.copy()
        if self.stopping:
            self.braking = Braking.of(self.last_cmd, rest, self.s.limits)
            self.stop_begin = self.stop_end = self.last_cmd_time
            return
        target, _ = self.timeline.state(t + self.period + self.s.lookahead, "cmd")
        if np.all(np.abs(target - self.last_cmd) <= self.a_step):
            return
        at = t + self.s.lookahead
        view = TimelineMotion(self.timeline, at, self.s.joint_names)
        try:
            segments, _ = splice(view, at, self.last_cmd, rest, self.s.limits)
        except TrajectoryError as exc:
            self.begin_stop(
                StopReason.STALLED,
                f"the loop woke {late:.3f} s late and no move from rest rejoins the "
                f"trajectory within the limits ({exc})",
            )
            return
        self.timeline.splice(at)
        self.timeline.extend(segments)
        flags.append("rejoin")

    # ---------------------------------------------------------------- command
    def command(self, t: float, flags: list[str]) -> FloatArray:
        """The goal for ``t + period``, clamped to the limits and the per-cycle step."""
        self.t = t
        if self.stopping and self.braking is not None:
            target = self.braking.position(t + self.period - self.stop_begin)
            flags.append("stopping")
        else:
            target, _ = self.timeline.state(t + self.period + self.s.lookahead, "cmd")
        cmd = np.clip(target, self.lower, self.upper)
        cmd = np.clip(cmd, self.last_cmd - self.step_max, self.last_cmd + self.step_max)
        cmd = np.clip(cmd, self.lower, self.upper)
        if float(np.max(np.abs(cmd - target))) > 1e-9:
            flags.append("clamped")
        return cmd

    def sent(self, cmd: FloatArray, meant_for: float) -> None:
        """Record that ``cmd`` reached the bus."""
        self.prev_cmd, self.last_cmd = self.last_cmd, cmd
        self.last_cmd_time = meant_for
        self.last_write = self.s.clock.now()

    def write_failed(self, text: str) -> None:
        """A goal write failed. Failing for ``failure_window``: a controlled stop
        (``communication``). During a stop, writes failing for the window plus the braking's
        duration mean the stop cannot reach the servos: the run ends with it (they hold
        the last goal written). The timeline waits a period: the next goal continues the
        last one written, as after a late cycle."""
        self.delay += self.period
        failing = self.s.clock.now() - self.last_write
        if failing < self.s.failure_window:
            return
        message = f"goal writes failing for {failing:.3f} s: {text}"
        if not self.stopping:
            self.begin_stop(StopReason.COMMUNICATION, message)
            return
        braking = self.braking.duration if self.braking is not None else 0.0
        if not self.unreachable and failing >= self.s.failure_window + braking + self.period:
            self.unreachable = True
            self.message += f"; {message}: the servos hold the last goal written"

    # ---------------------------------------------------------------- checks
    def observe(
        self, t: float, state: JointState | None, err_text: str, flags: list[str]
    ) -> FloatArray:
        """Tracking statistics, path tolerance, faults, read failures; returns the reference."""
        s = self.s
        ref, _ = self.timeline.state(t, "ref")
        if self.stopping:  # the reference is the braking command meant for now
            ref = self.prev_cmd
        now = s.clock.now()
        if state is None:
            flags.append("read_failed")
            if now - self.last_good >= s.failure_window:
                self.begin_stop(
                    StopReason.COMMUNICATION,
                    f"no complete read-back for {now - self.last_good:.3f} s: {err_text}",
                )
            return ref
        self.last_good = now
        err = ref - state.position
        abs_err = np.abs(err)
        self.final_err = np.abs(self.goal - state.position)
        if not self.stopping:
            self.sq_err += err * err
            self.max_err = np.maximum(self.max_err, abs_err)
            self.n_err += 1
            self.worst = max(self.worst, float(abs_err.max()))
            self._path_tolerance(
                t, np.where(state.holding, 0.0, abs_err) if state.holding else abs_err
            )
        self.holding = state.holding
        self._faults(state, flags)
        return ref

    def _path_tolerance(self, t: float, abs_err: FloatArray) -> None:
        tol = self.s.path_tolerance
        if tol is None or self.margin is None:
            return
        live = ~np.isnan(tol)
        self.margin[live] = np.minimum(self.margin[live], tol[live] - abs_err[live])
        bad = live & (abs_err > np.where(live, tol, np.inf))
        if bad.any() and t <= self.timeline.end:
            k = int(np.flatnonzero(bad)[0])
            self.begin_stop(
                StopReason.PATH_TOLERANCE,
                f"joint {self.s.joint_names[k]!r} is {abs_err[k]:.4f} rad off its path at "
                f"t = {t:.3f} s (path tolerance {tol[k]} rad)",
            )

    def _faults(self, state: JointState, flags: list[str]) -> None:
        new = [k for k in state.faulted if k not in self.faulted]
        if not new:
            return
        self.faulted.update(new)
        names = self.s.joint_names
        bits = getattr(self.s.bus, "error_bit_names", None)  # the family's names (Dynamixel)
        desc = "; ".join(
            f"{names[k]}: " + ", ".join(decode_hardware_error(state.hardware_error[k], bits))
            for k in new
        )
        flags.append("hardware_error")
        if self.s.on_fault == "torque_off":
            with contextlib.suppress(BusError):
                self.s.bus.set_torque(False, new)
        self.begin_stop(StopReason.HARDWARE_FAULT, f"hardware error on {desc}")

    # ---------------------------------------------------------------- end
    def finished(self, t: float, state: JointState | None) -> bool:
        """Whether this cycle ends the run (braking done, goal reached, goal time over)."""
        if self.stopping:
            if self.unreachable:
                return True
            return self.last_cmd_time >= self.stop_end + self.period  # the hold is written too
        if t < self.timeline.end or state is None:
            return False
        gtol = self.s.goal_tolerance
        final = np.where(self.holding, 0.0, self.final_err) if self.holding else self.final_err
        if gtol is None or bool(np.all(np.isnan(gtol) | (final <= np.nan_to_num(gtol)))):
            self.reason = StopReason.COMPLETED
            return True
        if t - self.timeline.end <= self.s.goal_time_tolerance:
            return False
        k = int(np.argmax(np.nan_to_num(final - np.nan_to_num(gtol))))
        self.reason = StopReason.GOAL_TOLERANCE
        self.message = (
            f"joint {self.s.joint_names[k]!r} is {self.final_err[k]:.4f} rad from its goal "
            f"{self.s.goal_time_tolerance} s after the end (goal tolerance {gtol[k]} rad)"
        )
        return True

    def result(self, cpu: float, log_path: Path | None) -> StreamResult:
        """The :class:`StreamResult` of this run."""
        nominal = self.period
        perr = self.periods.mapped(lambda p: np.abs(p - nominal))
        if not perr.size:
            perr.append(0.0)
        if self.reason is None:  # pragma: no cover - every exit path sets a reason
            raise RuntimeError("stream ended without a stop reason")
        margin = self.margin
        return StreamResult(
            reason=self.reason,
            message=self.message,
            joint_names=self.s.joint_names,
            cycles=self.cycles,
            duration=self.t,
            rms_error=np.sqrt(self.sq_err / max(self.n_err, 1)),
            max_error=self.max_err,
            path_margin=None if margin is None else np.where(np.isinf(margin), np.nan, margin),
            final_error=self.final_err,
            period_p50=perr.percentile(50),
            period_p99=perr.percentile(99),
            period_max=perr.max(),
            missed_deadlines=self.missed,
            overruns=self.overruns,
            retries=self.stats["retries"],
            read_failures=self.stats["read_failures"],
            write_failures=self.stats["write_failures"],
            cpu_time=cpu,
            rate=self.s.rate,
            log_path=log_path,
            periods=self.periods,
            lateness=self.lateness,
            holding=tuple(self.holding),
        )
