"""The streamer's rules, pinned where mutation testing found them loose (tools/mutation.py,
module ``streamer_core``).

Virtual time and the in-test bus of ``test_streamer_logic``; the oracles are the bus's own
record of every write, counts of cycles and log rows, stall and lateness figures worked out
from the clock, and the exact stop messages the docs promise, never the streamer's own
evaluation. The option checks of ``drivers.stream_checks`` are in
``test_streamer_checks_mutants.py``.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from drivers import (
    CycleInfo,
    StopReason,
    Streamer,
    StreamRefused,
    StreamResult,
)
from drivers.bus import JointState
from drivers.clock import MonotonicClock, PacedClock
from drivers.errors import BusError, BusTimeout, PortError, StartMismatch, WatchdogTripped
from drivers.run_log import LogRow, LogWriteFailed
from drivers.streamer import _source
from sim import VirtualClock
from tests.drivers.test_streamer_logic import (
    LIMITS,
    NAMES,
    FakeBus,
    InterruptingClock,
    move,
    read_log,
)
from tests.drivers.test_streamer_shutdown import StallingClock
from trajectory import CubicHermite, JointLimits
from trajectory.errors import InvalidInput

FloatArray = NDArray[np.float64]


def test_a_watchdog_trip_is_the_run_message(tmp_path: Path) -> None:
    clock = VirtualClock()
    trip = WatchdogTripped([1, 2])

    def tripped(t: float) -> BaseException | None:
        return trip if t > 0.3 else None

    result = Streamer(FakeBus(clock, LIMITS, write_fault=tripped), clock).run(
        move([[0, 0], [0.5, 0.4]])
    )
    assert result.reason is StopReason.WATCHDOG
    assert result.message == str(trip)


class HoldFails(FakeBus):
    def hold(self) -> None:
        self.held += 1
        raise BusError("hold: no answer")


@pytest.mark.parametrize(
    ("signum", "name"), [(signal.SIGTERM, "SIGTERM"), (signal.SIGINT, "Ctrl-C")]
)
def test_a_repeated_signal_ends_with_one_forced_row_even_when_hold_fails(
    tmp_path: Path, signum: signal.Signals, name: str
) -> None:
    clock = VirtualClock()
    bus = HoldFails(clock, LIMITS)
    log = tmp_path / "run.csv"
    pending = [signum, signum]

    def on_cycle(info: object) -> None:
        if pending and clock.now() >= 0.6:
            signal.raise_signal(pending.pop(0))

    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.forced
    assert bus.held == 1
    assert result.message == (
        f"{name} again during the controlled stop ({name}): the servos hold where they "
        "were, torque on"
    )
    rows = read_log(log)
    # one row per cycle, the forced one last: it repeats the last goal sent
    assert result.cycles == len(rows) == len(bus.writes) + 1
    assert [int(r["cycle"]) for r in rows] == list(range(result.cycles))
    last = [float(rows[-1][f"{j}:cmd"]) for j in NAMES]
    np.testing.assert_allclose(last, bus.writes[-1][1], rtol=0, atol=1e-6)
    assert (rows[-1]["flags"], rows[-1]["stop"]) == ("forced", "interrupted")


def test_a_watchdog_trip_whose_release_fails_still_ends_the_run() -> None:
    clock = VirtualClock()

    def tripped(t: float) -> BaseException | None:
        return WatchdogTripped([1]) if t > 0.3 else None

    bus = HoldFails(clock, LIMITS, write_fault=tripped)
    result = Streamer(bus, clock).run(move([[0, 0], [0.5, 0.4]]))
    assert (result.reason, bus.held) == (StopReason.WATCHDOG, 1)


def test_a_lost_port_is_the_run_message_and_the_last_rows_flag(tmp_path: Path) -> None:
    clock = VirtualClock()
    lost = PortError("/dev/ttyUSB0", "device disconnected")

    def fault(t: float) -> BaseException | None:
        return lost if t > 0.3 else None

    log = tmp_path / "run.csv"
    result = Streamer(FakeBus(clock, LIMITS, write_fault=fault), clock, log=log).run(
        move([[0, 0], [0.5, 0.4]])
    )
    assert result.reason is StopReason.PORT_LOST
    assert result.message == str(lost)
    rows = read_log(log)
    assert (rows[-1]["flags"], rows[-1]["stop"]) == ("port_lost", "port_lost")


def test_a_stop_request_after_a_signal_in_the_same_cycle_is_named_as_the_request() -> None:
    clock = VirtualClock()
    streamer = Streamer(FakeBus(clock, LIMITS), clock)
    sent = {"done": False}

    def on_cycle(info: object) -> None:
        if not sent["done"] and clock.now() >= 0.6:
            sent["done"] = True
            signal.raise_signal(signal.SIGINT)
            streamer.stop()  # the later request is the one the stop is taken for

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert (result.reason, result.message) == (StopReason.STOP_REQUESTED, "Streamer.stop()")
    assert result.signal == signal.SIGINT


@pytest.mark.parametrize(
    ("reason", "signum", "text"),
    [
        (StopReason.STOP_REQUESTED, None, "Streamer.stop()"),
        (StopReason.STOP_REQUESTED, signal.SIGINT, "Streamer.stop()"),
        (StopReason.INTERRUPTED, None, "a signal"),
        (StopReason.INTERRUPTED, signal.SIGINT, "Ctrl-C"),
        (StopReason.INTERRUPTED, signal.SIGTERM, "SIGTERM"),
        (StopReason.INTERRUPTED, signal.SIGHUP, "SIGHUP"),
    ],
)
def test_the_source_of_a_stop_is_named(reason: StopReason, signum: int | None, text: str) -> None:
    assert _source(reason, signum) == text


def test_a_refused_replace_says_why_in_full() -> None:
    clock = VirtualClock()
    streamer = Streamer(FakeBus(clock, LIMITS), clock, progress=False)
    other = move([[0.9, -1.8], [0.0, 0.0]])
    with pytest.raises(StreamRefused) as info:
        streamer.replace(other)
    assert str(info.value) == (
        "replace(): no run in progress (it has ended or not started); pass the trajectory "
        "to run() instead"
    )
    refused: list[str] = []

    def on_cycle(info: CycleInfo) -> None:
        if info.time >= 0.5 and not info.stopping:
            streamer.stop()
        elif info.stopping and not refused:
            with pytest.raises(StreamRefused) as exc:
                streamer.replace(other)
            refused.append(str(exc.value))

    streamer.run(move([[0.0, 0.0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert refused == [
        "replace(): the run is in a controlled stop (stop_requested: Streamer.stop()); "
        "nothing was replaced"
    ]


# ----------------------------------------------------------------------- the options
@pytest.mark.parametrize("window", [0.0, -0.01, float("nan"), float("inf")])
def test_a_failure_window_that_is_not_a_positive_number_is_refused(window: float) -> None:
    clock = VirtualClock()
    with pytest.raises(InvalidInput) as info:
        Streamer(FakeBus(clock, LIMITS), clock, failure_window=window)
    assert info.value.argument == "failure_window"
    assert str(info.value).startswith(f"failure_window must be > 0 s and finite, got {window!r}")


def test_on_fault_takes_the_two_documented_values_only() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    assert Streamer(bus, clock, on_fault="hold").on_fault == "hold"
    assert Streamer(bus, clock).on_fault == "torque_off"
    with pytest.raises(InvalidInput) as info:
        Streamer(bus, clock, on_fault="off")  # type: ignore[arg-type]
    assert info.value.argument == "on_fault"
    assert str(info.value) == "on_fault must be 'torque_off' or 'hold', got 'off'"


def test_limits_for_another_number_of_joints_are_refused() -> None:
    clock = VirtualClock()
    one = JointLimits([[-1.0, 1.0]], 1.0, 4.0)
    with pytest.raises(InvalidInput) as info:
        Streamer(FakeBus(clock, LIMITS), clock, limits=one)
    assert info.value.argument == "limits"
    assert str(info.value) == "limits have 1 joints, the bus has 2"


def test_the_defaults_the_docs_state() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    s = Streamer(bus, clock)
    assert (s.rate, s.period) == (100.0, 0.01)
    assert s.limits is bus.limits
    assert s.joint_names == NAMES
    assert s.path_tolerance is None
    np.testing.assert_array_equal(s.goal_tolerance, [0.05, 0.05])
    assert (s.goal_time_tolerance, s.start_tolerance, s.failure_window) == (1.0, 0.05, 0.05)
    assert (s.approach, s.record, s.precheck, s.handle_signals) == (False, False, True, True)
    assert (s.log_path, s.progress, s.sinks, s.lookahead) == (None, None, (), 0.0)
    assert s.timing_clock is clock
    plain = Streamer(bus)
    assert isinstance(plain.clock, MonotonicClock)
    assert plain.timing_clock is plain.clock
    paced = PacedClock(clock)
    timing = Streamer(bus, paced).timing_clock  # a new view each time: compare the type
    assert timing is not paced
    assert type(timing) is type(paced.wall_timeline)
    s = Streamer(bus, clock, rate=40, goal_tolerance=[0.1, float("nan")], log="x.csv")
    assert s.period == 0.025
    assert s.log_path == Path("x.csv")
    np.testing.assert_array_equal(s.goal_tolerance, [0.1, np.nan])


# ----------------------------------------------------------------------- rows and cycles
class Rows:
    """A sink that keeps every row it is handed."""

    def __init__(self, fail_on_close: bool = False) -> None:
        self.rows: list[LogRow] = []
        self.closed = 0
        self.fail_on_close = fail_on_close

    def write(self, row: LogRow) -> None:
        self.rows.append(row)

    def close(self) -> None:
        self.closed += 1
        if self.fail_on_close:
            raise LogWriteFailed(Path("/mnt/usb/run.csv"), OSError(28, "No space left"))


class Moving(FakeBus):
    """Reports a velocity that differs from every position (to tell the columns apart)."""

    def read_state(self) -> JointState:
        s = super().read_state()
        return JointState(s.time, s.position, np.array([0.1, -0.2]), s.current, s.hardware_error)


def test_every_row_and_callback_is_the_cycle_as_the_bus_saw_it() -> None:
    clock = VirtualClock()
    bus = Moving(clock, LIMITS)
    sink = Rows()
    infos: list[CycleInfo] = []
    traj = move([[0, 0], [0.4, -0.3]])
    result = Streamer(bus, clock, sinks=[sink]).run(traj, on_cycle=infos.append)
    assert result.ok
    rows = sink.rows
    n = result.cycles
    assert len(rows) == len(infos) == len(bus.writes) == n
    assert sink.closed == 1
    for k, (row, info, (t_write, q)) in enumerate(zip(rows, infos, bus.writes, strict=True)):
        assert row.cycle == info.index == k
        assert row.time == pytest.approx(0.01 * k, abs=1e-12) == info.time
        assert row.clock == pytest.approx(t_write + 0.0005, abs=1e-12)  # after the read
        np.testing.assert_array_equal(row.command, q)
        np.testing.assert_array_equal(info.command, q)
        np.testing.assert_array_equal(row.measured, q)  # the FakeBus is where it was sent
        assert info.state is not None
        np.testing.assert_array_equal(info.state.position, q)
        np.testing.assert_array_equal(row.velocity, [0.1, -0.2])
        assert row.reference is not None
        np.testing.assert_allclose(row.reference, traj.position(min(row.time, traj.duration)))
        np.testing.assert_array_equal(info.reference, row.reference)
        assert not info.stopping
    assert [r.stop for r in rows] == [""] * (n - 1) + ["completed"]
    assert "done" in rows[-1].flags
    assert not any("done" in r.flags for r in rows[:-1])


def test_a_sink_that_fails_to_close_fails_a_completed_run_only() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[Rows(fail_on_close=True)]).run(traj)
    assert result.reason is StopReason.LOG_FAILED
    assert result.message == "cannot write the run log /mnt/usb/run.csv: No space left"
    streamer = Streamer(FakeBus(clock, LIMITS), clock, sinks=[Rows(fail_on_close=True)])

    def stop(info: CycleInfo) -> None:
        if info.time >= 0.2:
            streamer.stop()

    result = streamer.run(traj, on_cycle=stop)
    assert (result.reason, result.message) == (StopReason.STOP_REQUESTED, "Streamer.stop()")


def test_a_stall_skips_whole_periods_and_the_timeline_waits() -> None:
    # the sleep for deadline d wakes at d + 0.035: three periods are skipped (the next
    # deadline is d + 0.04), the cycle runs 5 ms late, the timeline does not jump
    clock = StallingClock(at=0.3, stall=0.035)
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[sink]).run(move([[0, 0], [0.4, -0.3]]))
    assert result.ok
    assert (result.missed_deadlines, result.overruns) == (3, 0)
    times = np.array([r.time for r in sink.rows])
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    clocks = np.array([r.clock for r in sink.rows])
    gaps = np.diff(clocks)
    k = int(np.argmax(gaps))
    assert gaps[k] == pytest.approx(0.045, abs=1e-12)  # 0.01 + the 0.035 stall
    assert gaps[k + 1] == pytest.approx(0.005, abs=1e-12)  # back on the grid
    np.testing.assert_allclose(np.delete(gaps, [k, k + 1]), 0.01, atol=1e-12)
    late = np.asarray(result.lateness)  # the samples, sorted (the order is the log's)
    assert len(late) == result.cycles
    assert late[-1] == pytest.approx(0.005, abs=1e-12)  # one cycle 5 ms late
    np.testing.assert_allclose(late[:-1], 0.0, atol=1e-12)
    periods = np.asarray(result.periods)  # wake to wake, sorted
    assert len(periods) == result.cycles - 1
    np.testing.assert_allclose(periods[[0, -1]], [0.005, 0.045], atol=1e-12)
    np.testing.assert_allclose(periods[1:-1], 0.01, atol=1e-12)


def test_a_cycle_that_overruns_its_period_is_counted() -> None:
    clock = VirtualClock()
    slow = {"at": 0.3}

    def once(t: float) -> BaseException | None:
        if slow["at"] is not None and t >= slow["at"]:
            slow["at"] = None  # type: ignore[assignment]
            clock.advance(0.012)  # this cycle's read takes more than a period
        return None

    result = Streamer(FakeBus(clock, LIMITS, read_fault=once), clock).run(
        move([[0, 0], [0.4, -0.3]])
    )
    assert result.ok
    # it ends 12.5 ms after its deadline: an overrun; the next cycle wakes 2.5 ms late (less
    # than a period: nothing skipped)
    assert (result.overruns, result.missed_deadlines) == (1, 0)
    assert float(np.max(result.lateness)) == pytest.approx(0.0025, abs=1e-12)


# ----------------------------------------------------------------------- start and reads
class FailsFirst(FakeBus):
    """The first ``k`` reads raise ``exc``."""

    def __init__(self, clock: VirtualClock, k: int, exc: BaseException, **kw: object) -> None:
        super().__init__(clock, LIMITS, **kw)  # type: ignore[arg-type]
        self.k, self.exc, self.reads = k, exc, 0

    def read_state(self) -> JointState:
        self.reads += 1
        if self.reads <= self.k:
            raise self.exc
        return super().read_state()


def test_the_first_read_is_tried_five_times() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    timeout = BusTimeout([1], joints=["a"], operation="sync read")
    bus = FailsFirst(clock, 4, timeout)
    assert Streamer(bus, clock).run(traj).ok
    bus = FailsFirst(clock, 5, timeout)
    with pytest.raises(BusTimeout) as info:
        Streamer(bus, clock).run(traj)
    assert info.value is timeout
    assert (bus.reads, bus.writes) == (5, [])
    lost = PortError("/dev/ttyUSB0", "lost")
    bus = FailsFirst(clock, 1, lost)
    with pytest.raises(PortError):
        Streamer(bus, clock).run(traj)
    assert bus.reads == 1  # a lost port is not retried


def test_a_watchdog_tripped_while_idle_is_released_before_the_run() -> None:
    clock = VirtualClock()
    bus = FailsFirst(clock, 2, WatchdogTripped([1, 2]))
    assert Streamer(bus, clock).run(move([[0, 0], [0.3, 0.2]])).ok
    assert bus.held == 2  # once per tripped read


@pytest.mark.parametrize(
    ("exc", "reason", "flag"),
    [
        (PortError("/dev/ttyUSB0", "lost"), StopReason.PORT_LOST, "port_lost"),
        (WatchdogTripped([2]), StopReason.WATCHDOG, "watchdog"),
    ],
)
def test_a_read_that_loses_the_port_or_meets_a_trip_ends_at_once(
    exc: BaseException, reason: StopReason, flag: str
) -> None:
    clock = VirtualClock()

    def fault(t: float) -> BaseException | None:
        return exc if t > 0.3 else None

    bus = FakeBus(clock, LIMITS, read_fault=fault)
    sink = Rows()
    result = Streamer(bus, clock, sinks=[sink]).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is reason
    assert (result.read_failures, result.retries) == (0, 0)  # not a failed read: the end
    assert sink.rows[-1].flags == (flag,)
    assert sink.rows[-1].measured is None
    np.testing.assert_array_equal(sink.rows[-1].command, bus.writes[-1][1])  # it was sent
    assert len(sink.rows) == len(bus.writes) == result.cycles


def test_failed_reads_are_retried_while_a_good_read_still_fits_the_cycle() -> None:
    # a good read costs 0.5 ms, a timeout 4.5 ms; the budget ends 9 ms after the deadline.
    # After one timeout (4.5 ms) a good read still fits: one retry, which times out too
    # (9.0 ms): no third attempt. Every failing cycle: two attempts, one retry.
    clock = VirtualClock()

    def fault(t: float) -> BaseException | None:
        return BusTimeout([1], joints=["a"], operation="sync read") if t > 0.3 else None

    bus = FakeBus(clock, LIMITS, read_fault=fault)
    sink = Rows()
    result = Streamer(bus, clock, sinks=[sink]).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.COMMUNICATION
    failed = sum("read_failed" in r.flags for r in sink.rows)
    assert failed > 3
    assert (result.read_failures, result.retries) == (2 * failed, failed)


def test_reads_failing_at_no_cost_stop_after_eight_attempts_a_cycle() -> None:
    clock = VirtualClock()

    class Instant(FakeBus):
        attempts = 0

        def read_state(self) -> JointState:
            if self.clock.now() < 0.3:
                return super().read_state()
            self.attempts += 1
            raise BusTimeout([1], joints=["a"], operation="sync read")

    bus = Instant(clock, LIMITS, read_cost=0.0)
    sink = Rows()
    result = Streamer(bus, clock, sinks=[sink]).run(move([[0, 0], [0.9, -1.8]]))
    failed = sum("read_failed" in r.flags for r in sink.rows)
    assert bus.attempts == result.read_failures == 8 * failed
    assert result.retries == 7 * failed


def test_a_start_exactly_at_the_tolerance_is_accepted_and_the_worst_joint_named() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    assert Streamer(FakeBus(clock, LIMITS, start=[0.05, 0.0]), clock).run(traj).ok
    with pytest.raises(StartMismatch) as info:
        Streamer(FakeBus(clock, LIMITS, start=[0.02, -0.07]), clock).run(traj)
    assert (info.value.joint, info.value.deviation) == ("b", pytest.approx(0.07))


def test_an_approach_starts_from_the_clipped_position_and_the_motion_follows_it() -> None:
    clock = VirtualClock()
    traj = move([[0.5, 0.0], [0.2, -0.3]])
    bus = FakeBus(clock, LIMITS, start=[1.3, 0.0])  # beyond a's upper limit (1.0)
    sink = Rows()
    result = Streamer(bus, clock, approach=True, sinks=[sink]).run(traj)
    assert result.ok, result.summary()
    approach = move([[1.0, 0.0], [0.5, 0.0]])  # the same plan, made here
    q = np.array([w for _, w in bus.writes])
    assert np.all(q[:, 0] <= 1.0)
    for row in sink.rows:
        assert row.reference is not None
        if row.time <= approach.duration:
            expected = approach.position(row.time)
        else:
            expected = traj.position(min(row.time - approach.duration, traj.duration))
        np.testing.assert_allclose(row.reference, expected, atol=1e-9)
    assert sink.rows[-1].time >= approach.duration + traj.duration - 1e-9


def test_a_streamer_run_twice_starts_afresh() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock)
    there = move([[0, 0], [0.9, -1.8]])
    sent = {"n": 0}

    def first(info: CycleInfo) -> None:
        if info.time >= 0.5 and not sent["n"]:
            sent["n"] = 1
            streamer.replace(there)  # a splice in the first run
            signal.raise_signal(signal.SIGINT)

    result = streamer.run(there, on_cycle=first)
    assert result.reason is StopReason.INTERRUPTED
    assert len(streamer.splices) == 0  # the stop won over the pending replacement
    bus.q = np.array([w for _, w in bus.writes][-1])
    streamer.stop()  # a request between runs is not the next run's
    start = move([bus.q.tolist(), [0.9, -1.8]])
    result = streamer.run(start)
    assert result.ok, result.summary()
    assert (result.signal, result.forced, streamer.splices) == (None, False, [])


def test_a_replacement_moves_the_goal_and_flags_its_row() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock, sinks=[sink := Rows()])
    second = move([[0.5, -1.0], [-0.4, 0.3]])

    def on_cycle(info: CycleInfo) -> None:
        if info.time >= 0.5 and not streamer.splices:
            streamer.replace(second)

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.ok, result.summary()
    assert sum("splice" in r.flags for r in sink.rows) == 1
    np.testing.assert_allclose(result.final_error, 0.0, atol=1e-9)  # against the new goal
    np.testing.assert_allclose(bus.q, [-0.4, 0.3], atol=1e-9)


def test_without_signal_handling_the_handlers_are_left_alone() -> None:
    clock = VirtualClock()
    before = signal.getsignal(signal.SIGINT)
    seen: list[object] = []

    def on_cycle(info: CycleInfo) -> None:
        seen.append(signal.getsignal(signal.SIGINT))

    streamer = Streamer(FakeBus(clock, LIMITS), clock, handle_signals=False)
    streamer.run(move([[0, 0], [0.3, 0.2]]), on_cycle=on_cycle)
    assert seen
    assert all(h is before for h in seen)
    handled: list[object] = []
    streamer = Streamer(FakeBus(clock, LIMITS), clock)
    streamer.run(
        move([[0, 0], [0.3, 0.2]]),
        on_cycle=lambda i: handled.append(signal.getsignal(signal.SIGINT)),
    )
    assert handled
    assert all(h is not before for h in handled)


def test_the_result_carries_the_options_it_was_judged_by() -> None:
    clock = VirtualClock()
    cpu0 = time.process_time()
    result = Streamer(FakeBus(clock, LIMITS), clock, path_tolerance=[0.2, float("nan")]).run(
        move([[0, 0], [0.3, 0.2]])
    )
    np.testing.assert_array_equal(result.path_tolerance, [0.2, np.nan])
    assert 0.0 <= result.cpu_time <= time.process_time() - cpu0


def test_a_hard_interrupt_holds_even_when_hold_fails_and_logs_the_last_goal() -> None:
    clock = InterruptingClock(at=0.5)
    bus = HoldFails(clock, LIMITS)
    sink = Rows()
    streamer = Streamer(bus, clock, handle_signals=False, sinks=[sink])
    with pytest.raises(KeyboardInterrupt):
        streamer.run(move([[0, 0], [0.9, -1.8]]))
    assert bus.held == 1
    last = sink.rows[-1]
    assert (last.flags, last.stop) == (("interrupted",), "interrupted")
    np.testing.assert_array_equal(last.command, bus.writes[-1][1])
    assert last.cycle == len(sink.rows) - 1 == len(bus.writes)
    assert sink.closed == 1
    with pytest.raises(StreamRefused, match="no run in progress"):
        streamer.replace(move([[0, 0], [0.1, 0.1]]))  # the run is over


def test_replace_checks_the_new_motion_first() -> None:
    clock = VirtualClock()
    streamer = Streamer(FakeBus(clock, LIMITS), clock)
    fast = CubicHermite([0.0, 0.2], [[0.0, 0.0], [0.9, 0.0]], np.zeros((2, 2)), joint_names=NAMES)
    errors: list[StreamRefused] = []
    seen_stopping: list[bool] = []

    def on_cycle(info: CycleInfo) -> None:
        seen_stopping.append(info.stopping)
        if info.time >= 0.3 and not errors:
            with pytest.raises(StreamRefused) as exc:
                streamer.replace(fast)
            errors.append(exc.value)
            streamer.stop()

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.reason is StopReason.STOP_REQUESTED
    assert errors[0].report is not None
    assert not errors[0].report.ok
    assert streamer.splices == []
    k = seen_stopping.index(True)  # the stop shows in the callbacks from its first cycle on
    assert all(seen_stopping[k:])
    assert not any(seen_stopping[:k])


@pytest.mark.parametrize(("timeout", "retried"), [(0.0075, True), (0.0079, False)])
def test_a_retry_is_made_only_when_a_good_read_still_fits(timeout: float, retried: bool) -> None:
    # a good read costs 0.5 ms; the budget ends 9 ms after the deadline. One read of the
    # cycle at 0.3 s times out after `timeout` (+0.5 ms): 1 ms or 0.6 ms are left. A good
    # read plus its 50 % margin (0.75 ms) fits the first, not the second.
    clock = VirtualClock()
    state = {"left": 1}

    def once(t: float) -> BaseException | None:
        if t > 0.3 and state["left"]:
            state["left"] = 0
            clock.advance(timeout - 0.004)  # FakeBus adds 4 ms to a failed read
            return BusTimeout([1], joints=["a"], operation="sync read")
        return None

    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS, read_fault=once), clock, sinks=[sink]).run(
        move([[0, 0], [0.4, -0.3]])
    )
    assert result.ok, result.summary()
    assert (result.read_failures, result.retries) == (1, int(retried))
    assert sum("read_failed" in r.flags for r in sink.rows) == int(not retried)


def test_a_watchdog_trip_on_every_first_read_is_raised_after_five() -> None:
    clock = VirtualClock()
    trip = WatchdogTripped([1, 2])
    bus = FailsFirst(clock, 5, trip)
    with pytest.raises(WatchdogTripped) as info:
        Streamer(bus, clock).run(move([[0, 0], [0.3, 0.2]]))
    assert info.value is trip
    assert (bus.reads, bus.held, bus.writes) == (5, 5, [])


def test_a_replacement_in_the_last_cycle_leaves_no_message_and_then_refuses() -> None:
    first = move([[0.0, 0.0], [0.9, -1.8]])
    second = move([[0.9, -1.8], [0.2, 0.1]])

    def play(on_cycle: Callable[[CycleInfo], None] | None) -> tuple[Streamer, StreamResult]:
        clock = VirtualClock()
        streamer = Streamer(FakeBus(clock, LIMITS), clock, progress=False)
        return streamer, streamer.run(first, on_cycle=on_cycle)

    _, plain = play(None)  # virtual time: the same run again ends at the same cycle
    last = plain.cycles - 1
    holder: dict[str, Streamer] = {}
    refused: list[str] = []

    def in_last(info: CycleInfo) -> None:
        if info.index == last and not holder["s"].splices:
            try:
                holder["s"].replace(second)
            except StreamRefused as exc:
                refused.append(str(exc))

    clock = VirtualClock()
    holder["s"] = streamer = Streamer(FakeBus(clock, LIMITS), clock, progress=False)
    result = streamer.run(first, on_cycle=in_last)
    # the run had ended with that cycle: its callback can no longer replace
    assert (result.cycles, result.reason, streamer.splices) == (plain.cycles, plain.reason, [])
    assert refused == [
        "replace(): no run in progress (it has ended or not started); pass the trajectory "
        "to run() instead"
    ]

    def late(t: float) -> BaseException | None:
        # another thread replaces while the cycle that reaches the goal is reading back
        if t >= first.duration and not holder["s"].splices and "sent" not in holder:
            holder["sent"] = holder["s"]
            holder["s"].replace(second)
        return None

    clock = VirtualClock()
    holder.pop("sent", None)
    holder["s"] = streamer = Streamer(FakeBus(clock, LIMITS, read_fault=late), clock)
    result = streamer.run(first)
    assert result.ok
    assert len(streamer.splices) == 1
    assert result.message == ""  # the goal reached before the splice leaves no trace


class FailsOnLastRow(Rows):
    """A sink whose disk fills up exactly at the run's last row."""

    def write(self, row: LogRow) -> None:
        if row.stop:
            raise LogWriteFailed(Path("/mnt/usb/run.csv"), OSError(28, "No space left"))
        super().write(row)


def test_a_log_that_fails_on_the_last_row_is_the_reason_the_run_ended() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[FailsOnLastRow()]).run(traj)
    assert result.reason is StopReason.LOG_FAILED
    assert result.message == "cannot write the run log /mnt/usb/run.csv: No space left"
    streamer = Streamer(FakeBus(clock, LIMITS), clock, sinks=[FailsOnLastRow()])

    def stop(info: CycleInfo) -> None:
        if info.time >= 0.2:
            streamer.stop()

    result = streamer.run(traj, on_cycle=stop)  # a controlled stop whose last row is lost
    assert result.reason is StopReason.LOG_FAILED


def test_a_trace_only_when_recorded_and_the_log_path_given(tmp_path: Path) -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    result = Streamer(FakeBus(clock, LIMITS), clock).run(traj)
    assert (result.trace, result.log_path) == (None, None)
    log = tmp_path / "run.csv"
    result = Streamer(FakeBus(clock, LIMITS), clock, record=True, log=log).run(traj)
    assert result.trace is not None
    assert len(result.trace.time) == result.cycles
    assert result.log_path == log


def test_the_progress_bar_shows_the_spliced_total(capsys: pytest.CaptureFixture[str]) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock, progress=True, sinks=[sink := Rows()])
    first = move([[0, 0], [0.9, -1.8]])  # about 2 s
    short = move([[0.05, -0.1], [0.1, -0.15]])  # a fraction of a second

    def on_cycle(info: CycleInfo) -> None:
        if info.time >= 0.2 and not streamer.splices:
            streamer.replace(short)

    result = streamer.run(first, on_cycle=on_cycle)
    assert result.ok, result.summary()
    last = capsys.readouterr().err.rstrip("\n").rsplit("\r", 1)[-1]
    total = float(last.split("/", 1)[1].split(" s", 1)[0])
    end = sink.rows[-1].time  # the first cycle at or after the timeline's end
    assert end < 1.0 < first.duration
    assert end - 0.06 <= total <= end + 0.05


def test_writes_failing_for_the_failure_window_stop_the_run_naming_the_error() -> None:
    # the writes recover after 0.15 s, within the stop (test_streamer_logic covers writes
    # that never recover)
    clock = VirtualClock()

    def fault(t: float) -> BaseException | None:
        return BusError("sync write failed: no echo") if 0.3 < t < 0.45 else None

    bus = FakeBus(clock, LIMITS, write_fault=fault)
    result = Streamer(bus, clock).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.COMMUNICATION
    assert result.message.endswith(": sync write failed: no echo")


def test_a_new_streamer_has_applied_no_splice() -> None:
    clock = VirtualClock()
    assert Streamer(FakeBus(clock, LIMITS), clock).splices == []


class StallsTwice(VirtualClock):
    """The host stalls 35 ms in the sleep that reaches 0.3 s and 25 ms in the one at 0.6 s."""

    def __init__(self) -> None:
        super().__init__()
        self.stalls = [(0.3, 0.035), (0.6, 0.025)]

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        if self.stalls and self.now() >= self.stalls[0][0]:
            self.advance(self.stalls.pop(0)[1])


def test_skipped_periods_add_up_over_stalls() -> None:
    clock = StallsTwice()
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[sink]).run(move([[0, 0], [0.5, -0.6]]))
    assert result.ok
    assert result.missed_deadlines == 3 + 2
    times = np.array([r.time for r in sink.rows])
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)  # the timeline waited both times


def test_the_progress_bar_shows_the_total_after_a_rejoin(
    capsys: pytest.CaptureFixture[str],
) -> None:
    clock = StallingClock(at=0.5, stall=0.3)  # the servos rest: the run rejoins from rest
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, progress=True, sinks=[sink]).run(
        move([[0, 0], [0.9, -1.8]])
    )
    assert result.ok, result.summary()
    assert sum("rejoin" in r.flags for r in sink.rows) == 1
    last = capsys.readouterr().err.rstrip("\n").rsplit("\r", 1)[-1]
    total = float(last.split("/", 1)[1].split(" s", 1)[0])
    end = sink.rows[-1].time  # the first cycle at or after the (longer) timeline's end
    assert end - 0.06 <= total <= end + 0.05


def test_an_approach_from_below_the_lower_limit_starts_on_the_limit() -> None:
    clock = VirtualClock()
    traj = move([[-0.5, 0.0], [-0.2, -0.3]])
    bus = FakeBus(clock, LIMITS, start=[-1.4, 0.0])  # below a's lower limit (-1.0)
    result = Streamer(bus, clock, approach=True).run(traj)
    assert result.ok, result.summary()
    q = np.array([w for _, w in bus.writes])
    assert np.all(q[:, 0] >= -1.0)


def test_a_callback_failing_in_the_last_cycle_of_a_stop_is_the_reason() -> None:
    traj = move([[0, 0], [0.9, -1.8]])

    def play(fail_at: int | None) -> StreamResult:
        clock = VirtualClock()
        streamer = Streamer(FakeBus(clock, LIMITS), clock)

        def on_cycle(info: CycleInfo) -> None:
            if info.time >= 0.3:
                streamer.stop()
            if info.index == fail_at:
                raise RuntimeError("plot window closed")

        return streamer.run(traj, on_cycle=on_cycle)

    plain = play(None)  # virtual time: the same run ends at the same cycle again
    assert plain.reason is StopReason.STOP_REQUESTED
    result = play(plain.cycles - 1)
    assert result.cycles == plain.cycles
    assert result.reason is StopReason.CALLBACK_FAILED
    assert result.message == "the on_cycle callback raised RuntimeError: plot window closed"


def test_a_stall_that_no_move_from_rest_can_rejoin_is_a_stalled_stop_naming_the_lateness() -> None:
    # streamed without the precheck, joint a's goal 1.2 rad lies beyond its limit (1.0): the
    # commands follow it at the velocity limit (1 rad/s). The host stalls 0.3 s at 0.5 s; the
    # servos rest at the last goal, and every splice from rest ends beyond the limit, so the
    # run stops, in control, saying how late the loop woke (the 0.3 s stall)
    clock = StallingClock(at=0.5, stall=0.3)
    bus = FakeBus(clock, LIMITS)
    traj = CubicHermite(
        [0.0, 0.4, 10.0], [[0.0, 0.0], [1.2, 0.0], [1.2, 0.0]], np.zeros((3, 2)), joint_names=NAMES
    )
    result = Streamer(bus, clock, precheck=False).run(traj)
    assert result.reason is StopReason.STALLED
    assert result.message.startswith(
        "the loop woke 0.300 s late and no move from rest rejoins the trajectory within the "
        "limits ("
    )
    assert "1.2 is outside its position limits [-1.0, 1.0]" in result.message
    before = [w for t, w in bus.writes if t < 0.5]
    after = [w for t, w in bus.writes if t > 0.5]
    assert 0.0 < before[-1][0] < 1.0  # on its way, within the limit
    assert after  # the stop is commanded...
    for w in after:  # ...and holds the goal the servos rest at
        np.testing.assert_array_equal(w, before[-1])
