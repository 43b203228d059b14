"""Streamer logic against a small in-test ServoBus (no SDK): clamping, stops, splice, log.

The end-to-end tests through the real SDK into the simulated chain are in
``test_streamer_sim.py``; these pin the streamer's own rules with a bus whose behaviour
is exactly known.
"""

from __future__ import annotations

import re
import signal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import (
    CycleInfo,
    JointState,
    PacedClock,
    StartMismatch,
    StopReason,
    Streamer,
    StreamRefused,
    tolerances_from_config,
)
from drivers.errors import BusError, BusTimeout, PortError, WatchdogTripped
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, NAMES, FakeBus, InterruptingClock, move, read_log
from trajectory import CubicHermite, JointLimits, LimitReport
from trajectory.config import BusConfig, JointConfig, RobotConfig
from trajectory.errors import InvalidInput


def test_completes_and_logs_every_cycle(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    traj = move([[0, 0], [0.8, -1.5], [0.2, 0.3]])
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, rate=100, log=log).run(traj)
    assert result.ok, result.summary()
    assert result.missed_deadlines == 0
    assert result.overruns == 0
    rows = read_log(log)
    assert len(rows) == result.cycles
    assert rows[-1]["stop"] == "completed"
    assert result.duration >= traj.duration
    # perfect servos one period behind: the error is what one period of motion moves
    assert np.all(result.max_error <= LIMITS.velocity * 0.01 + 1e-9)
    # one period ahead: the goal written at t is the reference at t + period
    t0 = bus.writes[0][0]
    t_w, q_w = bus.writes[10]
    assert np.allclose(q_w, traj.position(t_w - t0 + 0.01), atol=1e-9)


def test_summary_names_the_goal_error_column() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.8, -1.5]])
    result = Streamer(FakeBus(clock, LIMITS), clock, rate=100).run(traj)
    lines = result.summary().splitlines()
    header = next(line for line in lines if line.startswith("joint"))
    assert header.split()[-3:] == ["goal", "err", "(rad)"]
    assert "final" not in header  # read as a position: the column is |goal - final|
    for k, name in enumerate(NAMES):
        row = next(line for line in lines if line.startswith(name)).split()
        assert float(row[-1]) == pytest.approx(result.final_error[k], abs=1e-4)


def test_progress_bar_shows_the_finished_state_last(capsys: pytest.CaptureFixture[str]) -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, -0.2]])  # 0.67 s: 69 cycles, the last throttled redraw 0.59 s
    result = Streamer(FakeBus(clock, LIMITS), clock, rate=100, progress=True).run(traj)
    assert result.ok
    err = capsys.readouterr().err
    assert err.endswith("\n")
    last = err.rstrip("\n").rsplit("\r", 1)[-1]
    # the last cycle is at (or, with the goal-time tolerance, just after) the end
    assert f"{result.duration:5.1f}/{traj.duration:.1f} s" in last
    assert result.duration >= traj.duration - 0.011


def test_refuses_a_trajectory_that_violates_the_limits() -> None:
    clock = VirtualClock()
    fast = CubicHermite([0.0, 0.2], [[0.0, 0.0], [0.9, 0.0]], np.zeros((2, 2)), joint_names=NAMES)
    bus = FakeBus(clock, LIMITS)
    with pytest.raises(StreamRefused, match="violates") as info:
        Streamer(bus, clock).run(fast)
    report = info.value.report
    assert isinstance(report, LimitReport)
    assert not report.ok
    assert not bus.writes
    # the message is one short line naming the worst entry; the table is on .report
    message = str(info.value)
    assert "\n" not in message
    assert len(message) < 250, message
    worst = report.worst()
    assert f"worst {worst.joint} {worst.quantity.value} at {worst.ratio:.3f}" in message


def test_refuses_a_far_start_unless_approach_is_asked() -> None:
    clock = VirtualClock()
    traj = move([[0.5, 0], [0.6, 0]])
    with pytest.raises(StartMismatch, match=r"pass approach=True$") as info:
        Streamer(FakeBus(clock, LIMITS), clock).run(traj)
    assert isinstance(info.value, StreamRefused)
    assert info.value.joint == NAMES[0]
    assert info.value.deviation == pytest.approx(0.5, abs=1e-6)
    assert "hermite" not in str(info.value)  # the library names its argument, not a CLI
    bus = FakeBus(clock, LIMITS)
    result = Streamer(bus, clock, approach=True).run(traj)
    assert result.ok
    assert np.allclose(bus.q, [0.6, 0], atol=1e-6)


@pytest.mark.parametrize(
    ("option", "value"),
    [("start_tolerance", np.nan), ("start_tolerance", -0.1), ("goal_time_tolerance", np.nan)],
)
def test_refuses_a_tolerance_that_is_nan_or_negative(option: str, value: float) -> None:
    clock = VirtualClock()
    with pytest.raises(InvalidInput, match=rf"{option} must be a number >= 0") as info:
        Streamer(FakeBus(clock, LIMITS), clock, **{option: value})  # type: ignore[arg-type]
    assert info.value.argument == option


def test_refuses_a_rate_whose_period_would_trip_the_bus_watchdog() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    bus.watchdog = 0.1  # type: ignore[attr-defined]  # as DynamixelBus has
    with pytest.raises(InvalidInput, match=r"rate 5 Hz: .*Bus Watchdog \(100 ms\)") as info:
        Streamer(bus, clock, rate=5)
    assert info.value.argument == "rate"
    assert Streamer(bus, clock, rate=20).period == pytest.approx(0.05)


def test_refuses_mismatched_joints() -> None:
    clock = VirtualClock()
    other = CubicHermite([0, 1], [[0.0, 0.0], [0.1, 0.0]], np.zeros((2, 2)), joint_names=("b", "a"))
    with pytest.raises(StreamRefused, match="order"):
        Streamer(FakeBus(clock, LIMITS), clock).run(other)


def _assert_within(bus: FakeBus, limits: JointLimits, period: float) -> None:
    q = np.array([w for _, w in bus.writes])
    assert np.all(q >= limits.lower - 1e-12)
    assert np.all(q <= limits.upper + 1e-12)
    steps = np.abs(np.diff(q, axis=0))
    assert np.all(steps <= limits.velocity * period + 1e-9)


@settings(max_examples=40, deadline=None)
@given(
    data=st.lists(st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2), min_size=2, max_size=6),
    dt=st.floats(0.05, 1.0),
    rate=st.sampled_from([50.0, 100.0, 200.0]),
)
def test_property_no_setpoint_leaves_the_limits(
    data: list[list[float]], dt: float, rate: float
) -> None:
    """Arbitrary (limit-violating) trajectories with the precheck off: the clamp holds."""
    clock = VirtualClock()
    pts = np.array(data)
    times = np.arange(len(pts)) * dt
    vel = np.gradient(pts, times, axis=0)
    traj = CubicHermite(times, pts, vel, joint_names=NAMES)
    bus = FakeBus(clock, LIMITS, start=np.clip(pts[0], LIMITS.lower, LIMITS.upper))
    streamer = Streamer(
        bus, clock, rate=rate, precheck=False, start_tolerance=10.0, goal_time_tolerance=0.5
    )
    result = streamer.run(traj)
    assert result.reason in (StopReason.COMPLETED, StopReason.GOAL_TOLERANCE)
    _assert_within(bus, LIMITS, 1.0 / rate)


def _decel_ok(bus: FakeBus, since: float, limits: JointLimits, period: float) -> None:
    """The writes from two cycles before ``since`` brake within the acceleration limits, and
    from the cycle after ``since`` on (``since`` may be a cycle early) for at least as many
    cycles as braking from the velocity entering the stop takes at the slowest joint's
    limit, never speeding a joint up or reversing it, and end holding."""
    q = np.array([w for t, w in bus.writes if t >= since - 2.5 * period])
    acc = np.abs(np.diff(q, n=2, axis=0)) / period**2
    assert np.all(acc <= limits.acceleration * (1 + 1e-6) + 1e-6), acc.max(axis=0)
    v = np.diff(q, axis=0)[1:] / period
    assert float(np.max(np.abs(v[0]) / limits.velocity)) > 0.05, "nothing to brake"
    t_brake = float(np.max(np.abs(v[0]) / limits.acceleration))
    assert len(v) >= max(2, int(t_brake / period)), (len(v), t_brake)
    tol = 1e-9 + limits.acceleration * period * 1e-6
    assert np.all(np.abs(v[1:]) <= np.abs(v[:-1]) + tol), "the stop sped a joint up"
    assert np.all(v[1:] * v[:-1] >= -tol * np.abs(v[:-1])), "the stop reversed a joint"
    assert np.allclose(q[-1], q[-2], atol=1e-12)  # it ends holding


def test_communication_loss_triggers_a_controlled_stop(tmp_path: Path) -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.9, -1.8]])

    def fault(t: float) -> BaseException | None:
        return BusTimeout([2], joints=["b"], operation="sync read") if t > 0.6 else None

    bus = FakeBus(clock, LIMITS, read_fault=fault)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, rate=100, log=log).run(traj)
    assert result.reason is StopReason.COMMUNICATION
    assert "ID 2 (b)" in result.message
    rows = read_log(log)
    assert len(rows) == result.cycles
    assert rows[-1]["stop"] == "communication"
    first_fail = next(float(r["time"]) for r in rows if "read_failed" in r["flags"])
    stop_start = next(float(r["time"]) for r in rows if "stopping" in r["flags"])
    assert stop_start - first_fail <= 0.05 + 0.011  # the 50 ms window, give or take a cycle
    assert result.retries > 0
    _assert_within(bus, LIMITS, 0.01)
    _decel_ok(bus, stop_start, LIMITS, 0.01)


def test_reads_failing_at_no_cost_are_retried_a_bounded_number_of_times(tmp_path: Path) -> None:
    # A bus that raises at once on a virtual clock: no time passes between attempts, so the
    # cycle budget never ends them (this retried forever inside the first cycle): eight
    # attempts a cycle (``_MAX_READ_ATTEMPTS``), pinned by number.
    clock = VirtualClock()

    class Instant(FakeBus):
        attempts = 0

        def read_state(self) -> JointState:
            if self.clock.now() < 0.3:
                return super().read_state()
            self.attempts += 1
            raise BusTimeout([1], joints=["a"], operation="sync read")

    bus = Instant(clock, LIMITS, read_cost=0.0)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, rate=100, log=log).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.COMMUNICATION
    assert bus.attempts == result.read_failures
    rows = read_log(log)
    failed_cycles = sum("read_failed" in r["flags"] for r in rows)
    assert bus.attempts == failed_cycles * 8  # every failed cycle: one burst of eight
    assert result.retries == 7 * failed_cycles
    # the 50 ms window still starts the controlled stop, which brakes within the limits
    first_fail = next(float(r["time"]) for r in rows if "read_failed" in r["flags"])
    stop_start = next(float(r["time"]) for r in rows if "stopping" in r["flags"])
    assert stop_start - first_fail <= 0.05 + 0.011
    _decel_ok(bus, stop_start, LIMITS, 0.01)


def test_single_failures_are_retried_and_the_run_completes() -> None:
    clock = VirtualClock()
    count = {"n": 0}

    def flaky(t: float) -> BaseException | None:
        count["n"] += 1
        return BusTimeout([1]) if count["n"] % 7 == 0 else None

    result = Streamer(FakeBus(clock, LIMITS, read_fault=flaky), clock).run(
        move([[0, 0], [0.5, 0.4]])
    )
    assert result.ok
    assert result.retries > 0
    assert result.read_failures >= result.retries


def test_hardware_error_stops_and_switches_the_faulted_servo_off() -> None:
    clock = VirtualClock()

    def hw(t: float) -> tuple[int, ...]:
        return (0, 0x20) if t > 0.5 else (0, 0)

    bus = FakeBus(clock, LIMITS, hw=hw)
    result = Streamer(bus, clock).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.HARDWARE_FAULT
    assert "b: overload" in result.message
    assert bus.torque_off == [1]
    stop_t = min(t for t, _ in bus.writes if t > 0.5)
    _decel_ok(bus, stop_t, LIMITS, 0.01)


def test_path_tolerance_violation_aborts(tmp_path: Path) -> None:
    clock = VirtualClock()

    class Lagging(FakeBus):
        def read_state(self) -> JointState:
            s = super().read_state()
            lag = np.array([0.0, 0.3 if self.clock.now() > 0.4 else 0.0])
            return JointState(s.time, s.position - lag, s.velocity, s.current, s.hardware_error)

    bus = Lagging(clock, LIMITS)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, path_tolerance=0.1, log=log).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.PATH_TOLERANCE
    assert "'b'" in result.message
    assert result.path_margin is not None
    assert result.path_margin[1] < 0
    assert result.path_margin[1] == pytest.approx(0.1 - 0.3, abs=0.02)  # one period of motion
    rows = read_log(log)
    assert len(rows) == result.cycles
    assert rows[-1]["stop"] == "path_tolerance"
    assert [r["stop"] for r in rows[:-1]] == [""] * (len(rows) - 1)
    stop_start = next(float(r["time"]) for r in rows if "stopping" in r["flags"])
    assert 0.4 < stop_start <= 0.4 + 0.02  # the first lagging read, give or take a cycle
    _assert_within(bus, LIMITS, 0.01)
    _decel_ok(bus, stop_start, LIMITS, 0.01)


def test_goal_tolerance_after_goal_time(tmp_path: Path) -> None:
    """Off the goal at rest: the run ends at once when the goal time is over, holding the
    goal (no controlled stop: nothing moves)."""
    clock = VirtualClock()

    class Short(FakeBus):
        def read_state(self) -> JointState:
            s = super().read_state()
            off = [0.2, 0.0] if self.clock.now() > 0.5 else [0.0, 0.0]
            return JointState(s.time, s.position - off, s.velocity, s.current, s.hardware_error)

    traj = move([[0.2, 0], [0.5, 0]])
    bus = Short(clock, LIMITS, start=[0.2, 0])
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, goal_time_tolerance=0.3, log=log).run(traj)
    assert result.reason is StopReason.GOAL_TOLERANCE
    assert "'a'" in result.message
    assert result.final_error[0] == pytest.approx(0.2, abs=1e-9)
    rows = read_log(log)
    assert len(rows) == result.cycles == len(bus.writes)
    assert rows[-1]["stop"] == "goal_tolerance"
    assert not any("stopping" in r["flags"] for r in rows)
    last_time = float(rows[-1]["time"])
    assert traj.duration + 0.3 < last_time <= traj.duration + 0.3 + 0.011
    # every setpoint within the limits, the ones after the end at the goal
    _assert_within(bus, LIMITS, 0.01)
    goal = traj.position(traj.end_time)
    after = [
        w for (t, w), r in zip(bus.writes, rows, strict=True) if float(r["time"]) >= traj.duration
    ]
    assert len(after) >= 30
    assert np.allclose(after, goal, atol=1e-12)


def test_port_lost_ends_at_once_with_a_complete_log(tmp_path: Path) -> None:
    clock = VirtualClock()

    def lost(t: float) -> BaseException | None:
        return PortError("/dev/ttyUSB0", "lost") if t > 0.3 else None

    log = tmp_path / "run.csv"
    result = Streamer(FakeBus(clock, LIMITS, write_fault=lost), clock, log=log).run(
        move([[0, 0], [0.5, 0.4]])
    )
    assert result.reason is StopReason.PORT_LOST
    rows = read_log(log)
    assert len(rows) == result.cycles
    assert rows[-1]["stop"] == "port_lost"


def test_watchdog_trip_holds(tmp_path: Path) -> None:
    """The servos stopped themselves: the run ends at once with the cycle whose write met
    the trip, the trip is released once (hold), and no setpoint leaves the limits."""
    clock = VirtualClock()

    def tripped(t: float) -> BaseException | None:
        return WatchdogTripped([1, 2]) if t > 0.3 else None

    bus = FakeBus(clock, LIMITS, write_fault=tripped)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.5, 0.4]]))
    assert result.reason is StopReason.WATCHDOG
    assert bus.held == 1
    rows = read_log(log)
    assert len(rows) == result.cycles == len(bus.writes) + 1  # the last write met the trip
    assert rows[-1]["stop"] == "watchdog"
    assert rows[-1]["flags"].split(";") == ["watchdog"]
    assert rows[-1]["a:meas"] == ""  # nothing read after the trip
    assert all(t <= 0.3 for t, _ in bus.writes)
    assert float(rows[-1]["clock"]) - 0.3 <= 0.011  # at once: the first cycle after 0.3 s
    assert not any("stopping" in r["flags"] for r in rows)
    _assert_within(bus, LIMITS, 0.01)


def test_stop_request_decelerates() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock)

    def on_cycle(info: object) -> None:
        if clock.now() > 0.8:
            streamer.stop()

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.reason is StopReason.STOP_REQUESTED
    assert result.message == "Streamer.stop()"
    # the reason says 'stop requested' once: not 'stop_requested (stop requested)'
    assert result.summary().splitlines()[0] == "stop: stop_requested (Streamer.stop())"
    _decel_ok(bus, 0.8, LIMITS, 0.01)


def test_bus_write_error_is_counted_not_fatal(tmp_path: Path) -> None:
    """One failed write (the 5th): that cycle counts as a failed read-back in the log (no
    measurement, 'read_failed'), the run goes on and completes."""
    clock = VirtualClock()
    n = {"k": 0}

    def once(t: float) -> BaseException | None:
        n["k"] += 1
        return BusError("sync write failed") if n["k"] == 5 else None

    bus = FakeBus(clock, LIMITS, write_fault=once)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.3, 0.3]]))
    assert result.ok
    rows = read_log(log)
    assert len(rows) == result.cycles == len(bus.writes) + 1 == n["k"]
    failed = [int(r["cycle"]) for r in rows if "read_failed" in r["flags"].split(";")]
    assert failed == [4]
    assert rows[4]["a:meas"] == rows[4]["b:meas"] == ""
    assert result.read_failures == 0  # no read was attempted: the count is the log's flag
    assert result.write_failures == 1
    assert "write failures 1" in result.summary().splitlines()[1]
    _assert_within(bus, LIMITS, 0.01)


def test_ctrl_c_becomes_a_controlled_stop() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    sent = {"done": False}

    def on_cycle(info: object) -> None:
        if not sent["done"] and clock.now() > 0.8:
            sent["done"] = True
            signal.raise_signal(signal.SIGINT)

    previous = signal.getsignal(signal.SIGINT)
    result = Streamer(bus, clock).run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.reason is StopReason.INTERRUPTED
    assert result.message == "Ctrl-C"
    # the reason carries the word 'interrupted' once: not 'interrupted (interrupted (Ctrl-C))'
    assert result.summary().splitlines()[0] == "stop: interrupted (Ctrl-C)"
    assert signal.getsignal(signal.SIGINT) is previous  # handler restored
    _decel_ok(bus, 0.8, LIMITS, 0.01)


def test_a_hard_interrupt_still_ends_the_log_with_the_reason(tmp_path: Path) -> None:
    # a second Ctrl-C raises out of the loop: the log's last row used to carry no reason
    clock = InterruptingClock(at=0.5)
    log = tmp_path / "run.csv"
    streamer = Streamer(FakeBus(clock, LIMITS), clock, handle_signals=False, log=log)
    with pytest.raises(KeyboardInterrupt):
        streamer.run(move([[0, 0], [0.9, -1.8]]))
    rows = read_log(log)
    assert [int(r["cycle"]) for r in rows] == list(range(len(rows)))
    assert rows[-1]["stop"] == "interrupted"
    assert rows[-1]["flags"] == "interrupted"
    assert all(r["stop"] == "" for r in rows[:-1])
    assert len(rows) > 40


# ----------------------------------------------------------------------------- tolerances
def _config(path: list[float | None], goal: list[float | None]) -> RobotConfig:
    joints = tuple(
        JointConfig(
            name=f"j{k}",
            id=k + 1,
            model="XM430-W350",
            min=-1.0,
            max=1.0,
            max_velocity=1.0,
            max_acceleration=4.0,
            path_tolerance=p,
            goal_tolerance=g,
        )
        for k, (p, g) in enumerate(zip(path, goal, strict=True))
    )
    return RobotConfig(name="t", bus=BusConfig(), joints=joints, source=None)


def test_tolerances_from_config_fills_joints_without_one() -> None:
    config = _config([0.1, None], [None, None])
    tol = tolerances_from_config(config)
    assert set(tol) == {"path_tolerance"}  # no goal tolerance anywhere: streamer default
    np.testing.assert_array_equal(tol["path_tolerance"], [0.1, np.nan])  # NaN: not checked
    tol = tolerances_from_config(config, path_tolerance=0.2, goal_tolerance=0.03)
    np.testing.assert_array_equal(tol["path_tolerance"], [0.1, 0.2])  # the config's value wins
    np.testing.assert_array_equal(tol["goal_tolerance"], [0.03, 0.03])


def test_tolerances_from_config_leaves_out_what_nobody_sets() -> None:
    assert tolerances_from_config(_config([None, None], [None, None])) == {}


@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan")])
def test_tolerances_from_config_refuses_a_non_positive_fallback(bad: float) -> None:
    config = _config([None, None], [None, None])
    with pytest.raises(ValueError, match="path_tolerance must be a positive angle"):
        tolerances_from_config(config, path_tolerance=bad)
    with pytest.raises(ValueError, match="goal_tolerance must be a positive angle"):
        tolerances_from_config(config, goal_tolerance=bad)


# ----------------------------------------------------------------------------- paced timing
class Wall:
    """A wall clock whose sleeps overshoot their deadline by a repeating pattern (s)."""

    def __init__(self, overshoot: list[float]) -> None:
        self.t = 1000.0
        self.overshoot = overshoot
        self.k = 0

    def now(self) -> float:
        return self.t

    def sleep_until(self, deadline: float) -> None:
        if deadline > self.t:
            self.t = deadline + self.overshoot[self.k % len(self.overshoot)]
            self.k += 1


def test_paced_run_reports_wall_clock_lateness_and_plays_the_same() -> None:
    traj = move([[0, 0], [0.5, -0.5]])
    virtual = VirtualClock()
    bus_v = FakeBus(virtual, LIMITS)
    plain = Streamer(bus_v, virtual).run(traj)
    # on the virtual clock alone every wake-up is exactly on time, deterministically
    assert plain.period_max < 1e-12
    assert np.all(np.abs(plain.lateness) < 1e-12)

    inner = VirtualClock()
    bus_p = FakeBus(inner, LIMITS)
    wall = Wall([0.0001, 0.0005])
    stall_at = 40

    def on_cycle(info: CycleInfo) -> None:
        if info.index == stall_at:
            wall.t += 0.035  # the host stalls 35 ms (wall time only)

    paced = Streamer(bus_p, PacedClock(inner, wall=wall)).run(traj, on_cycle=on_cycle)
    # what the servos saw is the same run: the virtual clock kept its grid
    assert paced.cycles == plain.cycles
    assert paced.reason is plain.reason
    assert len(bus_p.writes) == len(bus_v.writes)
    for (tv, qv), (tp, qp) in zip(bus_v.writes, bus_p.writes, strict=True):
        assert tp == tv
        np.testing.assert_array_equal(qp, qv)
    # the statistics are the wall clock's: 0.1 / 0.5 ms late, so periods off by 0.4 ms
    late = np.asarray(paced.lateness)  # every cycle's lateness, sorted (an exact multiset)
    assert late.size == paced.cycles
    assert late[0] == 0.0  # the first deadline (only) is the pacing's anchor
    assert late[1] > 0.0
    steady = late[1:-3]
    assert set(np.round(steady * 1e6).astype(int)) <= {100, 500}
    assert paced.period_p50 == pytest.approx(0.0004, abs=1e-9)
    # after the stall, cycles stall_at+1 and +2 ran more than one period late (25, 15 ms),
    # back to back; +3 was 5 ms late (each on top of the stall cycle's own lateness l0);
    # the stall cycle and those two overran
    l0 = late[-3:] - np.array([0.005, 0.015, 0.025])
    np.testing.assert_allclose(l0, l0[0])
    assert round(l0[0] * 1e6) in {100, 500}
    assert paced.missed_deadlines == 2
    assert paced.overruns == 3
    assert paced.period_max == pytest.approx(0.025, abs=1e-9)  # 35 ms wake to wake
    assert "max 25.000 ms; missed deadlines 2, overruns 3" in paced.summary()


def test_timing_clock_can_be_given() -> None:
    clock = VirtualClock()
    wall = Wall([0.0002])
    paced = PacedClock(clock, wall=wall)
    streamer = Streamer(FakeBus(clock, LIMITS), paced, timing_clock=paced)
    assert streamer.timing_clock is paced  # explicit: the virtual view, zero error
    assert streamer.run(move([[0, 0], [0.2, 0.2]])).period_max < 1e-12


def test_goal_writes_that_keep_failing_stop_the_run_and_end_it() -> None:
    """Every write fails from the 10th on (reads still answer): after failure_window a
    controlled stop (communication); the stop cannot reach the servos either, so the run
    ends once its braking would be over, instead of running for ever."""
    clock = VirtualClock()
    n = {"k": 0}

    def from_tenth(t: float) -> BaseException | None:
        n["k"] += 1
        return BusError("sync write failed") if n["k"] >= 10 else None

    bus = FakeBus(clock, LIMITS, write_fault=from_tenth)
    streamer = Streamer(bus, clock, failure_window=0.05)
    result = streamer.run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.COMMUNICATION
    assert re.match(r"goal writes failing for 0\.0[56]0 s: sync write failed; ", result.message)
    assert result.message.endswith("the servos hold the last goal written")
    assert len(bus.writes) == 9  # nothing reached the bus after the 9th write
    assert result.write_failures == result.cycles - 9
    # braking from at most 0.09 rad a cycle... at the acceleration limit: well under 1 s
    assert 0.05 + 2 * streamer.period <= (result.cycles - 9) * streamer.period < 1.0


def test_the_heap_from_before_the_run_is_out_of_the_collector_while_it_plays() -> None:
    """A full collection of a big program's heap cannot stall a cycle: what existed when
    the run began is frozen while it plays, collectable again after; a heap the program
    froze itself stays frozen."""
    import gc

    clock = VirtualClock()
    before = [object() for _ in range(100)]
    counts: list[int] = []

    def on_cycle(info: object) -> None:
        counts.append(gc.get_freeze_count())

    gc.unfreeze()
    result = Streamer(FakeBus(clock, LIMITS), clock).run(
        move([[0, 0], [0.3, 0.3]]), on_cycle=on_cycle
    )
    assert result.ok
    assert min(counts) >= len(before)
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        Streamer(FakeBus(clock, LIMITS), clock).run(move([[0, 0], [0.2, 0.1]]))
        assert gc.get_freeze_count() > 0.9 * frozen  # (frozen objects freed leave the count)
    finally:
        gc.unfreeze()
