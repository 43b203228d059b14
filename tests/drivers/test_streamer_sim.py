"""End to end, Dynamixel only: Streamer → DynamixelBus → real dynamixel-sdk → in-process
simulated chain, on the chain's virtual clock (no sleeps).

What both families share (tracking, dropped and corrupted replies, a silent servo, an
overload, a lost port, the clamp on a trajectory beyond the limits) is
``test_streamer_families.py``; the harness (wire decoding, the trace, the log, the servos'
registers from the simulated memory) is ``tests.drivers._streaming``. Here: what only the
Dynamixel driver has (lookahead against the XM430's lag, the Bus Watchdog, bulk read,
replace, the approach move).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import CycleInfo, DynamixelBus, StopReason, Streamer, StreamRefused
from sim import InProcessPort, SimulatedChain
from tests.drivers._streaming import (
    DYNAMIXEL,
    PERIOD,
    Run,
    assert_log_complete,
    assert_servos_hold_their_last_goal,
    assert_setpoints_within_limits,
)
from tests.drivers._streaming import stream as stream_family
from trajectory import CubicHermite, plan

CONFIG = DYNAMIXEL.config
LIMITS = CONFIG.limits


def pick_and_place() -> CubicHermite:
    return DYNAMIXEL.pick_and_place()


def sweep() -> CubicHermite:
    return DYNAMIXEL.sweep()


def stream(traj: CubicHermite, tmp_path: Path, **kw: Any) -> Run:
    return stream_family(DYNAMIXEL, traj, tmp_path, **kw)


def test_lookahead_cancels_the_servo_lag(tmp_path: Path) -> None:
    plain = stream(pick_and_place(), tmp_path).result
    ahead = stream(pick_and_place(), tmp_path, lookahead=0.03)
    assert ahead.result.ok, ahead.result.summary()
    # the simulated XM430 position loop lags ~30 ms: sampling that much ahead removes most of it
    assert np.all(ahead.result.max_error < 0.25 * plain.max_error)
    assert np.all(ahead.result.max_error < 0.01)
    assert_setpoints_within_limits(ahead)


class StallingClock:
    """The chain's clock, with one host stall of ``stall`` s at ``at`` (a GC pause, say)."""

    def __init__(self, inner: Any, at: float, stall: float) -> None:
        self.inner, self.at, self.stall, self.done = inner, at, stall, False

    def now(self) -> float:
        return float(self.inner.now())

    def sleep_until(self, deadline: float) -> None:
        self.inner.sleep_until(deadline)
        if not self.done and self.inner.now() >= self.at:
            self.done = True
            self.inner.advance(self.stall)


def test_watchdog_trips_after_a_stalled_host(tmp_path: Path) -> None:
    run = stream(sweep(), tmp_path, clock_wrap=lambda c: StallingClock(c, c.now() + 1.0, 0.3))
    r = run.result
    assert r.reason is StopReason.WATCHDOG, r.summary()
    assert "ID 1 (base)" in r.message
    assert r.missed_deadlines >= 29
    assert_setpoints_within_limits(run)
    assert_log_complete(run, StopReason.WATCHDOG)
    assert "watchdog" in run.rows[-1]["flags"].split(";")
    # the servos stopped themselves and were told to hold there: before close every one is
    # at rest, its goal at its present position, torque on, the watchdog re-armed (not
    # tripped); after close torque off and the watchdog back at 0
    armed = round(run.bus.watchdog / 0.02)  # Bus Watchdog units: 20 ms
    for servo in run.chain.servos:
        regs = run.before_close[servo.uid]
        assert servo.get("present_velocity") == 0, servo.uid
        assert regs["goal_position"] == servo.get("present_position"), servo.uid
        assert regs["bus_watchdog"] == armed, (servo.uid, regs)
    assert_servos_hold_their_last_goal(run)


def test_short_stall_without_trip_continues(tmp_path: Path) -> None:
    run = stream(sweep(), tmp_path, clock_wrap=lambda c: StallingClock(c, c.now() + 1.0, 0.05))
    assert run.result.ok, run.result.summary()
    assert run.result.missed_deadlines >= 4
    assert_setpoints_within_limits(run)


def test_replace_mid_motion_is_continuous(tmp_path: Path) -> None:
    first = sweep()
    second = plan(
        np.array([[0.5, 0.3, -0.4, 0.4, 0.6, 0.3], [-1.0, -0.5, 0.8, -0.6, -1.2, 0.0]]),
        LIMITS,
        joint_names=CONFIG.joint_names,
    )
    state = {"done": False}

    def swap(streamer: Streamer, port: Any, info: CycleInfo) -> None:
        if not state["done"] and info.time >= 1.2:
            state["done"] = True
            streamer.replace(second)

    run = stream(first, tmp_path, on_cycle=swap)
    r = run.result
    assert r.ok, r.summary()
    q = run.commands()
    v = np.diff(q, axis=0) / PERIOD
    a = np.diff(q, n=2, axis=0) / PERIOD**2
    assert np.all(np.abs(v) <= LIMITS.velocity + 1e-9)
    assert np.all(np.abs(a) <= LIMITS.acceleration * 1.05), np.abs(a).max(axis=0)
    assert any("splice" in row["flags"] for row in run.rows)
    assert np.allclose(q[-1], second.position(second.end_time), atol=1e-6)
    assert_setpoints_within_limits(run)


@settings(max_examples=6, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    n_points=st.integers(2, 5),
    scale=st.floats(0.2, 1.0),
    speedup=st.floats(1.0, 4.0),
    overshoot=st.floats(0.0, 0.5),
)
def test_property_every_setpoint_on_the_wire_is_within_limits(
    tmp_path_factory: pytest.TempPathFactory,
    seed: int,
    n_points: int,
    scale: float,
    speedup: float,
    overshoot: float,
) -> None:
    """Planned trajectories played up to 4x too fast and waypoints up to 0.5 rad past the
    position limits (precheck off): wherever the input leaves the limits the clamp acts,
    and nothing beyond them reaches the wire."""
    rng = np.random.default_rng(seed)
    lo, hi = LIMITS.lower, LIMITS.upper
    pts = lo + (hi - lo) * rng.uniform(0.0, 1.0, size=(n_points, 6))
    pts[0] = np.clip(pts[0] * scale, lo, hi)
    planned = plan(pts, LIMITS, joint_names=CONFIG.joint_names)
    positions = planned.positions.copy()
    positions[1:] += overshoot * np.sign(positions[1:])
    traj = CubicHermite(
        planned.times / speedup, positions, planned.velocities * speedup, CONFIG.joint_names
    )
    run = stream(
        traj,
        tmp_path_factory.mktemp("prop"),
        faults="drop=0.01",
        seed=seed,
        precheck=False,
        goal_time_tolerance=3.0,
    )
    assert run.result.reason in (StopReason.COMPLETED, StopReason.GOAL_TOLERANCE)
    assert_setpoints_within_limits(run)
    assert_log_complete(run, run.result.reason)
    t = np.linspace(traj.start_time, traj.end_time, 4001)
    p, v = traj.position(t), traj.velocity(t)
    beyond = np.any(p > hi + 1e-6) or np.any(p < lo - 1e-6)
    too_fast = np.any(np.abs(v) > LIMITS.velocity * (1 + 1e-3))
    clamped = sum("clamped" in run.rows[k]["flags"] for k in range(len(run.rows)))
    if beyond or too_fast:
        assert clamped > 0, "the input left the limits but the clamp never acted"


def test_bulk_read_path_streams_too(tmp_path: Path) -> None:
    run = stream(sweep(), tmp_path, faults="drop=0.01", seed=2, bus_kw={"bulk_read": True})
    assert run.bus.read_method == "bulk read"
    assert run.result.ok, run.result.summary()
    assert_setpoints_within_limits(run)


def test_approach_move_from_where_the_arm_is(tmp_path: Path) -> None:
    traj = sweep()
    chain = SimulatedChain.from_config(CONFIG)  # every joint at 0 rad
    offset = plan(
        np.vstack([traj.position(0.0) + 0.3, traj.position(0.0) + 0.3]),
        LIMITS,
        joint_names=CONFIG.joint_names,
    )
    with DynamixelBus(CONFIG, port=InProcessPort(chain), clock=chain.clock) as bus:
        with pytest.raises(StreamRefused, match="approach"):
            Streamer(bus, chain.clock).run(offset)
        result = Streamer(bus, chain.clock, approach=True).run(offset)
    assert result.ok, result.summary()
    assert np.all(result.final_error < 0.05)


def test_an_idle_bus_whose_watchdog_tripped_is_taken_over_at_start(tmp_path: Path) -> None:
    traj = sweep()
    chain = SimulatedChain.from_config(CONFIG)
    with DynamixelBus(CONFIG, port=InProcessPort(chain), clock=chain.clock) as bus:
        chain.clock.advance(1.0)  # the program did something else for a second
        result = Streamer(bus, chain.clock).run(traj)
    assert result.ok, result.summary()
