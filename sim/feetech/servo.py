"""One simulated Feetech STS servo: control-table memory, EEPROM lock, motion, protections.

The memory layout, ranges, sign bits and defaults come from
:mod:`drivers.feetech.control_table`; the motor from :mod:`sim.dynamics`. The instruction
semantics of the bus are in :mod:`sim.feetech.instructions`. Choices where the sources
are silent or disagree (each a parameter or a documented rule, to be checked on hardware):

Writes and reads
    STS has no instruction or range error numbers: a write to a read-only or reserved byte
    is dropped byte by byte, a value outside an item's range is clipped into it
    (unconfirmed), a READ past the table reads zeros. What a write of ``(address, length)``
    touches is worked out once per servo (:mod:`sim.feetech.memory`), and a read refreshes
    only the present values it covers.
EEPROM and Lock (55)
    An EEPROM write takes effect at once; it survives :meth:`StsServo.power_cycle` only
    when Lock was 0 (juxitech). Lock is 1 after power-up. ID and baud rate changes apply
    after the status reply.
Motion (position mode 0)
    A write of Acceleration, Goal Position or Goal Speed (the SDK writes the three in one
    packet) plans a trapezoid from the planner's own reference (position and speed; the
    present position after torque on) to the goal:
    ``|v| <= goal_speed × speed_unit``, ``|a| <= acceleration × 100 step/s²``, 0 = "as fast
    as possible" (no limit of the planner; the motor still saturates). The goal is clipped
    to [Min, Max Angle Limit] unless both are 0 (multi-turn). Torque on holds where the
    servo is. The speed unit is :data:`~drivers.feetech.control_table.SPEED_UNIT_STEPS`
    (50 step/s, the official SDK's reading) unless ``speed_unit`` says otherwise.
Positions
    ``Present Position = shaft − Homing Offset``, brought into 0..4095 unless Phase bit 4
    (multi-turn feedback) is set; the planner works in that frame, so a goal across 0/4095
    goes the long way round, as the single-turn firmware does.
Protections (the unload condition, 19)
    Overload: |torque| above Overload Torque (36) for Protection Time (35). Over-current:
    |current| above Protection Current (28) for Over-current Time (38). Voltage outside
    [Min, Max Voltage], temperature above Max Temperature. A bit in Unload Condition turns
    torque off; an overload not in it limits the torque to Protective Torque (34). Overload
    and over-current latch until RESET or a power cycle; the others follow the condition.
    Every status carries these bits (Status, 65) in its ERR byte.
Timing
    ``return_delay``: seconds before a servo answers, or None for Return Delay (7) × 2 µs
    (LeRobot's reading; another source calls the register non-functional).

Examples
--------
>>> servo = StsServo(1, initial_position=1000)
>>> servo.get("model_number"), servo.get("present_position"), servo.get("lock")
(777, 1000, 1)
>>> _ = servo.write(40, b"\\x01", 0.0)                       # torque on
>>> _ = servo.write(42, (2048).to_bytes(2, "little"), 0.0)    # goal, no speed limit
>>> servo.advance(2.0)
>>> abs(servo.get("present_position") - 2048) <= 2, servo.get("moving")
(True, 0)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from drivers.feetech.control_table import (
    ACCEL_UNIT_STEPS,
    BAUD_RATES,
    EEPROM_END,
    MODELS,
    SPEED_UNIT_STEPS,
    Access,
    ErrorBit,
    Phase,
    ServoModel,
)
from sim._servo_base import FaultSubject, servo_model
from sim.dynamics import Motor, MotorParams, Profile, hold_profile, velocity_based_profile
from sim.errors import SimConfigError
from sim.faults import Faults
from sim.feetech.memory import WritePlan, apply_write, codec, compile_write, value_at

__all__ = ["StsServo", "sts_motor_params"]

# register addresses (every STS model shares the STS3215 layout; the servo checks)
_STS = MODELS["STS3215"]
_ACCELERATION = _STS["acceleration"].address
_GOAL_POSITION = _STS["goal_position"].address
_GOAL_SPEED = _STS["goal_speed"].address
_MAX_ANGLE_LIMIT = _STS["max_angle_limit"].address
_MIN_ANGLE_LIMIT = _STS["min_angle_limit"].address
_PROTECTION_CURRENT = _STS["protection_current"].address
_TORQUE_LIMIT = _STS["torque_limit"].address
_GOAL_SIGN = codec(_STS["goal_position"])[1]
_SPEED_SIGN = codec(_STS["goal_speed"])[1]
_HOMING_SIGN = codec(_STS["homing_offset"])[1]
_BAUD_RATE = _STS["baud_rate"].address
_FIRMWARE_MAJOR = _STS["firmware_major"].address
_FIRMWARE_MINOR = _STS["firmware_minor"].address
_HOMING_OFFSET = _STS["homing_offset"].address
_ID = _STS["id"].address
_LOCK = _STS["lock"].address
_MAX_TEMPERATURE = _STS["max_temperature"].address
_MAX_VOLTAGE = _STS["max_voltage"].address
_MIN_VOLTAGE = _STS["min_voltage"].address
_OPERATING_MODE = _STS["operating_mode"].address
_OVERCURRENT_TIME = _STS["overcurrent_time"].address
_OVERLOAD_TORQUE = _STS["overload_torque"].address
_PHASE = _STS["phase"].address
_POSITION_P = _STS["position_p"].address
_PROTECTION_TIME = _STS["protection_time"].address
_PROTECTIVE_TORQUE = _STS["protective_torque"].address
_RETURN_DELAY = _STS["return_delay"].address
_STATUS = _STS["status"].address
_STATUS_RETURN_LEVEL = _STS["status_return_level"].address
_TORQUE_ENABLE = _STS["torque_enable"].address
_UNLOAD_CONDITION = _STS["unload_condition"].address
_LATCHED = int(ErrorBit.OVERLOAD | ErrorBit.OVERCURRENT)
_OVERLOAD = int(ErrorBit.OVERLOAD)
_OVERCURRENT = int(ErrorBit.OVERCURRENT)
_OVERHEAT = int(ErrorBit.OVERHEAT)
_VOLTAGE = int(ErrorBit.VOLTAGE)
_MULTI_TURN = int(Phase.MULTI_TURN_FEEDBACK)
#: How a read refreshes one present value: (address, size, sign, min, max, its value now).
_Refresh = tuple[int, int, int, int, int, "Callable[[], int]"]
#: The registers the servo itself updates: refreshed from the motor before a read covers them.
_PRESENT_NAMES = (
    "present_position",
    "present_speed",
    "present_load",
    "present_voltage",
    "present_temperature",
    "registered",
    "moving",
    "present_current",
)


def sts_motor_params(model: ServoModel, **overrides: float) -> MotorParams:
    """Motor parameters of an STS servo: datasheet speed/torque/current, estimated loop.

    The inertia (5e-4 kg·m², gear train plus a light link) and the 8 Hz loop bandwidth are
    estimates, not measurements; keywords override any field.
    """
    values: dict[str, float] = {
        "no_load_speed": model.no_load_speed,
        "stall_torque": model.stall_torque,
        "stall_current": model.stall_current,
        "nominal_voltage": model.nominal_voltage,
        "supply_voltage": model.nominal_voltage,
        "inertia": 5e-4,
        "bandwidth": 8.0,
        "viscous_friction": 0.01 * model.stall_torque / model.no_load_speed,
        "coulomb_friction": 0.001 * model.stall_torque,
    }
    values.update(overrides)
    return MotorParams(**values)


class StsServo(FaultSubject):
    """One simulated STS servo.

    Parameters
    ----------
    servo_id : int
        ID (0-253); also the servo's identity for faults and random streams.
    model : str or ServoModel
        Default ``"STS3215"``.
    baudrate : int, optional
        Bit/s for the Baud Rate register (default: its factory code, 1 Mbps).
    initial_position : float
        Shaft position in steps (2048 = 0 rad).
    return_delay : float or None
        Seconds before each reply; None = Return Delay (7) × 2 µs.
    speed_unit : float
        step/s per speed unit (default 50, see the module notes).
    firmware : tuple of int, optional
        (major, minor) firmware to report (default the model's).
    phase : int, optional
        Initial Phase (18) register (e.g. ``0x10``: multi-turn feedback set, as some
        servos ship).
    motor : MotorParams, optional
        Default :func:`sts_motor_params`.
    baud_rates : Mapping[int, int]
        Baud Rate code -> bit/s (default the official SDK's
        :data:`~drivers.feetech.control_table.BAUD_RATES`; LeRobot's
        :data:`~drivers.feetech.control_table.LEROBOT_BAUD_RATES` differs on 5-7).
    """

    def __init__(
        self,
        servo_id: int,
        model: str | ServoModel = "STS3215",
        *,
        baudrate: int | None = None,
        initial_position: float = 2048.0,
        return_delay: float | None = None,
        speed_unit: float = SPEED_UNIT_STEPS,
        firmware: tuple[int, int] | None = None,
        phase: int | None = None,
        motor: MotorParams | None = None,
        baud_rates: Mapping[int, int] = BAUD_RATES,
    ) -> None:
        model = servo_model(MODELS, model, servo_id, max_id=_STS["id"].max, family="Feetech ")
        if not (math.isfinite(initial_position) and speed_unit > 0.0):
            raise SimConfigError(
                f"servo {servo_id}: initial_position and speed_unit must be finite"
            )
        if return_delay is not None and not return_delay >= 0.0:
            raise SimConfigError(
                f"servo {servo_id}: return_delay must be >= 0 s or None", argument="return_delay"
            )
        moved = [n for n, it in _STS.items.items() if model.items.get(n, it).address != it.address]
        if moved:
            raise SimConfigError(
                f"servo {servo_id}: {model.name} lays out {', '.join(moved)} unlike the "
                "STS3215; the simulated servo needs the STS3215 layout",
                argument="model",
            )
        self.model = model
        self.uid = servo_id
        self._items = model.items
        self._present_items = tuple(model.items[name] for name in _PRESENT_NAMES)
        self._unit = model.position_unit
        # compiled register access per (address, length) / (lo, hi) (sim.feetech.memory)
        self._write_plans: dict[tuple[int, int], WritePlan] = {}
        self._refresh_plans: dict[tuple[int, int], tuple[_Refresh, ...]] = {}
        self._wn_of = (-1, 0.0)  # (Position P it was computed for, loop frequency rad/s)
        self.speed_unit = float(speed_unit)
        self.baud_rates = dict(baud_rates)
        self.return_delay_override = return_delay
        self.params = motor if motor is not None else sts_motor_params(model)
        self.memory = bytearray(model.table_size)
        for item in self._items.values():
            self.memory[item.address : item.end] = item.encode(item.default)
        self.set("id", servo_id)
        if firmware is not None:
            self.set("firmware_major", firmware[0])
            self.set("firmware_minor", firmware[1])
        if phase is not None:
            self.set("phase", phase)
        if baudrate is not None:
            self.set_baudrate(baudrate)
        self._eeprom = bytearray(self.memory[:EEPROM_END])  # what survives a power cycle
        self.motor = Motor(self.params, position=(initial_position - 2048.0) * model.position_unit)
        self._init_faults()
        self._t = 0.0
        self._registered: tuple[int, bytes] | None = None
        self._overload_s = self._overcurrent_s = 0.0  # how long each condition has held, s
        self._onsets_done: set[float] = set()
        self._power_on()

    # ------------------------------------------------------------------ registers
    def get(self, name: str) -> int:
        """Decoded register value (present values refreshed to the servo's time)."""
        item = self.model[name]
        if item.access is Access.R:
            self._refresh()
        return item.decode(self.memory[item.address : item.end])

    def set(self, name: str, value: int) -> None:
        """Store a decoded value with no side effects (test set-up)."""
        item = self.model[name]
        self.memory[item.address : item.end] = item.encode(value)

    def _u(self, name: str) -> int:
        item = self._items[name]
        return item.decode(self.memory[item.address : item.end])

    @property
    def id(self) -> int:
        """Current ID register."""
        return self.memory[_ID]

    @property
    def baudrate(self) -> int:
        """Bit/s of the Baud Rate register."""
        return self.baud_rates.get(self.memory[_BAUD_RATE], 0)

    def set_baudrate(self, baudrate: int) -> None:
        """Set the Baud Rate register to the code of ``baudrate`` bit/s."""
        for code, bps in self.baud_rates.items():
            if bps == baudrate:
                self.memory[_BAUD_RATE] = code
                return
        raise SimConfigError(
            f"servo {self.uid}: {self.model.name} has no baud code for {baudrate}; supported: "
            f"{', '.join(str(b) for b in self.baud_rates.values())}",
            argument="baudrate",
        )

    @property
    def return_delay(self) -> float:
        """Seconds between an instruction's last byte and the reply's first."""
        if self.return_delay_override is not None:
            return self.return_delay_override
        return self.memory[_RETURN_DELAY] * 2e-6

    @property
    def status_return_level(self) -> int:
        """0: answer PING and READ only; 1: answer everything addressed to this ID."""
        return self.memory[_STATUS_RETURN_LEVEL]

    @property
    def torque_enabled(self) -> bool:
        """Torque Enable = 1."""
        return self.memory[_TORQUE_ENABLE] == 1

    @property
    def status(self) -> int:
        """The protection bits (Status, 65), also the ERR byte of every status."""
        return self.memory[_STATUS]

    # ------------------------------------------------------------------ faults and time
    def start(self, t0: float, faults: Faults) -> None:
        """Join a chain at ``t0`` (s) subject to ``faults`` (their windows count from ``t0``)."""
        self.faults = faults
        self.fault_epoch = t0
        self._t = t0
        self._hold(t0)

    def heard(self, t: float) -> None:
        """An instruction arrived at ``t`` (STS has no bus watchdog: only time passes)."""
        self.advance(t)

    def listening(self, t: float) -> bool:
        """Whether the servo hears the bus at ``t`` (not silenced by a fault)."""
        return not (self._fault_kinds and self._fault("silent", t))

    def advance(self, t: float) -> None:
        """Integrate up to ``t`` (s); earlier times are ignored."""
        dt = self.params.step
        while self._t + dt <= t + 1e-12:
            if self._quiescent():
                n = max(1, math.floor((t + 1e-12 - self._t) / dt))
                self._cool(n * dt)
                self._t += n * dt
                continue
            self._step(self._t + dt, dt)

    def _quiescent(self) -> bool:
        m = self.motor
        if m.velocity != 0.0 or m.blocked or self._fault_kinds:
            return False
        if self._overload_s or self._overcurrent_s:
            return False
        if self.memory[_TORQUE_ENABLE] != 1:
            return True
        if not self._profile.done(self._t):
            return False
        err = self._ref_rad(self._profile.p_end) - m.position
        return abs(self.params.inertia * self._wn**2 * err) <= self.params.coulomb_friction

    def _cool(self, span: float) -> None:
        m, p = self.motor, self.params
        heat = m.current * m.current * p.winding_resistance
        t_eq = p.ambient_temperature + heat * p.thermal_resistance
        m.temperature = t_eq + (m.temperature - t_eq) * math.exp(-span / p.thermal_time_constant)

    # ------------------------------------------------------------------ frames
    def _shaft_steps(self) -> float:
        return self.motor.position / self._unit + 2048.0

    def _homing(self) -> int:
        return value_at(self.memory, _HOMING_OFFSET, 2, _HOMING_SIGN)

    def _present_unwrapped(self) -> float:
        return self._shaft_steps() - self._homing()

    def present_steps(self) -> float:
        """Present Position (steps, unrounded) as the register reports it."""
        x = self._present_unwrapped()
        return x if self.memory[_PHASE] & _MULTI_TURN else x % 4096.0

    def _ref_rad(self, ref: float) -> float:
        """A reference in the planner's (register) frame -> shaft angle, rad."""
        steps = ref + self._turn_base + self._homing()
        return (steps - 2048.0) * self._unit

    # ------------------------------------------------------------------ motion
    def _hold(self, t: float) -> None:
        present = self.present_steps()
        self._turn_base = self._present_unwrapped() - present
        self._profile: Profile = hold_profile(t, present)

    def _plan(self, t: float) -> None:
        mem = self.memory
        goal = float(value_at(mem, _GOAL_POSITION, 2, _GOAL_SIGN))
        lo, hi = value_at(mem, _MIN_ANGLE_LIMIT, 2), value_at(mem, _MAX_ANGLE_LIMIT, 2)
        if lo or hi:
            goal = min(max(goal, lo), hi)
        # the planner continues from its own reference (position and speed), so a goal
        # streamed every few ms blends into the move instead of restarting it
        p0, v0, _ = self._profile.state(t)
        speed = abs(value_at(mem, _GOAL_SPEED, 2, _SPEED_SIGN)) * self.speed_unit
        acc = mem[_ACCELERATION] * ACCEL_UNIT_STEPS
        vmax = speed if speed > 0 else math.inf
        amax = acc if acc > 0 else math.inf
        if math.isinf(vmax) and math.isfinite(amax):
            vmax = 1e9  # acceleration-limited, speed unlimited
        self._profile = velocity_based_profile(t, p0, v0, goal, vmax, amax)

    @property
    def _wn(self) -> float:
        kp = self.memory[_POSITION_P]
        if kp != self._wn_of[0]:
            default = self._items["position_p"].default or 1
            self._wn_of = kp, 2.0 * math.pi * self.params.bandwidth * math.sqrt(kp / default)
        return self._wn_of[1]

    def _torque_cap(self) -> float:
        limit = value_at(self.memory, _TORQUE_LIMIT, 2) * 1e-3 * self.params.stall_torque
        if self.memory[_STATUS] & _OVERLOAD:
            limit = min(limit, self.memory[_PROTECTIVE_TORQUE] * 0.01 * self.params.stall_torque)
        return limit

    def _supply_voltage(self, t: float) -> float:
        if self._fault("voltage", t):
            return 0.9 * self.memory[_MIN_VOLTAGE] * 0.1
        return self.params.supply_voltage

    def _temperature(self, t: float) -> float:
        if self._fault("overheat", t):
            return self.memory[_MAX_TEMPERATURE] + 5.0
        return self.motor.temperature

    def _step(self, t: float, dt: float) -> None:
        self._t = t
        m, p, mem = self.motor, self.params, self.memory
        faulted = bool(self._fault_kinds)
        if faulted:
            m.blocked = self._fault("stall", t)
        supply = self._supply_voltage(t) if faulted else p.supply_voltage
        u_max = supply / p.nominal_voltage
        if mem[_TORQUE_ENABLE] == 1 and mem[_OPERATING_MODE] == 0:
            ref_p, ref_v, _ = self._profile.state(t)
            ref_v *= self._unit
            m.step(dt, 1, self._ref_rad(ref_p), ref_v, self._wn, u_max, self._torque_cap())
        else:
            m.step(dt, 0, 0.0, 0.0, 0.0, u_max, math.inf)
        small = abs(m.velocity) < 1e-4 and abs(m.torque) <= p.coulomb_friction
        if small and not m.blocked:
            m.velocity = 0.0
        self._protect(t, dt, supply)

    def _protect(self, t: float, dt: float, supply: float) -> None:
        """Update Status (65) after a step at ``t`` with the supply at ``supply`` V."""
        m, mem = self.motor, self.memory
        live = 0
        volts = supply * 10.0
        if not mem[_MIN_VOLTAGE] <= volts <= mem[_MAX_VOLTAGE]:
            live |= _VOLTAGE
        temperature = self._temperature(t) if self._fault_kinds else m.temperature
        if temperature > mem[_MAX_TEMPERATURE]:
            live |= _OVERHEAT
        latched = mem[_STATUS] & _LATCHED
        overload = abs(m.torque) > mem[_OVERLOAD_TORQUE] * 0.01 * self.params.stall_torque
        self._overload_s = self._overload_s + dt if overload else 0.0
        if overload and self._overload_s >= mem[_PROTECTION_TIME] * 0.01:
            latched |= _OVERLOAD
        over_current = abs(m.current) > value_at(mem, _PROTECTION_CURRENT, 2) * 6.5e-3
        self._overcurrent_s = self._overcurrent_s + dt if over_current else 0.0
        if over_current and self._overcurrent_s >= mem[_OVERCURRENT_TIME] * 0.01:
            latched |= _OVERCURRENT
        for onset in self._faults.onsets("overload", self.uid) if self._fault_kinds else ():
            if onset <= t - self.fault_epoch and onset not in self._onsets_done:
                self._onsets_done.add(onset)
                latched |= _OVERLOAD
        bits = live | latched
        new = bits & ~mem[_STATUS]
        mem[_STATUS] = bits
        if new & mem[_UNLOAD_CONDITION] and mem[_TORQUE_ENABLE]:
            mem[_TORQUE_ENABLE] = 0  # unload
            self._hold(t)

    def _refresh(self, lo: int = 0, hi: int = EEPROM_END + 256) -> None:
        """Write the present values whose bytes overlap ``[lo, hi)`` into the memory."""
        plan = self._refresh_plans.get((lo, hi))
        if plan is None:
            plan = self._refresh_plans[lo, hi] = tuple(
                (item.address, item.size, codec(item)[1], item.min, item.max, self._now[item.name])
                for item in self._present_items
                if item.address < hi and item.end > lo
            )
        mem = self.memory
        for address, size, sign, vlo, vhi, now in plan:
            value = now()
            value = vlo if value < vlo else vhi if value > vhi else value
            raw = -value | sign if value < 0 else value
            mem[address] = raw & 0xFF
            if size == 2:
                mem[address + 1] = raw >> 8

    @property
    def _now(self) -> dict[str, Callable[[], int]]:
        """Per name of :data:`_PRESENT_NAMES`: its decoded value at the servo's time."""

        def moving() -> int:
            m = self.motor
            busy = (self.torque_enabled and not self._profile.done(self._t)) or m.velocity
            return 1 if busy else 0

        return {
            "present_position": lambda: round(self.present_steps()),
            "present_speed": lambda: round(self.motor.velocity / self._unit / self.speed_unit),
            "present_load": lambda: round(self.motor.torque / self.params.stall_torque * 1e3),
            "present_voltage": lambda: round(self._supply_voltage(self._t) * 10.0),
            "present_temperature": lambda: round(self._temperature(self._t)),
            "registered": lambda: 1 if self._registered is not None else 0,
            "moving": moving,
            "present_current": lambda: round(self.motor.current / 6.5e-3),
        }

    # ------------------------------------------------------------------ instructions
    def read(self, address: int, length: int, t: float) -> bytes:
        """READ ``length`` bytes at ``address`` at time ``t`` (zeros past the table)."""
        self.advance(t)
        self._refresh(address, address + length)
        data = bytes(self.memory[address : address + length])
        return data + bytes(max(0, length - len(data)))

    def write(
        self, address: int, data: bytes | bytearray, t: float
    ) -> Callable[[float], None] | None:
        """WRITE ``data`` at ``address`` at ``t``; return what applies after the reply.

        What the write touches is compiled once per ``(address, length)``
        (:func:`sim.feetech.memory.compile_write`).
        """
        self.advance(t)
        plan = self._write_plans.get((address, len(data)))
        if plan is None:
            plan = self._write_plans[address, len(data)] = compile_write(
                self.model, address, len(data)
            )
        # Lock (55) lies after every EEPROM item: the value before this write decides
        persist = self.memory[_LOCK] == 0
        later: Callable[[float], None] | None = None
        for item_address, size, deferred, raw in apply_write(plan, self.memory, data):
            if deferred:
                later = self._deferred(item_address, raw, persist, later)
            elif persist:
                self._eeprom[item_address] = raw & 0xFF
                if size == 2:
                    self._eeprom[item_address + 1] = raw >> 8
        if plan.torque:
            if self.torque_enabled:
                self._goal_here(t)
            else:
                self._hold(t)
        if plan.plans and self.torque_enabled:
            self._plan(t)
        return later

    def _deferred(
        self, address: int, raw: int, persist: bool, before: Callable[[float], None] | None
    ) -> Callable[[float], None]:
        """Store the 1-byte ``raw`` at ``address`` after the reply (saved if ``persist``)."""

        def apply(_: float) -> None:
            if before is not None:
                before(_)
            self.memory[address] = raw
            if persist:
                self._eeprom[address] = raw

        return apply

    def _goal_here(self, t: float) -> None:
        goal = self._items["goal_position"]  # a multi-turn shaft may lie beyond its range
        self.set("goal_position", min(max(round(self.present_steps()), goal.min), goal.max))
        self._hold(t)

    def reg_write(self, address: int, data: bytes, t: float) -> None:
        """REG WRITE: keep the write until ACTION (one buffer: the last one wins)."""
        self.advance(t)
        self._registered = (address, bytes(data))

    def action(self, t: float) -> Callable[[float], None] | None:
        """ACTION: perform the registered write, if any."""
        if self._registered is None:
            return None
        address, data = self._registered
        self._registered = None
        return self.write(address, data, t)

    def reset(self, t: float) -> None:
        """RESET (0x0A): clear the latched protection bits and the multi-turn count."""
        self.advance(t)
        self.memory[_STATUS] &= ~_LATCHED
        self._overload_s = self._overcurrent_s = 0.0
        turns = math.floor(self._present_unwrapped() / 4096.0)
        self.motor.position -= turns * 4096.0 * self.model.position_unit
        self._goal_here(t)

    @property
    def firmware(self) -> tuple[int, int]:
        """(major, minor) firmware version the servo reports."""
        return self.memory[_FIRMWARE_MAJOR], self.memory[_FIRMWARE_MINOR]

    def ofscal(self, target: int, t: float) -> None:
        """OFSCAL (0x0B, firmware >= 3.10): set the homing offset so Present Position reads
        ``target`` now; saved like an unlocked EEPROM write (unconfirmed)."""
        self.advance(t)
        actual = self._shaft_steps()
        homing = round(actual - target + 2048) % 4096 - 2048
        homing = max(-2047, min(2047, homing))
        raw = self._items["homing_offset"].encode(homing)
        self.memory[_HOMING_OFFSET : _HOMING_OFFSET + 2] = raw
        self._eeprom[_HOMING_OFFSET : _HOMING_OFFSET + 2] = raw
        self._goal_here(t)

    def recovery(self, t: float) -> None:
        """RECOVERY (0x06): EEPROM back to factory values except ID and baud rate, saved."""
        self.advance(t)
        keep = self.memory[_ID], self.memory[_BAUD_RATE]
        for item in self._items.values():
            if item.address < EEPROM_END and item.access is Access.RW:
                self.memory[item.address : item.end] = item.encode(item.default)
        self.memory[_ID], self.memory[_BAUD_RATE] = keep
        self._eeprom = bytearray(self.memory[:EEPROM_END])
        self._hold(t)

    def power_cycle(self, t: float) -> None:
        """Power off and on at ``t``: EEPROM as last saved, RAM defaults, errors cleared."""
        self.advance(t)
        self.memory[:EEPROM_END] = self._eeprom
        self.motor.velocity = 0.0
        self._registered = None
        self._overload_s = self._overcurrent_s = 0.0
        self._power_on()

    def _power_on(self) -> None:
        for item in self._items.values():
            if item.address >= EEPROM_END:
                self.memory[item.address : item.end] = item.encode(item.default)
        self.set("torque_limit", self._u("max_torque"))
        self._goal_here(self._t)
