"""The motion of a simulated Dynamixel: control loop, present values, hardware errors.

Functions of a :class:`~sim.dynamixel.servo.SimServo` (the servo keeps the state): one
control step (:func:`step`, the watchdog expiry, the mode's reference and the motor model of
:mod:`sim.dynamics`), skipping quiet stretches in one jump (:func:`quiescent`,
:func:`skip_to`), the Present values written into memory (:func:`refresh`), and the
hardware checks that latch error bits (:func:`check_hardware`). The rules are listed in
:mod:`sim.dynamixel.servo`.
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING

from drivers.dynamixel.control_table import DriveMode, HardwareError, MovingStatus, OperatingMode
from drivers.dynamixel.units import POSITION_CENTER, VELOCITY_TICKS
from sim.dynamics import hold_profile, velocity_profile
from sim.dynamixel.registers import POSITION_MODE_VALUES, WATCHDOG_TRIPPED_BYTE

if TYPE_CHECKING:
    from sim.dynamixel.servo import SimServo

__all__ = ["Controls", "check_hardware", "quiescent", "refresh", "skip_to", "step"]

_IN_POSITION_TICKS = 2
_PRESENT = struct.Struct("<HBBhhiiiiHB")  # addresses 120-146, the same on every X model
_MS_ONGOING = int(MovingStatus.PROFILE_ONGOING)
_MS_IN_POSITION = int(MovingStatus.IN_POSITION)
_MS_FOLLOWING = int(MovingStatus.FOLLOWING_ERROR)
_HW_VOLTAGE = int(HardwareError.INPUT_VOLTAGE)
_HW_OVERHEAT = int(HardwareError.OVERHEATING)
_HW_OVERLOAD = int(HardwareError.OVERLOAD)
_I32_MIN, _I32_MAX = -(2**31), 2**31 - 1


def quiescent(servo: SimServo) -> bool:
    m = servo.motor
    if m.velocity != 0.0 or m.blocked or servo._fault_kinds:
        return False
    mem = servo.memory
    if mem[64] != 1:
        return True
    prof = servo._profile
    if mem[11] not in POSITION_MODE_VALUES or not servo._t >= prof.end_time:
        return False
    ctl = servo._ctl or servo._controls()
    wn = ctl.wn
    err = (prof.p_end - POSITION_CENTER - ctl.homing) * ctl.sign * servo._tick - m.position
    p = servo.params
    return abs(p.inertia * wn * wn * err) <= p.coulomb_friction


def skip_to(servo: SimServo, t: float) -> None:
    dt = servo.params.step
    # advance() only calls this when one more step fits, so take at least one
    n = max(1, math.floor((t + 1e-12 - servo._t) / dt))
    wd = watchdog_deadline(servo)
    t_new = servo._t + n * dt
    if wd is not None and wd < t_new:
        # step normally around the watchdog expiry
        k = max(1, math.floor((wd - servo._t) / dt))
        coast_thermal(servo, k * dt)
        servo._t += k * dt
        step(servo, servo._t + dt, dt)
        return
    coast_thermal(servo, n * dt)
    servo._t = t_new


def coast_thermal(servo: SimServo, span: float) -> None:
    m, p = servo.motor, servo.params
    if servo._overload_load:
        excess = abs(m.current) / p.stall_current - servo.overload_threshold
        servo._overload_load = max(0.0, servo._overload_load + span * excess)
    heat = m.current * m.current * p.winding_resistance
    t_eq = p.ambient_temperature + heat * p.thermal_resistance
    m.temperature = t_eq + (m.temperature - t_eq) * math.exp(-span / p.thermal_time_constant)


def watchdog_deadline(servo: SimServo) -> float | None:
    wd = servo.memory[98]
    if 1 <= wd <= 127 and servo.torque_enabled:
        return servo._last_heard + wd * 0.02
    return None


def step(servo: SimServo, t: float, dt: float) -> None:
    servo._t = t
    m = servo.motor
    kinds = servo._fault_kinds
    if kinds:
        m.blocked = servo._fault("stall", t)
    # watchdog
    wd = watchdog_deadline(servo)
    if wd is not None and t >= wd:
        servo.memory[98] = WATCHDOG_TRIPPED_BYTE
        if servo._mode == OperatingMode.VELOCITY:
            servo._profile = velocity_profile(t, servo.present_ticks(), 0.0, 0.0, math.inf)
        else:
            servo._profile = hold_profile(t, servo.present_ticks())
    ctl = servo._ctl or servo._controls()
    mode = ctl.mode
    u_max = ctl.u_max
    if kinds and "voltage" in kinds:
        u_max *= supply_voltage(servo, t) / servo.params.supply_voltage
    if not servo.memory[64]:
        m.step(dt, 0, 0.0, 0.0, 0.0, u_max, ctl.torque_limit)
    elif mode in POSITION_MODE_VALUES:
        ref_p, ref_v, _ = servo._profile.state(t)
        m.step(
            dt,
            1,
            (ref_p - POSITION_CENTER - ctl.homing) * ctl.sign * servo._tick,
            ref_v * ctl.sign * servo._tick,
            ctl.wn,
            u_max,
            ctl.position_torque_limit,
        )
    elif mode == OperatingMode.VELOCITY:
        _, ref_v, _ = servo._profile.state(t)
        m.step(dt, 2, 0.0, ref_v * ctl.sign * servo._tick, 0.0, u_max, ctl.torque_limit)
    elif mode == OperatingMode.PWM:
        m.step(dt, 3, ctl.goal_duty, 0.0, 0.0, u_max, ctl.torque_limit)
    else:  # current mode
        m.step(dt, 4, ctl.goal_torque, 0.0, 0.0, u_max, ctl.torque_limit)
    small = abs(m.velocity) < 1e-4 and abs(m.torque) <= servo.params.coulomb_friction
    if small and not m.blocked:
        m.velocity = 0.0
    check_hardware(servo, t, dt, ctl)


def current_unit(servo: SimServo) -> float:
    return servo.model.current_unit if servo.model.current_unit is not None else 1e-3


def supply_voltage(servo: SimServo, t: float) -> float:
    if servo._fault("voltage", t):
        return 0.9 * servo._u("min_voltage_limit") * 0.1
    return servo.params.supply_voltage


def temperature(servo: SimServo, t: float) -> float:
    if servo._fault("overheat", t):
        return servo._u("temperature_limit") + 5.0
    return servo.motor.temperature


def check_hardware(servo: SimServo, t: float, dt: float, ctl: Controls) -> None:
    m = servo.motor
    bits = 0
    kinds = servo._fault_kinds
    v = (supply_voltage(servo, t) if kinds else servo.params.supply_voltage) * 10.0
    if v < ctl.min_voltage or v > ctl.max_voltage:
        bits |= _HW_VOLTAGE
    temp = temperature(servo, t) if kinds else m.temperature
    if temp > ctl.temperature_limit:
        bits |= _HW_OVERHEAT
    load = servo._overload_load + dt * (
        abs(m.current) * ctl.overload_gain - servo.overload_threshold
    )
    servo._overload_load = load if load > 0.0 else 0.0
    if load >= servo.overload_capacity:
        bits |= _HW_OVERLOAD
    if "overload" in kinds:
        for onset in servo._faults.onsets("overload", servo.uid):
            if onset <= t - servo.fault_epoch and onset not in servo._onsets_done:
                servo._onsets_done.add(onset)
                bits |= _HW_OVERLOAD
    if bits:
        raise_hardware(servo, bits)


def raise_hardware(servo: SimServo, bits: int) -> None:
    if servo.memory[70] & bits == bits:
        return
    servo.memory[70] |= bits
    if servo.memory[70] & servo.memory[63]:
        servo._shutdown = True
        if servo.memory[64]:
            servo.memory[64] = 0
            servo._profile = hold_profile(servo._t, servo.present_ticks())


def refresh(servo: SimServo) -> None:
    t = servo._t
    m = servo.motor
    mem = servo.memory
    ctl = servo._ctl or servo._controls()
    sign = ctl.sign
    tick = servo._tick
    torque = mem[64] == 1
    pos = round(sign * m.position / tick + POSITION_CENTER + ctl.homing)
    pos = _I32_MIN if pos < _I32_MIN else _I32_MAX if pos > _I32_MAX else pos
    vel = round(sign * m.velocity / tick / VELOCITY_TICKS)
    vel = _I32_MIN if vel < _I32_MIN else _I32_MAX if vel > _I32_MAX else vel
    prof = servo._profile
    ongoing = torque and t < prof.end_time
    unit = servo.model.current_unit
    if unit is not None:
        load = round(sign * m.current / unit)
    else:
        load = round(sign * m.torque / servo.params.stall_torque * 1000.0)
    moving = ongoing or abs(vel) > servo._u("moving_threshold")
    status = prof.kind << 4
    if ongoing:
        status |= _MS_ONGOING
    elif torque and ctl.mode in POSITION_MODE_VALUES:
        goal = servo._u("goal_position")
        status |= _MS_IN_POSITION if abs(goal - pos) <= _IN_POSITION_TICKS else _MS_FOLLOWING
    kinds = servo._fault_kinds
    volts = supply_voltage(servo, t) if kinds else servo.params.supply_voltage
    temp = temperature(servo, t) if kinds else m.temperature
    pwm = round(sign * m.duty * 885.0)
    pwm = -885 if pwm < -885 else 885 if pwm > 885 else pwm
    load = -32768 if load < -32768 else 32767 if load > 32767 else load
    volts10 = round(volts * 10.0)
    volts10 = 0 if volts10 < 0 else 65535 if volts10 > 65535 else volts10
    celsius = round(temp)
    celsius = 0 if celsius < 0 else 255 if celsius > 255 else celsius
    if torque:
        ref_p, ref_v, _ = prof.state(t)
        vtraj = round(ref_v / VELOCITY_TICKS)
        vtraj = _I32_MIN if vtraj < _I32_MIN else _I32_MAX if vtraj > _I32_MAX else vtraj
        ptraj = round(ref_p)
        ptraj = _I32_MIN if ptraj < _I32_MIN else _I32_MAX if ptraj > _I32_MAX else ptraj
    else:
        vtraj, ptraj = 0, pos
    _PRESENT.pack_into(
        mem,
        120,
        int((t - servo._boot_t) * 1000.0) % 32768,
        1 if moving else 0,
        status,
        pwm,
        load,
        vel,
        pos,
        vtraj,
        ptraj,
        volts10,
        celsius,
    )
    mem[69] = 1 if servo._registered is not None else 0


class Controls:
    """Register values the control loop reads every step, decoded once per write."""

    __slots__ = (
        "goal_duty",
        "goal_torque",
        "homing",
        "inv_stall_current",
        "max_voltage",
        "min_voltage",
        "mode",
        "overload_gain",
        "position_torque_limit",
        "sign",
        "temperature_limit",
        "torque_limit",
        "u_max",
        "wn",
    )

    def __init__(self, servo: SimServo) -> None:
        u = servo._u
        items = servo._items
        p = servo.params
        self.sign = -1.0 if servo.memory[10] & int(DriveMode.REVERSE) else 1.0
        self.homing = float(u("homing_offset"))
        self.mode = servo.memory[11]
        kp = u("position_p_gain")
        kp0 = items["position_p_gain"].default or 1
        self.wn = 2.0 * math.pi * p.bandwidth * math.sqrt(max(kp, 0) / kp0)
        # PWM Limit caps the output in every mode; Goal PWM caps it too outside PWM mode
        cap = u("pwm_limit")
        if self.mode != OperatingMode.PWM:
            cap = min(cap, abs(u("goal_pwm")))
        self.u_max = cap / 885.0 * p.supply_voltage / p.nominal_voltage
        unit = current_unit(servo)
        self.torque_limit = math.inf
        if "current_limit" in items:
            self.torque_limit = u("current_limit") * unit * p.torque_constant
        self.position_torque_limit = self.torque_limit
        self.goal_torque = 0.0
        if "goal_current" in items:
            self.goal_torque = u("goal_current") * unit * p.torque_constant * self.sign
            if self.mode == OperatingMode.CURRENT_BASED_POSITION:
                self.position_torque_limit = min(self.torque_limit, abs(self.goal_torque))
        self.goal_duty = u("goal_pwm") / 885.0 * self.sign
        self.min_voltage = u("min_voltage_limit")
        self.max_voltage = u("max_voltage_limit")
        self.temperature_limit = u("temperature_limit")
        self.inv_stall_current = 1.0 / p.stall_current
        # current-based position with Goal Current below stall: the output is capped by
        # design and never reaches the motor's maximum, so no overload builds up (a gripper
        # holding an object at its current limit can hold it indefinitely)
        capped = (
            self.mode == OperatingMode.CURRENT_BASED_POSITION
            and self.position_torque_limit < p.stall_torque * (1.0 - 1e-9)
        )
        self.overload_gain = 0.0 if capped else self.inv_stall_current
