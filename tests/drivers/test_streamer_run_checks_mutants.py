"""A run's per-cycle checks (``Run.observe``, ``_path_tolerance``, ``_faults``), pinned where
the complete mutation run found them loose (tools/mutation.py, module ``streamer_run``).

Oracles: tracking errors and times made exact by construction (a hold at 0 read back a
fixed 0.25 rad off; dyadic virtual time, so t equals the trajectory's end exactly), the
read-failure time from the fault's own schedule, fault texts written out by hand from the
family's bit names; virtual clocks.
"""

from __future__ import annotations

import re

import numpy as np

from drivers import JointState, StopReason, Streamer
from drivers.errors import BusTimeout
from sim import VirtualClock
from tests.drivers.test_streamer_logic import LIMITS, NAMES, FakeBus, move
from trajectory import CubicHermite


def _hold(duration: float) -> CubicHermite:
    return CubicHermite([0.0, duration], np.zeros((2, 2)), np.zeros((2, 2)), joint_names=NAMES)


class Offset(FakeBus):
    """Servos read back ``lag`` rad below their goal on joint b once ``now >= after``; joint
    b reports ``holding`` (an object held at its current cap) when asked."""

    def __init__(self, *args: object, lag: float, after: float = 0.0, holding: bool = False,
                 **kw: object) -> None:  # fmt: skip
        super().__init__(*args, **kw)  # type: ignore[arg-type]
        self.lag, self.after, self.holding = lag, after, holding

    def read_state(self) -> JointState:
        s = super().read_state()
        lag = np.array([0.0, self.lag if s.time >= self.after else 0.0])
        held = (False, True) if self.holding else ()
        return JointState(
            s.time, s.position - lag, s.velocity, s.current, s.hardware_error, holding=held
        )


def test_an_error_exactly_at_the_path_tolerance_is_within_it() -> None:
    # a hold at 0 read back exactly 0.25 rad off on joint b, path tolerance 0.25: no stop,
    # margin 0 (0.25 - 0.25, exact in binary)
    clock = VirtualClock()
    bus = Offset(clock, LIMITS, lag=0.25, after=0.05)  # after the start check
    result = Streamer(bus, clock, path_tolerance=[0.25, 0.25], goal_tolerance=[1.0, 1.0]).run(
        _hold(0.5)
    )
    assert result.reason is StopReason.COMPLETED, result.summary()
    assert result.path_margin is not None
    np.testing.assert_array_equal(result.path_margin, [0.25, 0.0])


def test_a_path_error_at_the_trajectorys_last_instant_stops_the_run() -> None:
    # 64 Hz, a read costs 1/1024 s: every time is exact, the cycle at t = 1 s is the
    # trajectory's end. Joint b reads 0.5 rad off from then on (tolerance 0.25): a path
    # tolerance stop at t = 1.000 s, the last instant of the trajectory
    clock = VirtualClock()
    bus = Offset(clock, LIMITS, lag=0.5, after=1.0, read_cost=1 / 1024)
    result = Streamer(bus, clock, rate=64, path_tolerance=[0.25, 0.25]).run(_hold(1.0))
    assert result.reason is StopReason.PATH_TOLERANCE, result.summary()
    assert result.message == (
        "joint 'b' is 0.5000 rad off its path at t = 1.000 s (path tolerance 0.25 rad)"
    )


def test_a_joint_holding_an_object_is_not_held_to_its_path() -> None:
    # joint b holds an object (at its current cap) and reads 0.3 rad off its path: it is
    # exempt from the path tolerance (0.1), its error counts as 0 there
    clock = VirtualClock()
    bus = Offset(clock, LIMITS, lag=0.3, after=0.05, holding=True)
    result = Streamer(bus, clock, path_tolerance=[0.1, 0.1]).run(move([[0, 0], [0.3, -0.3]]))
    assert result.reason is StopReason.COMPLETED, result.summary()
    assert result.holding == (False, True)
    assert result.path_margin is not None
    assert result.path_margin[1] == 0.1  # 0.1 - 0: the held joint's error is not counted
    assert result.max_error[1] > 0.29  # the statistics still see the real error


def test_read_failures_name_how_long_they_have_lasted() -> None:
    # reads fail from 0.5 s on (failure window 0.05 s): the message's duration is the time
    # since the last good read, a window and at most two periods (not a clock reading)
    clock = VirtualClock()

    def fault(t: float) -> BaseException | None:
        return BusTimeout([2], joints=["b"], operation="sync read") if t > 0.5 else None

    result = Streamer(FakeBus(clock, LIMITS, read_fault=fault), clock, failure_window=0.05).run(
        move([[0, 0], [0.9, -1.8]])
    )
    assert result.reason is StopReason.COMMUNICATION
    found = re.match(r"no complete read-back for (\d+\.\d+) s: ", result.message)
    assert found, result.message
    assert 0.05 <= float(found.group(1)) <= 0.05 + 0.02


class Faulting(FakeBus):
    """A family with its own bit names; both joints report two bits at 0.3 s."""

    def __init__(self, clock: VirtualClock) -> None:
        super().__init__(clock, LIMITS, hw=lambda t: (0b100001, 0b000101) if t > 0.3 else (0, 0))
        self.error_bit_names = {0: "supply out of range", 2: "too hot", 5: "too heavy"}


def test_a_fault_names_each_joints_bits_in_the_familys_words() -> None:
    clock = VirtualClock()
    result = Streamer(Faulting(clock), clock).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.HARDWARE_FAULT
    assert result.message == (
        "hardware error on a: supply out of range, too heavy; b: supply out of range, too hot"
    )
