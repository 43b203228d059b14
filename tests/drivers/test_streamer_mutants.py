"""The streamer's rules, pinned where mutation testing found them loose (tools/mutation.py,
module ``streamer_core``).

Virtual time and the in-test bus of ``test_streamer_logic``; the oracles are hand-computed
(sample times of a dense check, counts of cycles and log rows, the exact stop messages the
docs promise), never the streamer's own evaluation.
"""

from __future__ import annotations

import signal
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from drivers import CycleInfo, StopReason, Streamer, StreamRefused, tolerances_from_config
from drivers.clock import MonotonicClock, PacedClock
from drivers.errors import BusError, PortError, WatchdogTripped
from drivers.stream_checks import check_motion
from drivers.streamer import _source
from sim import VirtualClock
from tests.drivers.test_streamer_logic import LIMITS, NAMES, FakeBus, move, read_log
from trajectory import JointLimits
from trajectory.errors import InvalidInput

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
