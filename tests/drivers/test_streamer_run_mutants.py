"""A run's timeline and its rejoin after a stall (``drivers._run``), pinned where mutation
testing found them loose (tools/mutation.py, module ``streamer_run``).

Oracles: the motions a timeline is made of, evaluated at local times worked out by hand
(``t - shift``, clamped to the piece); the bus's record of every write; virtual time.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers import StopReason, Streamer
from drivers._run import Timeline, TimelineMotion
from drivers.errors import PortError
from sim import VirtualClock
from tests.drivers.test_streamer_logic import LIMITS, NAMES, FakeBus, move
from tests.drivers.test_streamer_mutants import Rows
from tests.drivers.test_streamer_shutdown import StallingClock, assert_acceleration_limited
from trajectory import CubicHermite
from trajectory.blends import Segment


def _line(p0: float, p1: float, duration: float) -> CubicHermite:
    """A move from ``p0`` to ``p1`` (both joints) on ``[0, duration]``, at rest at both ends."""
    return CubicHermite([0.0, duration], [[p0, p0], [p1, p1]], np.zeros((2, 2)), joint_names=NAMES)


def _timeline() -> Timeline:
    # piece 0: 0 -> 1 on [0, 1]; piece 1: 5 -> 6 on [1, 2] (a jump at 1); piece 2: 7 -> 8
    # on [2, 3], its local time t - 2
    timeline = Timeline()
    timeline.append(_line(0.0, 1.0, 1.0), 0.0)
    timeline.extend([Segment(_line(5.0, 6.0, 1.0), 1.0, 2.0, 1.0)])
    timeline.extend([Segment(_line(7.0, 8.0, 1.0), 2.0, 3.0, 2.0)])
    return timeline


def test_segments_extend_the_timeline_and_each_plays_at_its_local_time() -> None:
    timeline = _timeline()
    assert len(timeline.pieces) == 3
    assert timeline.end == 3.0
    view = TimelineMotion(timeline, 0.0, NAMES)
    # p(s) = p0 + (p1 - p0)(3s² - 2s³): at s = 0.5 halfway
    np.testing.assert_allclose(view.position(0.5), [0.5, 0.5])
    np.testing.assert_allclose(view.position(1.5), [5.5, 5.5])
    np.testing.assert_allclose(view.position(2.5), [7.5, 7.5])


def test_at_a_knot_the_earlier_piece_plays_and_past_the_end_the_last() -> None:
    view = TimelineMotion(_timeline(), 0.0, NAMES)
    np.testing.assert_allclose(view.position(1.0), [1.0, 1.0])  # piece 0's end, not 5
    np.testing.assert_allclose(view.position(2.0), [6.0, 6.0])
    np.testing.assert_allclose(view.position(9.0), [8.0, 8.0])  # clamped: the last piece's end


def test_a_timeline_view_evaluates_scalars_and_arrays() -> None:
    view = TimelineMotion(_timeline(), 0.0, NAMES)
    assert view.position(0.5).shape == (2,)
    many = view.position(np.array([0.5, 1.5, 2.5]))
    assert many.shape == (3, 2)
    np.testing.assert_allclose(many[:, 0], [0.5, 5.5, 7.5])


def test_a_splice_before_every_piece_keeps_the_first_cut_to_nothing() -> None:
    timeline = _timeline()
    timeline.splice(0.0)
    assert len(timeline.pieces) == 1
    assert timeline.end == 0.0
    timeline = _timeline()
    timeline.splice(1.5)  # pieces 0 and 1 begin before 1.5; piece 1 is cut there
    assert [p.end for p in timeline.pieces] == [1.0, 1.5]


def test_a_stall_while_holding_still_needs_no_rejoin() -> None:
    # the trajectory holds 0.1 rad from 1 s to 3 s; a 0.1 s stall at 1.5 s: the servos
    # rest where the commands are, so the run goes on without a rejoin
    clock = StallingClock(at=1.5, stall=0.1)
    traj = CubicHermite(
        [0.0, 1.0, 3.0], [[0.0, 0.0], [0.1, 0.1], [0.1, 0.1]], np.zeros((3, 2)), joint_names=NAMES
    )
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[sink]).run(traj)
    assert result.ok, result.summary()
    assert result.missed_deadlines >= 1
    assert not any("rejoin" in r.flags for r in sink.rows)


def test_a_stall_during_a_controlled_stop_ends_the_stop_at_rest() -> None:
    # a stop requested at 0.3 s of a fast move; the host stalls 0.3 s at 0.35 s, in the
    # braking: the servos rest at the last goal, the stop is complete, nothing moves after
    clock = StallingClock(at=0.35, stall=0.3)
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock)

    def on_cycle(info: object) -> None:
        if clock.now() >= 0.3:
            streamer.stop()

    traj = move([[0, 0], [0.9, -1.8]])
    result = streamer.run(traj, on_cycle=on_cycle)
    assert result.reason is StopReason.STOP_REQUESTED
    after = [w for t, w in bus.writes if t > 0.6]
    assert after
    for w in after:
        np.testing.assert_array_equal(w, after[0])


def _hold_then_move() -> CubicHermite:
    # both joints hold 0 on [0, 1] s, then move from rest to 0.5 rad on [1, 2] s:
    # p(1 + s) = 0.5 (3 s² - 2 s³), acceleration 3 rad/s² at s = 0 (within 4 and 8)
    return CubicHermite(
        [0.0, 1.0, 2.0], [[0.0, 0.0], [0.0, 0.0], [0.5, 0.5]], np.zeros((3, 2)), joint_names=NAMES
    )


def test_a_stall_as_the_trajectory_leaves_a_hold_rejoins_from_rest() -> None:
    # The host stalls 0.1 s before the cycle at t = 1.01 s. The servos rest at the last goal,
    # meant for 1.01 s: p(0.01) = 0.5 (3 (0.01)² - 2 (0.01)³) = 1.49e-4 rad. That cycle's goal
    # is meant for 1.02 s: p(0.02) = 5.92e-4 rad, 4.43e-4 from rest, more than one
    # acceleration-limited step (4 rad/s² x (0.01 s)² = 4e-4 rad; the target a period
    # earlier, 0, is within one). So the run splices from rest (a "rejoin"), and every goal
    # after the stall asks at most a x period more velocity than the one before.
    clock = StallingClock(at=1.005, stall=0.1)
    bus = FakeBus(clock, LIMITS)
    sink = Rows()
    result = Streamer(bus, clock, sinks=[sink]).run(_hold_then_move())
    assert result.ok, result.summary()
    assert result.missed_deadlines >= 1
    rejoins = [r for r in sink.rows if "rejoin" in r.flags]
    assert len(rejoins) == 1
    assert abs(rejoins[0].time - 1.01) < 1e-9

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
