"""The streamer's rules, pinned where mutation testing found them loose (tools/mutation.py,
module ``streamer_core``).

Virtual time and the in-test bus of ``tests/drivers/_fake_bus.py``; the oracles are the bus's own
record of every write, counts of cycles and log rows, stall and lateness figures worked out
from the clock, and the exact stop messages the docs promise, never the streamer's own
evaluation. The option checks of ``drivers.stream_checks`` are in
``test_streamer_checks_mutants.py``.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest

from drivers import CycleInfo, StopReason, Streamer, StreamRefused, StreamResult
from drivers.clock import MonotonicClock, PacedClock
from drivers.errors import BusError, PortError, WatchdogTripped
from drivers.streamer import _source
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, NAMES, FakeBus, InterruptingClock, Rows, move, read_log
from tests.drivers.test_streamer_shutdown import StallingClock
from trajectory import CubicHermite, JointLimits
from trajectory.errors import InvalidInput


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


def test_writes_failing_for_the_failure_window_stop_the_run_naming_the_error() -> None:
    # the writes recover after 0.04 s, within the stop and before the servos come to rest
    # (test_streamer_logic covers writes that never recover; test_streamer_shutdown, an
    # outage the servos rest through)
    clock = VirtualClock()

    def fault(t: float) -> BaseException | None:
        return BusError("sync write failed: no echo") if 0.3 < t < 0.34 else None

    bus = FakeBus(clock, LIMITS, write_fault=fault)
    result = Streamer(bus, clock, failure_window=0.02).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.COMMUNICATION
    assert result.message.endswith(": sync write failed: no echo")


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
