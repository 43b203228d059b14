"""A run's :class:`StreamResult` statistics (``Run.result``), pinned where the complete
mutation run found them loose (tools/mutation.py, module ``streamer_run``).

Oracles: the rows the run handed its sink (reference and measured per cycle), the
trajectory evaluated by hand, numpy's percentile of period errors computed from the
clock's own lateness schedule, the bus's reported holding flags; virtual clocks.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers import JointState, Streamer
from drivers.errors import PortError
from sim import VirtualClock
from tests.drivers.test_streamer_logic import LIMITS, NAMES, FakeBus, move
from tests.drivers.test_streamer_mutants import Rows
from trajectory import CubicHermite

#: Lateness of each wake-up, s: seeded uniform in [0, 5 ms) (no two equal), once 9 ms;
#: always less than a period, so nothing is skipped.
LATE = np.random.default_rng(7).uniform(0.0, 0.005, 1000)
LATE[5] = 0.009


def late(k: int) -> float:
    """Lateness of the ``k``-th wake-up, s."""
    return float(LATE[k])


class JitterClock(VirtualClock):
    """A virtual clock whose ``k``-th wake-up is ``late(k)`` s after its deadline."""

    def __init__(self) -> None:
        super().__init__()
        self.k = 0

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        self.advance(late(self.k))
        self.k += 1


def test_the_period_percentiles_are_numpys_of_the_wake_to_wake_errors() -> None:
    clock = JitterClock()
    result = Streamer(FakeBus(clock, LIMITS), clock).run(move([[0, 0], [0.3, -0.3]]))
    assert result.ok, result.summary()
    lateness = np.array([late(k) for k in range(result.cycles)])
    errors = np.abs(np.diff(lateness))  # wake-to-wake minus the period: the change of lateness
    assert result.periods.size == result.cycles - 1
    assert result.period_p50 == pytest.approx(np.percentile(errors, 50), abs=1e-12)
    assert result.period_p99 == pytest.approx(np.percentile(errors, 99), abs=1e-12)
    assert result.period_max == pytest.approx(errors.max(), abs=1e-12)
    # the schedule tells the neighbouring percentiles apart
    assert abs(np.percentile(errors, 51) - np.percentile(errors, 50)) > 1e-6
    assert abs(np.percentile(errors, 100) - np.percentile(errors, 99)) > 1e-6


def test_the_tracking_statistics_are_those_of_the_logged_rows() -> None:
    clock = VirtualClock()
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[sink]).run(move([[0, 0], [0.8, -1.5]]))
    assert result.ok, result.summary()
    err = []
    for r in sink.rows:
        assert r.reference is not None
        assert r.measured is not None
        assert "stopping" not in r.flags
        err.append(r.reference - r.measured)
    assert len(err) == result.cycles
    np.testing.assert_allclose(
        result.rms_error, np.sqrt(np.mean(np.square(err), axis=0)), rtol=1e-9
    )
    np.testing.assert_allclose(result.max_error, np.abs(err).max(axis=0), rtol=1e-12)
    assert np.all(result.rms_error > 0)


def test_the_rms_of_a_run_with_one_reading_is_that_reading() -> None:
    # a line at 0.25 rad/s: the first goal is the reference a period ahead, the servos
    # reach it before the read, so the one error is 0.25 x 0.01 = 0.0025 rad; the second
    # write loses the port
    clock = VirtualClock()
    writes = {"n": 0}

    def fault(t: float) -> BaseException | None:
        writes["n"] += 1
        return PortError("/dev/ttyUSB0", "lost") if writes["n"] == 2 else None

    line = CubicHermite(
        [0.0, 2.0], [[0.0, 0.0], [0.5, 0.5]], np.full((2, 2), 0.25), joint_names=NAMES
    )
    result = Streamer(FakeBus(clock, LIMITS, write_fault=fault), clock).run(line)
    assert result.cycles == 2
    np.testing.assert_allclose(result.rms_error, [0.0025, 0.0025], rtol=1e-9)
    np.testing.assert_allclose(result.max_error, [0.0025, 0.0025], rtol=1e-9)


class HoldingBus(FakeBus):
    """Servos that report joint b holding an object (at its current cap)."""

    def read_state(self) -> JointState:
        s = super().read_state()
        return JointState(
            s.time, s.position, s.velocity, s.current, s.hardware_error, holding=(False, True)
        )


def test_the_result_names_the_joints_holding_at_the_last_read() -> None:
    clock = VirtualClock()
    result = Streamer(HoldingBus(clock, LIMITS), clock).run(move([[0, 0], [0.3, -0.3]]))
    assert result.holding == (False, True)
    clock = VirtualClock()
    assert Streamer(FakeBus(clock, LIMITS), clock).run(move([[0, 0], [0.3, -0.3]])).holding == ()
