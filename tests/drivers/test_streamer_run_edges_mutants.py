"""A run's rejoin, period statistics, path margin, timeline views and failure window
(``drivers._run``), pinned where the complete mutation run found them loose
(tools/mutation.py, module ``streamer_run``).

Oracles: trajectory values worked out by hand (a cubic from rest, its one-period steps
against one acceleration-limited step), the bus's record of every write, messages with the
failing times computed by hand on dyadic virtual time (exact), virtual clocks throughout.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers import StopReason, Streamer
from drivers._run import TimelineMotion
from drivers.errors import BusError, PortError
from sim import VirtualClock
from tests.drivers.test_streamer_logic import LIMITS, NAMES, FakeBus, move
from tests.drivers.test_streamer_mutants import Rows
from tests.drivers.test_streamer_run_mutants import _timeline
from tests.drivers.test_streamer_shutdown import StallingClock, assert_acceleration_limited
from trajectory import CubicHermite


def _hold_then_move() -> CubicHermite:
    # both joints hold 0 on [0, 1] s, then move from rest to 0.5 rad on [1, 2] s:
    # p(1 + s) = 0.5 (3 s² - 2 s³), acceleration 3 rad/s² at s = 0 (within 4 and 8)
    return CubicHermite(
        [0.0, 1.0, 2.0], [[0.0, 0.0], [0.0, 0.0], [0.5, 0.5]], np.zeros((3, 2)), joint_names=NAMES
    )


@pytest.mark.parametrize("lookahead", [0.0, 0.01])
def test_a_stall_as_the_trajectory_leaves_a_hold_rejoins_from_rest(lookahead: float) -> None:
    # The host stalls 0.1 s before the cycle at t = 1.01 s - lookahead. The servos rest at
    # the last goal, meant for 1.01 s: p(0.01) = 0.5 (3 (0.01)² - 2 (0.01)³) = 1.49e-4 rad.
    # That cycle's goal is meant for 1.02 s: p(0.02) = 5.92e-4 rad, 4.43e-4 from rest, more
    # than one acceleration-limited step (4 rad/s² x (0.01 s)² = 4e-4 rad; the target a
    # period earlier, 0, is within one). So the run splices from rest (a "rejoin") at
    # t + lookahead, and every goal after the stall asks at most a x period more velocity
    # than the one before.
    clock = StallingClock(at=1.005 - lookahead, stall=0.1)
    bus = FakeBus(clock, LIMITS)
    sink = Rows()
    result = Streamer(bus, clock, sinks=[sink], lookahead=lookahead).run(_hold_then_move())
    assert result.ok, result.summary()
    assert result.missed_deadlines >= 1
    rejoins = [r for r in sink.rows if "rejoin" in r.flags]
    assert len(rejoins) == 1
    assert abs(rejoins[0].time - (1.01 - lookahead)) < 1e-9

    def p(s: float) -> float:
        return 0.5 * (3 * s**2 - 2 * s**3)

    a_step = 4.0 * 0.01**2
    assert p(0.02) - p(0.01) > a_step >= p(0.01) - p(0.0)  # the hand values
    i = next(k for k, (t, _) in enumerate(bus.writes) if t > 1.05)
    np.testing.assert_allclose(bus.writes[i - 1][1], [p(0.01)] * 2, atol=1e-12)
    step = bus.writes[i][1] - bus.writes[i - 1][1]
    assert np.all(step > 0)  # it does move on
    assert np.all(step <= np.asarray(LIMITS.acceleration) * 0.01**2 * (1 + 1e-6))
    assert_acceleration_limited(bus)


def test_a_run_of_one_cycle_has_period_statistics_of_zero() -> None:
    # the first goal write loses the port: the run ends in its first cycle, with no
    # wake-to-wake period measured; the statistics of no period are 0, not NaN
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS, write_fault=lambda t: PortError("/dev/ttyUSB0", "lost"))
    result = Streamer(bus, clock).run(move([[0, 0], [0.5, -0.5]]))
    assert result.cycles == 1
    assert result.periods.size == 0
    assert (result.period_p50, result.period_p99, result.period_max) == (0.0, 0.0, 0.0)


def test_a_run_of_two_cycles_reports_its_one_period() -> None:
    # a virtual clock 0.003 s late once: the one wake-to-wake period is 0.013 s, 3 ms off
    clock = StallingClock(at=0.005, stall=0.003)  # 3 ms, less than a period
    calls = {"n": 0}

    def fault(t: float) -> BaseException | None:
        calls["n"] += 1
        return PortError("/dev/ttyUSB0", "lost") if calls["n"] == 2 else None

    bus = FakeBus(clock, LIMITS, write_fault=fault)
    result = Streamer(bus, clock).run(move([[0, 0], [0.5, -0.5]]))
    assert result.cycles == 2
    assert result.periods.size == 1
    for value in (result.period_p50, result.period_p99, result.period_max):
        assert value == pytest.approx(0.003, abs=1e-12)


def test_a_joint_without_a_path_tolerance_has_a_nan_margin() -> None:
    # joint b has no path tolerance (NaN): its margin is NaN (a float), joint a's is its
    # tolerance less its largest tracking error
    clock = VirtualClock()
    result = Streamer(FakeBus(clock, LIMITS), clock, path_tolerance=[0.5, np.nan]).run(
        move([[0, 0], [0.5, -0.5]])
    )
    assert result.ok, result.summary()
    margin = result.path_margin
    assert margin is not None
    assert margin.dtype == np.float64
    assert np.isnan(margin[1])
    assert margin[0] == pytest.approx(0.5 - result.max_error[0], abs=1e-12)
    assert 0.0 < margin[0] < 0.5


def test_a_splice_at_a_knot_drops_the_piece_that_begins_there() -> None:
    # nothing of piece 1 (it begins at 1.0) is before the cut at 1.0: only piece 0 is left
    timeline = _timeline()
    timeline.splice(1.0)
    assert [(p.begin, p.end) for p in timeline.pieces] == [(0.0, 1.0)]


def test_a_view_beginning_after_the_timeline_holds_its_end_state() -> None:
    # a rejoin of a run past its timeline's end: the view starts after the last piece
    # ends, and plays the last piece's end state (8, at rest), not another piece's
    view = TimelineMotion(_timeline(), 5.0, NAMES)
    assert (view.start_time, view.end_time, view.duration) == (5.0, 5.0, 0.0)
    np.testing.assert_allclose(view.position(6.0), [8.0, 8.0])
    np.testing.assert_allclose(view.velocity(5.0), [0.0, 0.0])


def test_a_timeline_view_is_a_motion_of_its_joints() -> None:
    # p(s) = 3s² - 2s³ (0 -> 1 on [0, 1]): p(0.5) = 0.5, v = 6s - 6s² = 1.5, a = 6 - 12s = 0
    view = TimelineMotion(_timeline(), 0.0, NAMES)
    assert view.joint_names == NAMES
    assert view.n_joints == 2
    np.testing.assert_allclose(view.evaluate(0.5), [0.5, 0.5])  # order 0 by default
    p, v, a = view.state(0.5)
    np.testing.assert_allclose(p, [0.5, 0.5])
    np.testing.assert_allclose(v, [1.5, 1.5])
    np.testing.assert_allclose(a, [0.0, 0.0], atol=1e-12)
    assert view.sampler() is view


def test_a_stall_during_a_controlled_stop_ends_the_stop_at_rest() -> None:
    # a stop requested at 0.3 s of a fast move; the host stalls 0.3 s at 0.35 s, in the
    # braking: the servos rest at the last goal, the stop is complete. The bus's record:
    # every goal after the stall is the last one before it, not a new target
    clock = StallingClock(at=0.35, stall=0.3)
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock)

    def on_cycle(info: object) -> None:
        if clock.now() >= 0.3:
            streamer.stop()

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.reason is StopReason.STOP_REQUESTED
    before = [w for t, w in bus.writes if t < 0.36]
    after = [w for t, w in bus.writes if t > 0.6]
    assert after
    assert np.any(before[-1] != before[-2])  # it was still braking when the host stalled
    for w in after:
        np.testing.assert_array_equal(w, before[-1])


def _failing_from(k: int):  # type: ignore[no-untyped-def]
    """A write fault: every goal write from the ``k``-th on fails."""
    n = {"writes": 0}

    def fault(t: float) -> BaseException | None:
        n["writes"] += 1
        return BusError("sync write failed") if n["writes"] >= k else None

    return fault


def test_writes_failing_for_exactly_the_window_stop_and_one_period_more_end() -> None:
    # Dyadic times (64 Hz, a read costs 1/1024 s): every time is exact, so "failing for the
    # window" is met with equality. The trajectory holds (the braking lasts 0 s). The 9th
    # write is the last to reach the bus; 4 periods later (0.0625 s = the window) the stop
    # begins, one period after that (window + braking + period) the run ends unreachable.
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS, write_fault=_failing_from(10), read_cost=1 / 1024)
    hold = CubicHermite([0.0, 2.0], np.zeros((2, 2)), np.zeros((2, 2)), joint_names=NAMES)
    result = Streamer(bus, clock, rate=64, failure_window=4 / 64).run(hold)
    assert result.reason is StopReason.COMMUNICATION
    assert result.message == (
        "goal writes failing for 0.062 s: sync write failed; goal writes failing for "
        "0.078 s: sync write failed: the servos hold the last goal written"
    )
    assert len(bus.writes) == 9
    assert result.cycles == 9 + 5  # 9 written, 5 failing (1/64 .. 5/64 s after the 9th)


def test_writes_failing_while_moving_end_once_the_servos_rest_at_the_last_goal() -> None:
    # A line at 0.25 rad/s (both joints) at 100 Hz: the braking from 0.25 rad/s at 4 rad/s²
    # (joint a) would last 0.0625 s. The 9th write (cycle 8, t = 0.08) is the last; the stop
    # begins at the first cycle failing for 0.055 s or more (0.06 s). The servos reached
    # that goal at 0.09 and rest there: SERVOS_AT_REST_AFTER (0.05 s) later, at 0.14 (failing
    # 0.06 s), the braking is complete at once, and the run ends at the next cycle still
    # failing for the window plus that (empty) braking plus a period: 0.07 s (16 cycles).
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS, write_fault=_failing_from(10))
    line = CubicHermite(
        [0.0, 2.0], [[0.0, 0.0], [0.5, 0.5]], np.full((2, 2), 0.25), joint_names=NAMES
    )
    result = Streamer(bus, clock, failure_window=0.055).run(line)
    assert result.reason is StopReason.COMMUNICATION
    assert result.message == (
        "goal writes failing for 0.060 s: sync write failed; goal writes failing for "
        "0.070 s: sync write failed: the servos hold the last goal written"
    )
    assert result.cycles == 16
