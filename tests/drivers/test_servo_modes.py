"""Operating modes, current-limited grippers and dual-servo joints: the real driver and
streamer against the simulated chain (virtual time)."""

from __future__ import annotations

import numpy as np
import pytest

import trajectory as tj
from drivers import DynamixelBus, StopReason, StreamResult
from drivers.dynamixel.control_table import DriveMode, HardwareError
from drivers.errors import ChainMismatch
from sim.arm import SimulatedArm, replay
from trajectory.config import parse_config
from trajectory.errors import InvalidInput


def _joint(name, model, **extra):
    base = {
        "name": name,
        "model": model,
        "min": -1.5,
        "max": 1.5,
        "max_velocity": 2.0,
        "max_acceleration": 6.0,
    }
    return {**base, **extra}


def koch(mode: str = "current_based_position", **gripper):
    return parse_config(
        {
            "robot": {"name": "koch"},
            "joints": [
                _joint("elbow", "XL430-W250", id=1),
                _joint("gripper", "XL330-M288", id=2, operating_mode=mode, **gripper),
            ],
        }
    )


def close_gripper(config):
    return tj.plan([[0.0, 0.0], [0.3, -1.2]], config.limits, joint_names=config.joint_names)


# an object between the fingers: the gripper is blocked from t = 0.5 s on
OBJECT = "stall=2@0.5-1000"


def test_gripper_closing_on_an_object_stalls_at_its_current_limit_and_holds() -> None:
    config = koch(current_limit=0.3)
    traj = close_gripper(config)
    arm = SimulatedArm(config, faults=OBJECT)
    result = arm.replay(traj, rate=100)
    assert result.reason is StopReason.COMPLETED, result.message
    assert result.holding == (False, True)
    servo = arm.chain.servo(2)
    assert servo.hardware_error == 0  # no overload at 0.3 A of a 1.47 A stall current
    assert abs(servo.motor.current) == pytest.approx(0.3, rel=0.05)
    assert arm.positions()[1] > -1.0  # it stopped on the object, short of the goal
    assert "gripper (holding)" in result.summary()


def test_the_same_gripper_in_position_mode_overloads_on_the_object() -> None:
    config = koch(mode="position")
    result = replay(close_gripper(config), config, faults=OBJECT, rate=100)
    assert result.reason is StopReason.HARDWARE_FAULT
    assert "overload" in result.message
    assert not any(result.holding)


def test_without_a_current_limit_the_servos_own_limit_is_the_cap() -> None:
    config = koch()
    arm = SimulatedArm(config)
    with arm.bus() as bus:
        servo = arm.chain.servo(2)
        assert servo.get("operating_mode") == 5
        assert servo.get("goal_current") == servo.get("current_limit") == 1750
    assert bus._hold_current[1] == pytest.approx(1.75)


def test_current_limit_is_written_to_the_servo() -> None:
    arm = SimulatedArm(koch(current_limit=0.25))
    with arm.bus():
        servo = arm.chain.servo(2)
        assert (servo.get("current_limit"), servo.get("goal_current")) == (250, 250)


def test_a_model_without_the_mode_is_refused_before_any_io() -> None:
    config = parse_config(
        {
            "robot": {"name": "x"},
            "joints": [_joint("g", "XL430-W250", id=1, operating_mode="current_based_position")],
        }
    )
    with pytest.raises(InvalidInput, match="XL430-W250 has no current_based_position mode"):
        DynamixelBus(config, port="/dev/null")


def test_current_limit_beyond_the_model_is_refused() -> None:
    with pytest.raises(InvalidInput, match=r"current_limit 5.0 A is outside the XL330-M288"):
        DynamixelBus(koch(current_limit=5.0), port="/dev/null")


def test_extended_position_mode_turns_past_one_revolution() -> None:
    config = parse_config(
        {
            "robot": {"name": "roll"},
            "joints": [
                _joint(
                    "wrist_roll",
                    "XM430-W350",
                    id=6,
                    operating_mode="extended_position",
                    min=-8.0,
                    max=8.0,
                )
            ],
        }
    )
    traj = tj.plan([[0.0], [5.0]], config.limits, joint_names=config.joint_names)
    arm = SimulatedArm(config)
    result = arm.replay(traj, rate=100)
    assert result.ok, result.message
    assert arm.positions()[0] == pytest.approx(5.0, abs=0.02)
    assert arm.chain.servo(6).get("present_position") > 4095  # beyond one turn of ticks


# ---------------------------------------------------------------------- dual servo
def wx_shoulder(**extra):
    return parse_config(
        {
            "robot": {"name": "wx"},
            "joints": [
                _joint("waist", "XM430-W350", id=1),
                _joint("shoulder", "XM430-W350", ids=[2, 3], shadow_reverse=True, **extra),
            ],
        }
    )


def test_dual_servo_joint_moves_both_servos_mirrored() -> None:
    config = wx_shoulder()
    traj = tj.plan([[0.0, 0.0], [0.5, 0.8]], config.limits, joint_names=config.joint_names)
    arm = SimulatedArm(config)
    result = arm.replay(traj, rate=100)
    assert result.ok, result.message
    primary, shadow = arm.chain.servo(2), arm.chain.servo(3)
    assert shadow.get("secondary_id") == 2
    assert shadow.get("drive_mode") & DriveMode.REVERSE
    assert primary.motor.position == pytest.approx(0.8, abs=0.02)
    assert shadow.motor.position == pytest.approx(-0.8, abs=0.02)  # mounted the other way
    assert arm.positions()[1] == pytest.approx(0.8, abs=0.02)


def test_a_shadow_that_disagrees_with_its_primary_is_a_fault() -> None:
    # only the shadow is blocked (a slipping horn): the primary moves on without it
    result = _shoulder_fault([0.5, 1.2], faults="stall=3@0.3-1000")
    assert "shoulder" in result.message
    assert "disagree" in result.message


def test_a_missing_shadow_is_named_at_connect() -> None:
    config = wx_shoulder()
    arm = SimulatedArm(wx_shoulder())
    arm.chain.servo(3).set("id", 9)  # the shadow answers to another ID
    with pytest.raises(ChainMismatch, match=r"missing ID 3 \(shoulder shadow\)"), arm.bus():
        pass
    assert config.joint("shoulder").servo_ids == (2, 3)


def test_shadow_hardware_errors_count_as_the_joints() -> None:
    result = _shoulder_fault([0.2, 0.3], faults="overload=3@0.2")
    assert "shoulder: overload" in result.message
    assert HardwareError.OVERLOAD.message == "overload"
    assert np.isfinite(result.final_error).all()


def _shoulder_fault(goal: list[float], *, faults: str) -> StreamResult:
    """Replay a move from rest to ``goal`` on the WX shoulder under ``faults``: a fault stop."""
    config = wx_shoulder()
    traj = tj.plan([[0.0, 0.0], goal], config.limits, joint_names=config.joint_names)
    result = replay(traj, config, faults=faults, rate=100)
    assert result.reason is StopReason.HARDWARE_FAULT
    return result
