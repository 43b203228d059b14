"""What a streamer accepts (``drivers.stream_checks``), pinned where mutation testing found
it loose (tools/mutation.py, module ``streamer_core``).

Oracles: a non-Hermite motion with exact derivatives and the sample times of the dense
check worked out by hand; the exact messages and ``argument`` names the checks promise.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from drivers import Streamer, StreamRefused, tolerances_from_config
from drivers.stream_checks import (
    check_lookahead,
    check_motion,
    check_rate,
    check_watchdog,
    joint_array,
)
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, NAMES, FakeBus
from trajectory import CubicHermite, JointLimits
from trajectory.errors import InvalidInput
from trajectory.limits import LimitReport

FloatArray = NDArray[np.float64]


class Quadratic:
    """A motion that is not a Hermite spline: ``q_j(t) = c0 + c1 t + c2 t²`` per joint, on
    ``[0, duration]`` (the exact derivatives are the oracle)."""

    def __init__(self, duration: float, c0: ArrayLike, c1: ArrayLike, c2: ArrayLike) -> None:
        self._duration = duration
        self.c = [np.asarray(c, dtype=float) for c in (c0, c1, c2)]

    joint_names = NAMES
    n_joints = len(NAMES)
    start_time = 0.0

    @property
    def duration(self) -> float:
        return self._duration

    @property
    def end_time(self) -> float:
        return self._duration

    def _t(self, t: ArrayLike) -> FloatArray:
        return np.asarray(t, dtype=float)[..., None]

    def position(self, t: ArrayLike) -> FloatArray:
        s = self._t(t)
        return self.c[0] + self.c[1] * s + self.c[2] * s**2

    def velocity(self, t: ArrayLike) -> FloatArray:
        s = self._t(t)
        return self.c[1] + 2 * self.c[2] * s + 0 * s

    def acceleration(self, t: ArrayLike) -> FloatArray:
        return 2 * self.c[2] + 0 * self._t(t)


def _check(motion: Quadratic) -> None:
    check_motion(motion, NAMES, LIMITS)  # type: ignore[arg-type]


# LIMITS: position a [-1, 1], b [-2, 0.5]; velocity [1, 2]; acceleration [4, 8]
@pytest.mark.parametrize(
    "motion",
    [
        Quadratic(1.0, [-0.5, 0.4], [1.0, -2.0], [0.0, 0.0]),  # both at the velocity limit
        Quadratic(0.25, [0.0, 0.0], [0.0, 0.0], [2.0, 4.0]),  # at the acceleration limit
        Quadratic(0.5, [-1.0, -2.0], [0.0, 0.0], [0.0, 0.0]),  # on the lower position limit
        Quadratic(0.5, [1.0, 0.5], [0.0, 0.0], [0.0, 0.0]),  # on the upper position limit
    ],
)
def test_a_sampled_motion_exactly_at_its_limits_is_accepted(motion: Quadratic) -> None:
    _check(motion)


def test_a_sampled_motion_at_the_checks_slack_is_accepted() -> None:
    # the dense check allows 1e-9 rad beyond a position limit and 1e-6 of a velocity or
    # acceleration limit (rounding of the evaluation); exactly that much passes
    _check(Quadratic(0.5, [-1.0 - 1e-9, 0.5 + 1e-9], [0.0, 0.0], [0.0, 0.0]))
    _check(Quadratic(0.5, [-0.5, 0.0], [1.0 * (1 + 1e-6), 0.0], [0.0, 0.0]))
    with pytest.raises(StreamRefused, match="position limit of joint 'a'"):
        _check(Quadratic(0.5, [-1.0 - 3e-9, 0.0], [0.0, 0.0], [0.0, 0.0]))


@pytest.mark.parametrize(
    ("motion", "message"),
    [
        # a at 0.75 + t crosses 1.0 at t = 0.25; 1000 samples on [0, 1]: the first beyond is
        # sample 250, t = 250/999 = 0.25025 s
        (
            Quadratic(1.0, [0.75, 0.0], [1.0, 0.0], [0.0, 0.0]),
            "position limit of joint 'a' at t = 0.250 s",
        ),
        (
            Quadratic(0.5, [-1.5, 0.0], [0.0, 0.0], [0.0, 0.0]),
            "position limit of joint 'a' at t = 0.000 s",
        ),
        (
            Quadratic(0.5, [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]),
            "position limit of joint 'b' at t = 0.000 s",
        ),
        (
            Quadratic(0.5, [-0.5, 0.0], [1.5, 0.0], [0.0, 0.0]),
            "velocity limit of joint 'a' at t = 0.000 s",
        ),
        (
            Quadratic(0.1, [0.0, 0.0], [0.0, 0.0], [0.0, 5.0]),
            "acceleration limit of joint 'b' at t = 0.000 s",
        ),
    ],
)
def test_a_sampled_motion_beyond_a_limit_is_refused_where_it_first_is(
    motion: Quadratic, message: str
) -> None:
    with pytest.raises(StreamRefused) as info:
        _check(motion)
    assert str(info.value) == f"trajectory violates the {message}; refusing to stream it"


def test_tolerances_from_config_names_the_argument_and_returns_floats() -> None:
    config = SimpleNamespace(joints=(SimpleNamespace(path_tolerance=1, goal_tolerance=None),))
    with pytest.raises(InvalidInput) as info:
        tolerances_from_config(config, path_tolerance=-1.0)  # type: ignore[arg-type]
    assert info.value.argument == "path_tolerance"
    with pytest.raises(InvalidInput) as info:
        tolerances_from_config(config, goal_tolerance=0.0)  # type: ignore[arg-type]
    assert info.value.argument == "goal_tolerance"
    tol = tolerances_from_config(config)  # type: ignore[arg-type]
    assert tol["path_tolerance"].dtype == np.float64  # an int in the config: still rad floats


# ----------------------------------------------------------------------- option checks
def test_lookahead_bounds() -> None:
    assert check_lookahead(0.1, 0.01) == 0.1  # MAX_LOOKAHEAD at 100 Hz
    assert check_lookahead(0.3, 0.1) == 0.3  # three periods at 10 Hz
    for lookahead, period in ((0.11, 0.01), (0.31, 0.1)):
        with pytest.raises(InvalidInput) as info:
            check_lookahead(lookahead, period)
        assert info.value.argument == "lookahead"
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(InvalidInput) as info:
            check_lookahead(bad, 0.01)
        assert info.value.argument == "lookahead"
        assert str(info.value) == f"lookahead must be >= 0 s, got {bad!r}"
    assert type(check_lookahead(0, 0.01)) is float


def test_rate_bounds() -> None:
    assert check_rate(250) == 250.0
    assert type(check_rate(250)) is float
    for bad in (0.0, -5.0, float("nan"), float("inf")):
        with pytest.raises(InvalidInput) as info:
            check_rate(bad)
        assert info.value.argument == "rate"
        assert str(info.value) == f"rate must be a positive number of Hz, got {bad!r}"


def test_joint_arrays() -> None:
    assert joint_array(None, 2, "goal_tolerance") is None
    np.testing.assert_array_equal(joint_array(0.1, 2, "goal_tolerance"), [0.1, 0.1])
    np.testing.assert_array_equal(joint_array([0.1, np.nan], 2, "x"), [0.1, np.nan])
    for bad in (0.0, [0.1, -0.1]):
        with pytest.raises(InvalidInput) as info:
            joint_array(bad, 2, "goal_tolerance")
        assert info.value.argument == "goal_tolerance"


def test_a_watchdog_of_zero_or_none_refuses_no_rate() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    for watchdog in (0, 0.0, None):
        bus.watchdog = watchdog  # type: ignore[attr-defined]
        check_watchdog(bus, 10.0)
    bus.watchdog = 1  # type: ignore[attr-defined]  # an int, in s
    check_watchdog(bus, 0.5)
    with pytest.raises(InvalidInput) as info:
        check_watchdog(bus, 0.51)
    assert info.value.argument == "rate"


def test_joint_names_rules_of_check_motion() -> None:
    plain = CubicHermite([0.0, 1.0], [[0.0, 0.0], [0.1, 0.1]], np.zeros((2, 2)))
    assert plain.joint_names == ("j0", "j1")
    check_motion(plain, NAMES, LIMITS)  # default names, as many joints: accepted
    three = CubicHermite([0.0, 1.0], np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(StreamRefused) as info:
        check_motion(three, NAMES, LIMITS)
    assert (
        str(info.value) == "trajectory joints ('j0', 'j1', 'j2') do not match the bus's ('a', 'b')"
    )
    swapped = CubicHermite([0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 2)), joint_names=("b", "a"))
    with pytest.raises(StreamRefused, match="different order"):
        check_motion(swapped, NAMES, LIMITS)
    fast = CubicHermite([0.0, 0.2], [[0.0, 0.0], [0.9, 0.0]], np.zeros((2, 2)))
    with pytest.raises(StreamRefused) as info:
        check_motion(fast, NAMES, LIMITS)  # default names against named limits: checked
    assert info.value.report is not None
    assert not info.value.report.ok
    check_motion(fast, NAMES, LIMITS, precheck=False)
    beyond = Quadratic(0.5, [-1.5, 0.0], [0.0, 0.0], [0.0, 0.0])
    check_motion(beyond, NAMES, LIMITS, precheck=False)  # type: ignore[arg-type]


def test_the_watchdog_and_lookahead_refusals_in_full() -> None:
    bus = FakeBus(VirtualClock(), LIMITS)
    bus.watchdog = 1  # type: ignore[attr-defined]
    with pytest.raises(InvalidInput) as info:
        check_watchdog(bus, 0.51)
    assert str(info.value) == (
        "rate 1.96078 Hz: a period of 510 ms would trip the servos' Bus Watchdog (1000 ms) "
        "between cycles; stream at 2 Hz or more, or open the bus with a longer watchdog"
    )
    with pytest.raises(InvalidInput) as info:
        check_lookahead(0.11, 0.01)
    assert str(info.value) == (
        "lookahead 0.11 s is more than 0.1 s: the servos lag their goal by tens of ms, and "
        "commands sampled further ahead run ahead of the reference the tolerances judge (the "
        "run could complete without the arm following); use about the servos' lag, e.g. 0.03 s"
    )


def test_tolerance_and_rate_edges_and_their_messages() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    for option in ("path_tolerance", "goal_tolerance"):
        with pytest.raises(InvalidInput) as info:
            Streamer(bus, clock, **{option: 0.0})  # type: ignore[arg-type]
        assert info.value.argument == option
        assert str(info.value) == (
            f"{option} must be positive (rad) or NaN to disable, got [0. 0.]"
        )
    zero = Streamer(bus, clock, start_tolerance=0.0, goal_time_tolerance=0.0)  # 0 is allowed
    assert (zero.start_tolerance, zero.goal_time_tolerance) == (0.0, 0.0)
    assert check_rate(0.5) == 0.5  # slow rates are rates too
    fast = CubicHermite([0.0, 0.2], [[0.0, 0.0], [0.9, 0.0]], np.zeros((2, 2)), joint_names=NAMES)
    with pytest.raises(StreamRefused) as refused:
        check_motion(fast, NAMES, LIMITS)
    assert str(refused.value).endswith(
        "; refusing to stream it (the full report is on the exception's .report)"
    )


def test_a_motion_shorter_than_3_ms_is_sampled_at_its_two_ends() -> None:
    # 1 sample per ms, at least the two ends: a 2.9 ms motion has samples at 0 and 2.9 ms
    # only. Its velocity 2000 t (a's limit 1 rad/s) is within the limit at 0 only, so the
    # first sample beyond is the end (a third sample would be the middle, t = 1.45 ms)
    with pytest.raises(StreamRefused) as info:
        _check(Quadratic(0.0029, [0.0, 0.0], [0.0, 0.0], [1000.0, 0.0]))
    assert str(info.value) == (
        "trajectory violates the velocity limit of joint 'a' at t = 0.003 s; refusing to stream it"
    )


class TimedQuadratic(Quadratic):
    """A sampled motion that has knot ``times`` but no Hermite ``coefficients``."""

    times = np.array([0.0, 0.5])


def test_a_motion_with_times_but_no_coefficients_gets_the_dense_check() -> None:
    with pytest.raises(StreamRefused) as info:
        _check(TimedQuadratic(0.5, [-1.5, 0.0], [0.0, 0.0], [0.0, 0.0]))
    assert str(info.value) == (
        "trajectory violates the position limit of joint 'a' at t = 0.000 s; refusing to stream it"
    )
    assert info.value.report is None  # the dense check has no limit report


def test_a_default_named_motion_is_checked_against_the_jerk_limit_too() -> None:
    # p = 0.1 (3 s² - 2 s³) on [0, 1]: peak velocity 0.15 rad/s, acceleration 0.6 rad/s²,
    # jerk 12 * 0.1 = 1.2 rad/s³ throughout; only the jerk limit (1.0) is exceeded
    jerk = JointLimits(
        LIMITS.position, LIMITS.velocity, LIMITS.acceleration, [1.0, 1.0], joint_names=NAMES
    )
    motion = CubicHermite([0.0, 1.0], [[0.0, 0.0], [0.1, 0.0]], np.zeros((2, 2)))
    assert motion.joint_names == ("j0", "j1")
    check_motion(motion, NAMES, LIMITS)  # without a jerk limit: accepted
    with pytest.raises(StreamRefused) as info:
        check_motion(motion, NAMES, jerk)
    report = info.value.report
    assert isinstance(report, LimitReport)
    worst = report.worst()
    assert (worst.joint, worst.quantity.value) == ("j0", "jerk")
    assert worst.ratio == pytest.approx(1.2)


def test_joint_arrays_of_integers_are_float_rad() -> None:
    arr = joint_array(1, 2, "goal_tolerance")
    assert arr is not None
    assert arr.dtype == np.float64
    arr[0] = 0.5  # a writable float copy
    np.testing.assert_array_equal(arr, [0.5, 1.0])
    assert joint_array([1, 2], 2, "x").dtype == np.float64  # type: ignore[union-attr]
