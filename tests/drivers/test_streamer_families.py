"""End to end, the same tests for every servo family: Streamer → the family's bus → the
in-process simulated chain (arm6 of XM430s; SO-101 of STS3215s), on the virtual clock.

Each test checks the stop reason against the records of ``tests.drivers._streaming``: the
goals decoded from the wire, the streamer's trace, the CSV log and the servos' registers
read from the simulated memory before and after the bus closed. Family-only tests are in
``test_streamer_sim.py`` (Dynamixel) and ``feetech/test_feetech_streamer.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from drivers import CycleInfo, StopReason, Streamer
from tests.drivers._streaming import (
    DYNAMIXEL,
    FAMILIES,
    PERIOD,
    Family,
    assert_controlled_stop,
    assert_log_complete,
    assert_servos_hold_their_last_goal,
    assert_setpoints_within_limits,
    stream,
)
from trajectory import CubicHermite

pytestmark = pytest.mark.parametrize("family", FAMILIES, ids=[f.name for f in FAMILIES])


def _end_radians(family: Family, run: Any) -> np.ndarray:
    """Where every servo ended, from its Present Position register (4096 ticks a turn)."""
    ticks = np.array([s.get("present_position") for s in run.chain.servos], dtype=float)
    if family is DYNAMIXEL:
        return np.asarray(run.bus.units.radians(ticks.astype(np.int64)))
    return (ticks - 2048) * 2 * np.pi / 4096


def test_plan_stream_track_and_log(family: Family, tmp_path: Path) -> None:
    traj = family.pick_and_place()
    run = stream(family, traj, tmp_path, path_tolerance=family.path_tolerance)
    r = run.result
    assert r.ok, r.summary()
    assert r.duration >= traj.duration
    assert r.missed_deadlines == 0
    assert r.read_failures == 0
    assert np.all(r.final_error <= 0.05), r.final_error
    if family is DYNAMIXEL:
        assert run.bus.read_method == "fast sync read"
        # the simulated XM430s lag the reference by their PID; bounded per joint
        assert np.all(r.max_error < 0.1), r.max_error
        assert np.all(r.rms_error < 0.04), r.rms_error
    assert_setpoints_within_limits(run)
    assert_log_complete(run, StopReason.COMPLETED)
    assert_servos_hold_their_last_goal(run)
    # the servos ended where the trajectory ends
    end = traj.position(traj.end_time)
    assert np.all(np.abs(_end_radians(family, run) - end) < 0.05)


def test_dropped_replies_are_retried_and_complete(family: Family, tmp_path: Path) -> None:
    run = stream(family, family.sweep(), tmp_path, faults="drop=0.02", seed=3)
    r = run.result
    assert r.ok, r.summary()
    assert r.read_failures > 0
    assert r.retries > 0
    if family is DYNAMIXEL:
        lost = sum("read_failed" in run.flags(k) for k in range(len(run.rows)))
        assert lost <= 0.02 * r.cycles  # retried within the cycle, nearly always
    assert_setpoints_within_limits(run)
    assert_log_complete(run, StopReason.COMPLETED)


def test_corrupted_bytes_are_retried_and_complete(family: Family, tmp_path: Path) -> None:
    run = stream(family, family.sweep(), tmp_path, faults="corrupt=0.002", seed=5)
    r = run.result
    assert r.ok, r.summary()
    assert r.read_failures > 0
    assert_setpoints_within_limits(run)
    assert_log_complete(run, StopReason.COMPLETED)


def test_servo_silent_mid_move_stops_in_control(family: Family, tmp_path: Path) -> None:
    run = stream(family, family.sweep(), tmp_path, faults="silent=3@1.0-9")
    r = run.result
    assert r.reason is StopReason.COMMUNICATION, r.summary()
    assert family.silent_label in r.message
    assert_setpoints_within_limits(run)
    assert_controlled_stop(run)
    assert_log_complete(run, StopReason.COMMUNICATION)
    clocks = run.clocks()
    first_fail = next(clocks[k] for k in range(len(run.rows)) if "read_failed" in run.flags(k))
    stop = next(clocks[k] for k in range(len(run.rows)) if "stopping" in run.flags(k))
    assert stop - first_fail <= 0.05 + 2 * PERIOD
    # the silent servo never heard the stop; every other one holds its last goal
    others = {sid: regs for sid, regs in run.before_close.items() if sid != 3}
    last = dict(run.wire.goals)
    assert all(regs["goal_position"] == last[sid] for sid, regs in others.items())
    assert all(regs["torque_enable"] == 1 for regs in others.values())


def test_overload_stops_and_the_driver_cuts_the_faulted_servos_torque(
    family: Family, tmp_path: Path
) -> None:
    """The servos' own shutdown on the overload bit is off: the torque cut is the driver's."""
    run = stream(family, family.sweep(), tmp_path, faults="overload=2@1.0", protections=False)
    r = run.result
    assert r.reason is StopReason.HARDWARE_FAULT, r.summary()
    assert f"{family.overload_joint}: overload" in r.message
    assert_setpoints_within_limits(run)
    assert_controlled_stop(run)
    assert_log_complete(run, StopReason.HARDWARE_FAULT)
    k = next(k for k in range(len(run.rows)) if "hardware_error" in run.flags(k))
    assert "stopping" not in run.flags(k - 1)  # the fault started the stop
    # before close: only servo 2's torque is off, every goal is the last one sent
    assert_servos_hold_their_last_goal(run, torque_off=(2,))


def test_overload_with_the_servos_own_protection_is_still_named(
    family: Family, tmp_path: Path
) -> None:
    run = stream(family, family.sweep(), tmp_path, faults="overload=2@1.0")
    assert run.result.reason is StopReason.HARDWARE_FAULT, run.result.summary()
    assert run.chain.servo(2).get("torque_enable") == 0
    assert_controlled_stop(run)


def test_port_lost_mid_move(family: Family, tmp_path: Path) -> None:
    def pull(streamer: Streamer, port: Any, info: CycleInfo) -> None:
        if info.time >= 1.0:
            port.closePort()

    run = stream(family, family.sweep(), tmp_path, on_cycle=pull)
    r = run.result
    assert r.reason is StopReason.PORT_LOST, r.summary()
    assert "lost" in r.message
    assert_setpoints_within_limits(run)
    assert_log_complete(run, StopReason.PORT_LOST)
    assert "port_lost" in run.flags(len(run.rows) - 1)
    # ended at once: the last row is the cycle after the one whose callback pulled it
    times = [float(row["time"]) for row in run.rows]
    pulled = next(t for t in times if t >= 1.0)
    assert times[-1] == pytest.approx(pulled + PERIOD, abs=1e-6)
    # the servos keep the last goal that reached them, torque on (nothing could be sent)
    assert run.after_close == run.before_close
    assert all(regs["torque_enable"] == 1 for regs in run.before_close.values())


def test_every_setpoint_on_the_wire_is_clamped_for_a_trajectory_beyond_the_limits(
    family: Family, tmp_path: Path
) -> None:
    """A trajectory twice too fast and past a position limit, with the precheck off: the
    clamp must act (rows flagged 'clamped'), and the wire still stays within the limits."""
    limits = family.limits
    fast = family.sweep()
    times = fast.times / 2.0
    positions = fast.positions.copy()
    positions[1, 0] = limits.upper[0] + 0.2  # past the first joint's upper limit
    traj = CubicHermite(times, positions, fast.velocities * 2.0, joint_names=fast.joint_names)
    run = stream(family, traj, tmp_path, precheck=False, goal_time_tolerance=2.0)
    t = np.linspace(traj.start_time, traj.end_time, 2001)
    assert np.max(np.abs(traj.velocity(t)) / limits.velocity) > 1.5  # it does exceed them
    clamped = [k for k in range(len(run.rows)) if "clamped" in run.flags(k)]
    assert len(clamped) >= 10, len(clamped)
    q = run.commands()
    steps = np.abs(np.diff(q, axis=0))
    assert np.any(steps >= limits.velocity * PERIOD * (1 - 1e-9))  # the step clamp bound
    assert_setpoints_within_limits(run)
