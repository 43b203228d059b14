"""Mutants of the streamer's start and read-back rules (tools/mutation.py, ``streamer_core``):
the first read, retries within the cycle budget, watchdog trips, the approach to the start.
Setting and oracles as in ``test_streamer_mutants.py``.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest

from drivers import CycleInfo, StopReason, Streamer
from drivers.bus import JointState
from drivers.errors import BusTimeout, PortError, StartMismatch, WatchdogTripped
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, FakeBus, Rows, move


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


def test_an_approach_from_below_the_lower_limit_starts_on_the_limit() -> None:
    clock = VirtualClock()
    traj = move([[-0.5, 0.0], [-0.2, -0.3]])
    bus = FakeBus(clock, LIMITS, start=[-1.4, 0.0])  # below a's lower limit (-1.0)
    result = Streamer(bus, clock, approach=True).run(traj)
    assert result.ok, result.summary()
    q = np.array([w for _, w in bus.writes])
    assert np.all(q[:, 0] >= -1.0)
