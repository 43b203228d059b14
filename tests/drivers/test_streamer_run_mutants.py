"""A run's timeline and its rejoin after a stall (``drivers._run``), pinned where mutation
testing found them loose (tools/mutation.py, module ``streamer_run``).

Oracles: the motions a timeline is made of, evaluated at local times worked out by hand
(``t - shift``, clamped to the piece); the bus's record of every write; virtual time.
"""

from __future__ import annotations

import numpy as np

from drivers import Streamer
from drivers._run import Timeline, TimelineMotion
from tests.drivers.test_streamer_logic import LIMITS, NAMES, FakeBus
from tests.drivers.test_streamer_mutants import Rows
from tests.drivers.test_streamer_shutdown import StallingClock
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
