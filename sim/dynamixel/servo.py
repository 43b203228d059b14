"""One simulated Dynamixel X-series servo: control-table memory and instruction semantics.

The memory layout, ranges and defaults come from :mod:`drivers.dynamixel.control_table`;
the access rules are applied by :mod:`sim.dynamixel.registers`, the motion by
:mod:`sim.dynamixel.motion` on the models of :mod:`sim.dynamics`. Decisions taken where
the e-Manual is silent or ambiguous are listed here so they can be checked against hardware:

Access and errors (error numbers as in Protocol 2.0)
    * A write is validated as a whole before any byte is stored; the first failing item
      (in address order) decides the error and nothing is written.
    * A byte that belongs to no item (a reserved gap) or lies past the table, or a
      read-only item → **Access Error (7)**; an EEPROM item (address < 64) while Torque
      Enable = 1 → **Access Error**.
    * A direct write must cover whole items (writing 2 bytes of a 4-byte item) → **Data
      Length Error (5)**; a write with no data → Data Length Error.
    * A value outside an item's fixed range (including an Operating Mode or Baud Rate the
      model does not support) → **Data Range Error (4)**.
    * A value outside a run-time limit → **Data Limit Error (6)** and the write is refused
      (it is *not* clamped): Goal Position outside [Min, Max Position Limit] in position
      mode (3) only, |Goal Velocity| > Velocity Limit, |Goal PWM| > PWM Limit,
      |Goal Current| > Current Limit.
    * Reads may span reserved gaps (they read 0) but not the end of the table (Access
      Error). Indirect Data reads and writes go to the addresses in Indirect Address.
    * What a direct write touches is worked out once per ``(address, length)``
      (:func:`sim.dynamixel.registers.compile_write`); registers are read at fixed
      offsets. Either way the outcome is that of the rules above.

Torque, shutdown and reboot
    * Reverse drive mode mirrors positions about tick 2048 (0 rad stays 0 rad):
      ``present = ±shaft_ticks + 2048 + Homing Offset``.
    * Torque on sets Goal Position to the present position (the servo holds where it is)
      and restarts the profile there (an assumption: the e-Manual does not say).
    * As the e-Manual states, Present Position comes back within one turn (0-4095 before
      Homing Offset) when torque turns on in position mode, when Operating Mode changes
      to position mode, and on reboot; a mode change also zeroes Profile Velocity and
      Profile Acceleration and resets Goal PWM to PWM Limit. Goal PWM limits the output
      duty in every mode (PWM Limit too); Goal Current limits the torque in
      current-based position mode. Homing Offset's sign is not reversed by Reverse mode.
    * A Hardware Error Status bit that is also in Shutdown (63) turns torque off; writing
      Torque Enable = 1 is then accepted but has no effect until REBOOT. Every status
      carries the alert bit (0x80) while Hardware Error Status ≠ 0. Error bits latch
      until reboot.
    * REBOOT answers at once, then the servo is deaf for ``boot_time`` (0.4 s, measured
      on an XC330 in ROBOTIS-GIT/emanual#1698; other models may differ). RAM returns to
      defaults, errors clear, torque is off and the multi-turn count is lost (Present
      Position comes back within one turn).
    * FACTORY RESET (0xFF all, 0x01 all but ID, 0x02 all but ID and baud rate) restores
      EEPROM and RAM defaults (ID 1, 57 600 baud) and reboots. Other options → Data Range
      Error.
    * CLEAR (``01 44 58 4C 22``) reduces Present Position to one turn; it fails with
      Result Fail (1) while the servo moves, other parameters give Data Range Error.

Bus Watchdog (98)
    Armed by writing 1-127 (× 20 ms); it runs while torque is on, and every valid
    instruction packet the servo hears feeds it ("the communication is defined as all the
    Instruction Packet", e-Manual), whoever it is addressed to. When it expires the
    servo stops where it is (the profile becomes a hold), the register reads 0xFF (−1),
    and goal writes are refused with Data Range Error until 0 is written.
    Writing another non-zero value while tripped is also a Data Range Error.

Hardware errors
    Input voltage outside [Min, Max Voltage Limit]; winding temperature above
    Temperature Limit; overload when the motor current stays high for seconds. The
    firmware's rule is not published ("persistent load that exceeds maximum output";
    ROBOTIS in DynamixelSDK#285: "when a high current flows for a few seconds, an
    overload occurs", where an XM430-W350 holding 0.94 A, 41 % of stall current, tripped
    after about 5 s). Modelled as a load integral ``∫ (|I|/I_stall − 0.3) dt`` (never
    below 0) that trips at 0.55 s: about 5 s at 41 % of stall current, 0.8 s at stall,
    never below 30 %. A servo pushing against an obstacle (``stall`` fault) or held
    against a large error at full duty therefore trips in about a second. In
    current-based position mode with Goal Current below the stall current the torque is
    capped by design (the output never reaches the motor's maximum), so no overload
    builds up: a blocked gripper stalls at its current limit and holds indefinitely
    (an assumption; the e-Manual describes the mode for grippers but not the overload
    rule in it).

Moving (122) and Moving Status (123)
    Moving is 1 while a profile runs or |Present Velocity| > Moving Threshold. Moving
    Status bits 4-5 give the profile type, bit 1 "profile ongoing"; in the position modes
    bit 0 "in position" means the profile is finished and |Goal − Present| ≤ 2 ticks (the
    X-series threshold is not published), bit 3 "following error" means the profile is
    finished but the servo is not there yet.

Examples
--------
>>> servo = SimServo(1, "XM430-W350")
>>> servo.get("model_number"), servo.get("torque_enable"), servo.get("present_position")
(1020, 0, 2048)
>>> servo.write(64, b"\\x01", t=0.0)                      # torque on
0
>>> servo.write(11, b"\\x01", t=0.0)                      # EEPROM while torque on
7
>>> servo.write(116, (5000).to_bytes(4, "little"), t=0.0)  # beyond Max Position Limit
6
>>> servo.write(116, (3072).to_bytes(4, "little"), t=0.0)
0
>>> servo.advance(1.0)
>>> abs(servo.get("present_position") - 3072) <= 2
True
"""

from __future__ import annotations

import math

from drivers.dynamixel.control_table import (
    BAUD_RATES,
    EEPROM_END,
    ControlItem,
    DriveMode,
    OperatingMode,
    ServoModel,
)
from drivers.dynamixel.models import MODELS
from drivers.dynamixel.protocol import ALERT_BIT, MAX_ID
from drivers.dynamixel.units import (
    POSITION_CENTER,
    PROFILE_ACCEL_TICKS,
    TICKS_PER_REV,
    VELOCITY_TICKS,
)
from sim._servo_base import FaultSubject, servo_model
from sim.dynamics import (
    Motor,
    MotorParams,
    Profile,
    hold_profile,
    time_based_profile,
    velocity_based_profile,
    velocity_profile,
)
from sim.dynamixel.motion import Controls, quiescent, refresh, skip_to, step
from sim.dynamixel.registers import (
    ERR_ACCESS,
    ERR_FAIL,
    ERR_INSTRUCTION,
    ERR_LENGTH,
    ERR_OK,
    ERR_RANGE,
    POSITION_MODE_VALUES,
    POSITION_MODES,
    WritePlan,
    decode,
    plan_write,
    reader,
    resolve,
)
from sim.errors import SimConfigError
from sim.faults import Faults

__all__ = ["SimServo"]

#: Items the control loop reads through :class:`~sim.dynamixel.motion.Controls`: a write
#: to one of them rebuilds it.
_CONTROL_ITEMS = frozenset(
    {
        "drive_mode",
        "operating_mode",
        "homing_offset",
        "position_p_gain",
        "pwm_limit",
        "current_limit",
        "goal_current",
        "goal_pwm",
        "min_voltage_limit",
        "max_voltage_limit",
        "temperature_limit",
    }
)
#: Items whose write has an effect beyond storing it (:meth:`SimServo._after_write`).
_EFFECT_ITEMS = frozenset(
    {
        "torque_enable",
        "goal_position",
        "goal_velocity",
        "bus_watchdog",
        "operating_mode",
        "homing_offset",
        "drive_mode",
    }
)
_TORQUE_ON_BY_GOAL = int(DriveMode.TORQUE_ON_BY_GOAL_UPDATE)
_TIME_BASED = int(DriveMode.TIME_BASED_PROFILE)


class SimServo(FaultSubject):
    """A simulated Dynamixel X-series servo.

    Parameters
    ----------
    servo_id : int
        ID (0-252) written into the ID register; also the servo's fault/RNG identity.
    model : str or ServoModel, optional
        Model name from ``drivers.dynamixel.models.MODELS`` (default ``"XM430-W350"``).
    baudrate : int, optional
        Bits per second for the Baud Rate register (default: factory, 57 600).
    return_delay_time : int, optional
        Raw Return Delay Time (2 µs units; default: factory, 250).
    initial_position : float, optional
        Initial Present Position in ticks (default 2048 = 0 rad).
    motor : MotorParams, optional
        Motor parameters (default ``MotorParams.for_model(model)``).
    boot_time : float, optional
        Seconds a reboot keeps the servo deaf (default 0.4).
    overload_threshold : float, optional
        Current, as a fraction of stall current, above which overload load builds up
        (default 0.3).
    overload_capacity : float, optional
        Load integral, in seconds at 100 % excess, that trips overload (default 0.55).
    """

    def __init__(
        self,
        servo_id: int,
        model: str | ServoModel = "XM430-W350",
        *,
        baudrate: int | None = None,
        return_delay_time: int | None = None,
        initial_position: float = POSITION_CENTER,
        motor: MotorParams | None = None,
        boot_time: float = 0.4,
        overload_threshold: float = 0.3,
        overload_capacity: float = 0.55,
    ) -> None:
        model = servo_model(MODELS, model, servo_id, max_id=MAX_ID)
        if not math.isfinite(initial_position):
            raise SimConfigError(f"servo {servo_id}: initial_position must be finite ticks")
        self.model = model
        self.uid = servo_id
        self.params = motor if motor is not None else MotorParams.for_model(model)
        self.boot_time = float(boot_time)
        self.overload_threshold = float(overload_threshold)
        self.overload_capacity = float(overload_capacity)
        self._init_faults()
        self._ctl: Controls | None = None
        self._items = model.items
        #: per item name: its address and the unpacker of its encoding (fixed offsets)
        self._readers = {
            name: (item.address, reader(item).unpack_from) for name, item in model.items.items()
        }
        #: compiled direct writes per (address, length) (sim.dynamixel.registers)
        self._write_plans: dict[tuple[int, int], WritePlan | None] = {}
        self._tick = model.position_unit
        self.memory = bytearray(model.table_size)
        self._factory_defaults(keep_id=False, keep_baud=False)
        self.set("id", servo_id)
        if baudrate is not None:
            self.set_baudrate(baudrate)
        if return_delay_time is not None:
            rdt = model["return_delay_time"]
            if not rdt.min <= return_delay_time <= rdt.max:
                raise SimConfigError(
                    f"servo {servo_id}: return_delay_time {return_delay_time!r} is outside the "
                    f"register's range {rdt.min}-{rdt.max} (2 µs units)",
                    argument="return_delay_time",
                )
            self.set("return_delay_time", return_delay_time)
        self.motor = Motor(self.params, position=(initial_position - POSITION_CENTER) * self._tick)
        self._t = 0.0
        self._boot_t = 0.0
        self.booting_until = -math.inf
        self._profile: Profile = hold_profile(0.0, self.present_ticks())
        self._store("goal_position", round(self.present_ticks()))
        self._last_heard = 0.0
        self._overload_load = 0.0
        self._shutdown = False
        self._registered: tuple[int, bytes] | None = None
        self._onsets_done: set[float] = set()

    # ------------------------------------------------------------------ registers
    def start(self, t0: float, faults: Faults) -> None:
        """Join a chain at time ``t0`` (s): its clock, boot and watchdog start then."""
        self._t = t0
        self._boot_t = t0
        self._last_heard = t0
        self.fault_epoch = t0
        self.faults = faults

    def _controls(self) -> Controls:
        ctl = self._ctl
        if ctl is None:
            ctl = self._ctl = Controls(self)
        return ctl

    def item(self, name: str) -> ControlItem:
        """The control-table item ``name`` of this servo's model."""
        return self.model[name]

    def get(self, name: str) -> int:
        """Decoded register value (present values are refreshed to the servo's time)."""
        item = self.model[name]
        if item.address >= 120:
            refresh(self)
        return decode(self.memory[item.address : item.end], item)

    def set(self, name: str, value: int) -> None:
        """Store a raw register value with no checks and no side effects (test set-up)."""
        item = self.model[name]
        mask = (1 << (8 * item.size)) - 1
        self.memory[item.address : item.end] = (int(value) & mask).to_bytes(item.size, "little")
        self._ctl = None

    def _u(self, name: str) -> int:
        address, unpack = self._readers[name]
        value: int = unpack(self.memory, address)[0]
        return value

    @property
    def id(self) -> int:
        """Current ID register."""
        return self.memory[7]

    @property
    def baudrate(self) -> int:
        """Bits per second of the Baud Rate register."""
        return BAUD_RATES.get(self.memory[8], 0)

    def set_baudrate(self, baudrate: int) -> None:
        """Set the Baud Rate register to the code of ``baudrate`` bits per second."""
        for code, bps in BAUD_RATES.items():
            if bps == baudrate and code in self.model.baud_values:
                self.memory[8] = code
                return
        raise SimConfigError(
            f"servo {self.uid}: model {self.model.name} does not support {baudrate} baud; "
            f"supported: {', '.join(str(BAUD_RATES[c]) for c in self.model.baud_values)}",
            argument="baudrate",
        )

    @property
    def return_delay(self) -> float:
        """Return Delay Time in seconds."""
        return self.memory[9] * 2e-6

    @property
    def status_return_level(self) -> int:
        """Status Return Level (0 ping only, 1 ping and reads, 2 all)."""
        return self.memory[68]

    @property
    def protocol_type(self) -> int:
        """Protocol Type register (the simulator speaks 2.0 only)."""
        return self.memory[13]

    @property
    def secondary_id(self) -> int:
        """Secondary ID register (255 = none)."""
        return self.memory[12]

    @property
    def torque_enabled(self) -> bool:
        """Torque Enable register."""
        return self.memory[64] == 1

    @property
    def hardware_error(self) -> int:
        """Hardware Error Status bits."""
        return self.memory[70]

    def error_byte(self, error: int) -> int:
        """Status ERR byte for ``error``, with the alert bit when a hardware error is set."""
        return error | (ALERT_BIT if self.memory[70] else 0)

    def _factory_defaults(self, *, keep_id: bool, keep_baud: bool) -> None:
        self._ctl = None
        servo_id, baud = self.memory[7], self.memory[8]
        for item in self._items.values():
            self.set(item.name, item.default)
        if keep_id:
            self.memory[7] = servo_id
        if keep_baud:
            self.memory[8] = baud

    def _ram_defaults(self) -> None:
        self._ctl = None
        for item in self._items.values():
            if item.address >= EEPROM_END:
                self.set(item.name, item.default)

    # ------------------------------------------------------------------ frames
    @property
    def _sign(self) -> float:
        return self._controls().sign

    def present_ticks(self) -> float:
        """Present position (ticks, unrounded) in the register frame."""
        ctl = self._ctl or self._controls()
        return ctl.sign * self.motor.position / self._tick + POSITION_CENTER + ctl.homing

    def _to_phys_rad(self, ticks: float) -> float:
        ctl = self._controls()
        return (ticks - POSITION_CENTER - ctl.homing) * ctl.sign * self._tick

    @property
    def _mode(self) -> int:
        return self.memory[11]

    # ------------------------------------------------------------------ time
    def heard(self, t: float) -> None:
        """An instruction concerning this servo arrived at ``t``: feed the bus watchdog."""
        self.advance(t)
        self._last_heard = t

    def listening(self, t: float) -> bool:
        """Whether the servo hears the bus at ``t`` (not rebooting, not silenced by a fault)."""
        if t < self.booting_until:
            return False
        return not (self._fault_kinds and self._fault("silent", t))

    def advance(self, t: float) -> None:
        """Integrate the servo up to time ``t`` (s); earlier times are ignored."""
        dt = self.params.step
        if self._t + dt > t + 1e-12:
            return
        while self._t + dt <= t + 1e-12:
            if quiescent(self):
                skip_to(self, t)  # jumps to t, or steps across a watchdog expiry
                continue
            step(self, self._t + dt, dt)

    # ------------------------------------------------------------------ present values

    def _store(self, name: str, value: int) -> None:
        item = self._items[name]
        mask = (1 << (8 * item.size)) - 1
        self.memory[item.address : item.end] = (int(value) & mask).to_bytes(item.size, "little")

    # ------------------------------------------------------------------ instructions
    def ping_data(self) -> bytes:
        """PING reply parameters: model number (2 bytes) and firmware version."""
        return bytes(self.memory[0:2]) + bytes(self.memory[6:7])

    def read(self, address: int, length: int, t: float) -> tuple[int, bytes]:
        """Execute READ at ``t``: return ``(error, data)`` (``data`` empty on error)."""
        self.advance(t)
        if length <= 0:
            return ERR_LENGTH, b""
        if address < 0 or address + length > len(self.memory):
            return ERR_ACCESS, b""
        if address + length > 120:
            refresh(self)
        if address + length > 168:
            out = bytearray()
            for a in range(address, address + length):
                target = resolve(self, a)
                out.append(self.memory[target] if 0 <= target < len(self.memory) else 0)
            return ERR_OK, bytes(out)
        return ERR_OK, bytes(self.memory[address : address + length])

    def check_write(self, address: int, data: bytes) -> int:
        """Validate a WRITE without executing it; return the status error number."""
        err, _ = plan_write(self, address, data)
        return err

    def write(self, address: int, data: bytes, t: float) -> int:
        """Execute WRITE at ``t``; return the status error number (0 = done)."""
        self.advance(t)
        err, plan = plan_write(self, address, bytes(data))
        if err:
            return err
        mem = self.memory
        for item, value in plan:
            name = item.name
            size = item.size
            old = mem[64] if name == "torque_enable" else 0  # the one effect that needs it
            mem[item.address : item.address + size] = (value & ((1 << 8 * size) - 1)).to_bytes(
                size, "little"
            )
            if name in _CONTROL_ITEMS:
                self._ctl = None
            if name in _EFFECT_ITEMS:
                self._after_write(name, old, value, t)
        return ERR_OK

    def _after_write(self, name: str, old: int, value: int, t: float) -> None:
        if name == "torque_enable":
            if value and self._shutdown:
                self.memory[64] = 0
            elif value and not old:
                self._torque_on(t)
            elif not value:
                self._profile = hold_profile(t, self.present_ticks())
        elif name == "goal_position":
            mem = self.memory
            if mem[10] & _TORQUE_ON_BY_GOAL and mem[64] != 1 and not self._shutdown:
                mem[64] = 1
                self._last_heard = t
            if mem[64] == 1 and mem[11] in POSITION_MODE_VALUES:
                self._plan_position(t, float(value))
        elif name == "goal_velocity":
            if self.torque_enabled and self._mode == OperatingMode.VELOCITY:
                self._plan_velocity(t)
        elif name == "bus_watchdog":
            self._last_heard = t
        elif name == "operating_mode":
            # e-Manual: a mode change zeroes the profile and resets Goal PWM to PWM Limit;
            # entering position mode brings Present Position back within one turn
            self._store("profile_velocity", 0)
            self._store("profile_acceleration", 0)
            self._store("goal_pwm", self._u("pwm_limit"))
            self._ctl = None
            if value == OperatingMode.POSITION:
                self._reduce_turns()
            self._profile = hold_profile(t, self.present_ticks())
        elif name in ("homing_offset", "drive_mode"):
            self._profile = hold_profile(t, self.present_ticks())

    def _reduce_turns(self) -> None:
        """Bring the shaft's multi-turn count back within one turn (0-4095 before homing)."""
        phys_ticks = self.motor.position / self._tick + POSITION_CENTER
        turns = math.floor(phys_ticks / TICKS_PER_REV)
        if turns:
            self.motor.position -= turns * TICKS_PER_REV * self._tick

    def _torque_on(self, t: float) -> None:
        if self._mode == OperatingMode.POSITION:
            self._reduce_turns()  # e-Manual: torque on in position mode resets to one turn
        present = self.present_ticks()
        self._last_heard = t
        if self._mode in POSITION_MODES:
            self._store("goal_position", round(present))
            self._profile = hold_profile(t, present)
        elif self._mode == OperatingMode.VELOCITY:
            self._profile = velocity_profile(t, present, 0.0, 0.0, math.inf)
            self._plan_velocity(t)
        else:
            self._profile = hold_profile(t, present)

    def _present_state(self) -> tuple[float, float]:
        """Present position (ticks) and velocity (ticks/s) in the register frame."""
        ctl = self._ctl or self._controls()
        sign, m, tick = ctl.sign, self.motor, self._tick
        return sign * m.position / tick + POSITION_CENTER + ctl.homing, sign * m.velocity / tick

    def _plan_position(self, t: float, goal: float) -> None:
        # e-Manual: the profile starts from the present position and present velocity
        # ("Velocity Override" keeps the velocity continuous when a goal arrives mid-move)
        p0, v0 = self._present_state()
        pv = self._u("profile_velocity")
        pa = self._u("profile_acceleration")
        if self.memory[10] & _TIME_BASED:
            self._profile = time_based_profile(t, p0, goal, pv * 1e-3, pa * 1e-3)
            return
        vlim = self._u("velocity_limit")
        if pv and vlim:
            pv = min(pv, vlim)
        vmax = pv * VELOCITY_TICKS if pv else math.inf
        amax = pa * PROFILE_ACCEL_TICKS if pa else math.inf
        self._profile = velocity_based_profile(t, p0, v0, goal, vmax, amax)

    def _plan_velocity(self, t: float) -> None:
        p0, v0 = self._present_state()
        goal = self._u("goal_velocity") * VELOCITY_TICKS
        pa = self._u("profile_acceleration")
        self._profile = velocity_profile(
            t, p0, v0, goal, pa * PROFILE_ACCEL_TICKS if pa else math.inf
        )

    def reg_write(self, address: int, data: bytes, t: float) -> int:
        """Execute REG_WRITE: validate now, hold the write until ACTION."""
        self.advance(t)
        err = self.check_write(address, bytes(data))
        if err:
            return err
        self._registered = (address, bytes(data))
        self.memory[69] = 1
        return ERR_OK

    def action(self, t: float) -> int:
        """Execute ACTION: perform the registered write (Instruction Error if none)."""
        if self._registered is None:
            return ERR_INSTRUCTION
        address, data = self._registered
        self._registered = None
        self.memory[69] = 0
        return self.write(address, data, t)

    def reboot(self, t: float) -> None:
        """Reboot at ``t``: deaf for ``boot_time``, RAM defaults, errors cleared, torque off."""
        self.advance(t)
        self._ram_defaults()
        self._shutdown = False
        self._registered = None
        self._overload_load = 0.0
        self._reduce_turns()  # the multi-turn count is lost on reboot
        self.motor.velocity = 0.0
        self._store("goal_position", round(self.present_ticks()))
        self._boot_t = t
        self.booting_until = t + self.boot_time
        self._profile = hold_profile(t, self.present_ticks())

    def factory_reset(self, option: int, t: float) -> int:
        """Execute FACTORY_RESET ``option`` at ``t`` (then reboots); return the error number."""
        if option not in (0xFF, 0x01, 0x02):
            return ERR_RANGE
        self._factory_defaults(keep_id=option in (0x01, 0x02), keep_baud=option == 0x02)
        self.reboot(t)
        return ERR_OK

    def clear_multi_turn(self, params: bytes, t: float) -> int:
        """Execute CLEAR with ``params`` at ``t``; return the error number."""
        self.advance(t)
        if bytes(params) != b"\x01\x44\x58\x4c\x22":
            return ERR_RANGE
        refresh(self)
        if self.memory[122]:
            return ERR_FAIL
        present = self.present_ticks()
        shift = math.floor(present / TICKS_PER_REV) * TICKS_PER_REV
        if shift:
            self.motor.position -= self._sign * shift * self._tick
            self._profile = hold_profile(t, self.present_ticks())
            self._store("goal_position", round(self.present_ticks()))
        return ERR_OK
