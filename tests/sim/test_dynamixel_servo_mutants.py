"""The simulated Dynamixel X servo's device model (its memory and control loop), pinned where
mutation testing found it loose (tools/mutation.py, module ``sim_dynamixel``).

Oracles: the e-Manual's rules as ``sim.dynamixel.servo`` lists them and the control table's
units, worked out by hand (Realtime Tick in ms since boot; 0.229 rpm = 15.63 tick/s a
velocity unit; 214.577 rev/min² = 244.1 tick/s² an acceleration unit; Present PWM and
Present Current in the Goal items' units; 0.1 V a voltage unit); the motor's datasheet
figures (``MotorParams.for_model``: no-load speed, 12 V nominal). Each test drives one
:class:`SimServo` through its own API on virtual time (``t`` arguments), no chain.
"""

from __future__ import annotations

import math

import pytest

from drivers.dynamixel.control_table import HardwareError
from sim.dynamics import MotorParams
from sim.dynamixel import SimServo
from sim.faults import Faults

TICKS_PER_VELOCITY_UNIT = 0.229 * 4096 / 60  # 15.63 tick/s
TICKS_PER_ACCEL_UNIT = 214.577 * 4096 / 3600  # 244.1 tick/s²
RAD_S_PER_VELOCITY_UNIT = 0.229 * 2 * math.pi / 60


def _w(servo: SimServo, address: int, value: int, size: int, t: float) -> None:
    assert servo.write(address, value.to_bytes(size, "little", signed=value < 0), t) == 0


def _torque_on(servo: SimServo, t: float) -> None:
    _w(servo, 64, 1, 1, t)


# ------------------------------------------------------------------ Realtime Tick, reboot
def test_realtime_tick_counts_ms_since_start_and_again_since_a_reboot() -> None:
    servo = SimServo(1)
    servo.advance(1.5)
    assert abs(servo.get("realtime_tick") - 1500) <= 1
    servo.reboot(2.0)
    servo.advance(2.7)
    assert abs(servo.get("realtime_tick") - 700) <= 1


def test_a_reboot_turns_the_torque_off_and_leaves_a_resting_shaft_where_it_is() -> None:
    servo = SimServo(1, initial_position=1000)
    _torque_on(servo, 0.0)
    servo.advance(0.5)
    servo.reboot(0.5)
    assert servo.get("torque_enable") == 0
    assert servo.get("present_position") == 1000
    servo.advance(2.0)
    assert servo.get("present_position") == 1000
    assert servo.get("present_velocity") == 0


def test_registered_instruction_reads_0_after_action_and_after_a_reboot() -> None:
    servo = SimServo(1)
    assert servo.reg_write(65, b"\x01", 0.0) == 0  # LED on, registered
    assert servo.get("registered_instruction") == 1
    assert servo.action(0.1) == 0
    assert servo.get("registered_instruction") == 0
    assert servo.get("led") == 1
    assert servo.reg_write(65, b"\x00", 0.2) == 0
    servo.reboot(0.3)
    assert servo.get("registered_instruction") == 0


# ------------------------------------------------------------------ hardware errors
def test_hardware_errors_accumulate_and_read_their_fault_values() -> None:
    # Min Voltage Limit 100 (10.0 V): a sag reads 0.9 × 10.0 V = 9.0 V (90); overheating
    # reads Temperature Limit + 5 = 85 °C. The voltage bit is not in Shutdown (52), the
    # overheating bit is: both stay latched
    servo = SimServo(1)
    _w(servo, 34, 100, 2, 0.0)
    servo.start(0.0, Faults.parse("voltage=1@0.5-1.0,overheat=1@1.5-2.0"))
    servo.advance(0.7)
    assert servo.get("present_input_voltage") == 90
    assert servo.hardware_error == HardwareError.INPUT_VOLTAGE
    servo.advance(1.7)
    assert servo.get("present_temperature") == 85
    assert servo.hardware_error == HardwareError.INPUT_VOLTAGE | HardwareError.OVERHEATING


# ------------------------------------------------------------------ the modes
def _pwm_mode(pwm_limit: int, faults: str = "") -> SimServo:
    servo = SimServo(1)
    _w(servo, 11, 16, 1, 0.0)  # PWM (voltage control) mode
    _w(servo, 36, pwm_limit, 2, 0.0)
    _w(servo, 34, 100, 2, 0.0)  # Min Voltage Limit 10.0 V: a sag is 9.0 V
    servo.start(0.0, Faults.parse(faults))
    _torque_on(servo, 0.0)
    _w(servo, 100, pwm_limit, 2, 0.0)  # Goal PWM at the limit
    return servo


def test_pwm_mode_runs_at_the_goal_duty_and_a_voltage_sag_scales_it() -> None:
    # Goal PWM 700 of 885: duty 0.79 of the 12 V nominal, so about 0.79 × the no-load speed
    # (less a little friction); with the supply sagging to 9.0 V at most 0.75 × that duty
    # is available: the speed drops to 0.75 of it
    w0 = MotorParams.for_model(SimServo(1).model).no_load_speed
    free = _pwm_mode(700)
    free.advance(2.0)
    assert free.get("present_pwm") == 700
    speed = free.get("present_velocity") * RAD_S_PER_VELOCITY_UNIT
    assert speed == pytest.approx(700 / 885 * w0, rel=0.05)
    sag = _pwm_mode(700, "voltage=1@0.0-10.0")
    sag.advance(2.0)
    assert sag.get("present_pwm") == pytest.approx(0.75 * 700, abs=2)
    ratio = sag.get("present_velocity") / free.get("present_velocity")
    assert ratio == pytest.approx(0.75, abs=0.03)


def test_current_mode_drives_the_goal_current() -> None:
    # current (torque) control: while the output is not saturated Present Current follows
    # Goal Current (2.69 mA units); a free shaft accelerates in its direction (0.27 A is
    # 0.48 N·m: in 5 ms the shaft reaches about 1.2 rad/s, a quarter of its no-load speed)
    servo = SimServo(1)
    _w(servo, 11, 0, 1, 0.0)
    _torque_on(servo, 0.0)
    _w(servo, 102, 100, 2, 0.0)
    servo.advance(0.005)
    assert servo.get("present_current") == pytest.approx(100, abs=1)
    assert servo.get("present_velocity") > 0
    _w(servo, 102, -100, 2, 0.005)
    servo.advance(0.008)
    assert servo.get("present_current") == pytest.approx(-100, abs=1)


def test_an_expired_watchdog_stops_a_velocity_mode_servo_for_good() -> None:
    # velocity mode at 50 units; Bus Watchdog 5 × 20 ms = 100 ms with no traffic: it stops
    # and stays where it stopped (the register reads 0xFF, -1)
    servo = SimServo(1)
    _w(servo, 11, 1, 1, 0.0)
    _torque_on(servo, 0.0)
    _w(servo, 98, 5, 1, 0.0)
    _w(servo, 104, 50, 4, 0.0)
    servo.advance(0.09)
    assert servo.get("present_velocity") == pytest.approx(50, abs=2)
    servo.advance(0.5)
    assert servo.get("bus_watchdog") == -1
    assert servo.get("present_velocity") == 0
    stopped = servo.get("present_position")
    servo.advance(10.5)
    assert abs(servo.get("present_position") - stopped) <= 1


def test_torque_on_keeps_the_turns_in_extended_position_mode() -> None:
    # e-Manual: only position mode (3) brings Present Position within one turn at torque on
    servo = SimServo(1, initial_position=2048 + 2 * 4096 + 100)
    _w(servo, 11, 4, 1, 0.0)
    _torque_on(servo, 0.0)
    assert servo.get("present_position") == 2048 + 2 * 4096 + 100
    assert servo.get("goal_position") == 2048 + 2 * 4096 + 100


# ------------------------------------------------------------------ Bus Watchdog
def test_the_watchdog_counts_from_torque_on() -> None:
    # armed (10 × 20 ms = 200 ms) with the torque off at 0 s; torque on at 1 s: it expires
    # at 1.2 s, not at once
    servo = SimServo(1)
    _w(servo, 98, 10, 1, 0.0)
    servo.advance(1.0)
    _torque_on(servo, 1.0)
    servo.advance(1.15)
    assert servo.get("bus_watchdog") == 10
    servo.advance(1.25)
    assert servo.get("bus_watchdog") == -1


def test_each_instruction_heard_feeds_the_watchdog() -> None:
    servo = SimServo(1)
    _torque_on(servo, 0.0)
    _w(servo, 98, 10, 1, 0.0)  # 200 ms
    for t in (0.15, 0.3, 0.45):
        servo.heard(t)
    servo.advance(0.6)
    assert servo.get("bus_watchdog") == 10
    servo.advance(0.7)
    assert servo.get("bus_watchdog") == -1


# ------------------------------------------------------------------ the profile's start
def test_one_write_of_the_whole_goal_block_moves_the_servo() -> None:
    # Goal PWM, Goal Current, Goal Velocity, Profile Acceleration and Velocity, Goal
    # Position (100-119) in one WRITE: no profile limits, the servo steps to 3072
    servo = SimServo(1)
    _torque_on(servo, 0.0)
    block = (
        (885).to_bytes(2, "little")
        + (1193).to_bytes(2, "little")
        + bytes(12)
        + (3072).to_bytes(4, "little")
    )
    assert servo.write(100, block, 0.0) == 0
    servo.advance(1.0)
    assert abs(servo.get("present_position") - 3072) <= 2


def test_a_profile_starts_at_the_present_position_with_a_homing_offset() -> None:
    # shaft at tick 1000, Homing Offset 500: Present Position 1500. A move to 1600 at
    # Profile Velocity 10 (156.3 tick/s, no acceleration limit) is at 1500 + 50 after 0.32 s
    servo = SimServo(1, initial_position=1000)
    _w(servo, 20, 500, 4, 0.0)
    assert servo.get("present_position") == 1500
    _torque_on(servo, 0.0)
    _w(servo, 112, 10, 4, 0.0)
    _w(servo, 116, 1600, 4, 0.0)
    servo.advance(0.32)
    want = 1500 + 0.32 * 10 * TICKS_PER_VELOCITY_UNIT
    assert servo.get("position_trajectory") == pytest.approx(want, abs=1)


def test_a_goal_mid_move_continues_at_the_present_velocity() -> None:
    # Profile Velocity 50 (781.6 tick/s), Profile Acceleration 20 (4883 tick/s², a 0.16 s
    # ramp): cruising at 0.5 s, a new goal further on keeps the velocity reference where it
    # is (e-Manual: the profile starts from the present velocity)
    servo = SimServo(1, initial_position=0)
    _torque_on(servo, 0.0)
    _w(servo, 108, 20, 4, 0.0)
    _w(servo, 112, 50, 4, 0.0)
    _w(servo, 116, 4000, 4, 0.0)
    servo.advance(0.5)
    _w(servo, 116, 4095, 4, 0.5)
    servo.advance(0.502)
    assert servo.get("velocity_trajectory") == pytest.approx(50, abs=3)


def test_registered_instruction_stays_0_when_the_present_values_are_refreshed() -> None:
    # a read of the RAM block 64-146 covers the present values (refreshed) and Registered
    # Instruction (69): after ACTION and after a reboot nothing is registered
    servo = SimServo(1)
    assert servo.reg_write(65, b"\x01", 0.0) == 0
    assert servo.read(64, 83, 0.05)[1][69 - 64] == 1
    assert servo.action(0.1) == 0
    assert servo.read(64, 83, 0.15)[1][69 - 64] == 0
    assert servo.reg_write(65, b"\x00", 0.2) == 0
    servo.reboot(0.3)
    assert servo.read(64, 83, 1.0)[1][69 - 64] == 0
