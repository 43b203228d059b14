"""The simulated Feetech STS servo, pinned where mutation testing found it loose
(tools/mutation.py, module ``sim_feetech``).

Oracles: the unmodified official SDK (``scservo_sdk``) over the in-process port; the
control table's defaults and ranges (``drivers.feetech.control_table``, from the reference
tables); timings, positions and register bytes worked out by hand from the rules the
module docstrings state (ID slots of 6 byte times, Return Delay × 2 µs, sign-magnitude
little-endian items, 4096 steps a turn). Virtual time only.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest
import scservo_sdk as sdk

from drivers.feetech import protocol as p
from drivers.feetech.control_table import BAUD_RATES, MODELS, ErrorBit
from sim.clock import VirtualClock
from sim.errors import SimConfigError
from sim.faults import Faults
from sim.feetech import StsDevices, StsServo, sts_chain
from sim.feetech.instructions import FeetechFamily
from sim.feetech.memory import encode, store
from sim.feetech.servo import sts_motor_params
from sim.inprocess import InProcessPort

STS = MODELS["STS3215"]


def _u16(data: bytes) -> int:
    return data[0] | data[1] << 8


# ------------------------------------------------------------------ broadcast and sync
def test_broadcast_ping_replies_start_in_id_slots_plus_the_return_delay() -> None:
    # slot = 6 bytes × 10 µs = 60 µs; servo k starts at t + k × (slot + its return delay)
    servos = [StsServo(3, return_delay=1e-3), StsServo(1, return_delay=1e-3)]
    dev = StsDevices(servos, byte_time=10e-6)
    replies = dev.execute(p.ping(p.BROADCAST_ID), 2.0)
    assert [r.servo.id for r in replies] == [1, 3]
    assert [r.after for r in replies] == pytest.approx([2.0 + 1.06e-3, 2.0 + 3 * 1.06e-3])
    assert [r.data for r in replies] == [p.build_status(1, 0), p.build_status(3, 0)]


def test_sync_read_replies_the_first_at_the_instruction_time_then_back_to_back() -> None:
    dev = StsDevices([StsServo(1), StsServo(2)])
    replies = dev.execute(p.sync_read(56, 2, [2, 1]), 0.5)
    assert [r.servo.id for r in replies] == [2, 1]  # the request's order
    assert [r.after for r in replies] == [0.5, None]


def test_a_one_byte_sync_write_reaches_every_listed_servo() -> None:
    servos = [StsServo(1), StsServo(2), StsServo(3)]
    dev = StsDevices(servos)
    assert dev.execute(p.sync_write(40, 1, {1: b"\x01", 3: b"\x01"}), 0.0) == []
    assert [s.get("torque_enable") for s in servos] == [1, 0, 1]


@pytest.mark.parametrize("length", [1, 2])
def test_a_sync_write_whose_data_does_not_split_into_servos_is_ignored(length: int) -> None:
    # ADDR LEN then (ID + LEN bytes) per servo; one stray byte more: the whole packet is
    # dropped (no servo gets a part of it)
    servos = [StsServo(1), StsServo(2)]
    dev = StsDevices(servos)
    params = bytes([41, length]) + bytes([1] + [7] * length) + bytes([2] + [7] * length)
    dev.execute(p.build_instruction(p.BROADCAST_ID, p.Instruction.SYNC_WRITE, params + b"\x05"), 0)
    assert [s.get("acceleration") for s in servos] == [0, 0]
    dev.execute(p.build_instruction(p.BROADCAST_ID, p.Instruction.SYNC_WRITE, params), 0.0)
    assert [s.get("acceleration") for s in servos] == [7, 7]


def test_devices_refuse_duplicated_ids() -> None:
    with pytest.raises(SimConfigError) as info:
        StsDevices([StsServo(2), StsServo(1), StsServo(2), StsServo(1)])
    assert str(info.value) == "servo IDs must be distinct; duplicated: [1, 2]"
    StsDevices([StsServo(1), StsServo(2)])


def test_the_chain_counts_every_instruction_and_every_bad_checksum() -> None:
    chain = sts_chain([StsServo(1), StsServo(2)], clock=VirtualClock())
    port = InProcessPort(chain)
    assert port.openPort()
    ph = sdk.PacketHandler(0)
    for sid in (1, 2, 1):  # the SDK's ping is a PING and a READ of the model number
        assert ph.ping(port, sid)[1] == sdk.COMM_SUCCESS
    assert ph.write1ByteTxRx(port, 1, 40, 1)[0] == sdk.COMM_SUCCESS
    assert chain.stats.instructions == 3 * 2 + 1
    bad = bytearray(p.ping(1))
    bad[-1] ^= 0xFF
    port.writePort(bytes(bad))
    chain.advance(chain.clock.now() + 0.01)
    assert (chain.stats.instructions, chain.stats.crc_errors) == (7, 1)


# ------------------------------------------------------------------ the device family
def test_the_family_builds_servos_with_its_delay_speed_unit_and_the_shaft_angle() -> None:
    joint = SimpleNamespace(id=4, model="STS3215")
    family = FeetechFamily(return_delay=2e-3, speed_unit=25.0)
    servo = family.device(joint, math.pi / 2, return_delay_time=9)  # type: ignore[arg-type]
    assert (servo.id, servo.model.name) == (4, "STS3215")
    assert servo.return_delay == 2e-3  # the family's delay overrides the register
    assert servo.speed_unit == 25.0
    assert servo.get("return_delay") == 9
    assert servo.get("present_position") == 2048 + 1024  # a quarter turn past centre
    plain = FeetechFamily().device(joint, -math.pi / 4, return_delay_time=7)  # type: ignore[arg-type]
    assert plain.return_delay == pytest.approx(14e-6)  # 7 × 2 µs
    assert plain.speed_unit == 50.0
    assert plain.get("present_position") == 2048 - 512
    assert FeetechFamily().device(joint, 0.0).get("return_delay") == STS["return_delay"].default  # type: ignore[arg-type]


def test_the_family_refuses_other_buses_and_unknown_models() -> None:
    family = FeetechFamily()

    def config(bus: str, model: str) -> SimpleNamespace:
        joints = (SimpleNamespace(name="wrist", model=model),)
        return SimpleNamespace(name="arm", bus=SimpleNamespace(family=bus), joints=joints)

    family.check_config(config("feetech", "STS3215"))  # type: ignore[arg-type]
    with pytest.raises(SimConfigError) as info:
        family.check_config(config("dynamixel", "STS3215"))  # type: ignore[arg-type]
    assert str(info.value) == "config 'arm': bus family 'dynamixel' is not 'feetech'"
    with pytest.raises(SimConfigError) as info:
        family.check_config(config("feetech", "XM430-W350"))  # type: ignore[arg-type]
    assert str(info.value) == (
        "joint 'wrist': model 'XM430-W350' is not a simulated Feetech model; known: "
        + ", ".join(MODELS)
    )


# ------------------------------------------------------------------ memory helpers
def test_encode_is_sign_magnitude_and_store_is_little_endian() -> None:
    sign = 1 << 15
    assert encode(0, sign) == 0
    assert encode(1234, sign) == 1234
    assert encode(-1234, sign) == 0x8000 | 1234
    assert encode(-5, 1 << 11) == 0x0805
    mem = bytearray(6)
    store(mem, 1, 2, 0x84D2)
    assert mem == bytearray([0, 0xD2, 0x84, 0, 0, 0])
    store(mem, 4, 1, 0xFF)
    assert mem == bytearray([0, 0xD2, 0x84, 0, 0xFF, 0])


# ------------------------------------------------------------------ servo behaviour
def test_an_unknown_baud_rate_is_refused_naming_the_supported_ones() -> None:
    servo = StsServo(1)
    with pytest.raises(SimConfigError) as info:
        servo.set_baudrate(9600)
    supported = ", ".join(str(b) for b in BAUD_RATES.values())
    assert str(info.value) == (
        f"servo 1: STS3215 has no baud code for 9600; supported: {supported}"
    )
    assert info.value.argument == "baudrate"


def test_a_single_turn_servo_a_turn_away_moves_by_the_short_step_to_its_goal() -> None:
    # the shaft is at 4096 + 1000 steps: Present Position reads 1000 (single-turn). A goal of
    # 1100 is 100 steps further on, in the turn the shaft is in
    servo = StsServo(1, initial_position=4096 + 1000)
    assert servo.get("present_position") == 1000
    servo.write(40, b"\x01", 0.0)
    servo.write(42, (1100).to_bytes(2, "little"), 0.0)
    servo.advance(2.0)
    assert abs(servo.get("present_position") - 1100) <= 2
    shaft = servo.motor.position / STS.position_unit + 2048
    assert shaft == pytest.approx(4096 + 1100, abs=2)


def test_a_voltage_sag_reads_below_min_voltage_and_sets_the_voltage_bit() -> None:
    servo = StsServo(1)
    servo.start(0.0, Faults.parse("voltage=1@0.5-1.0"))
    servo.advance(0.4)
    assert servo.get("present_voltage") == round(STS.nominal_voltage * 10)
    servo.advance(0.7)
    # 0.9 × Min Voltage (40 = 4.0 V) = 3.6 V, in 0.1 V units
    assert servo.get("present_voltage") == 36
    assert servo.status & ErrorBit.VOLTAGE
    servo.advance(1.2)
    assert not servo.status & ErrorBit.VOLTAGE  # follows the condition


def test_overheating_reads_max_temperature_plus_5_and_sets_the_overheat_bit() -> None:
    servo = StsServo(1)
    servo.start(0.0, Faults.parse("overheat=1@0.5-1.0"))
    servo.advance(0.7)
    assert servo.get("present_temperature") == STS["max_temperature"].default + 5  # 75 °C
    assert servo.status & ErrorBit.OVERHEAT
    servo.advance(1.2)
    assert servo.get("present_temperature") < STS["max_temperature"].default
    assert not servo.status & ErrorBit.OVERHEAT


def test_reset_clears_whole_turns_of_a_multi_turn_servo() -> None:
    # multi-turn feedback: 3 turns and 1 step past zero reads 3 × 4096 + 1 = 12289;
    # RESET drops the whole turns: 1
    servo = StsServo(1, initial_position=3 * 4096 + 1, phase=0x10)
    assert servo.get("present_position") == 12289
    dev = StsDevices([servo])
    dev.execute(p.build_instruction(1, p.Instruction.RESET, b""), 0.0)
    assert servo.get("present_position") == 1
    assert servo.get("goal_position") == 1


def test_ofscal_over_the_wire_sets_the_homing_offset_in_place() -> None:
    # shaft at 2048; Present Position should read 1000: homing = 2048 - 1000 = 1048
    servo = StsServo(1, initial_position=2048, firmware=(3, 10))
    size = len(servo.memory)
    dev = StsDevices([servo])
    (reply,) = dev.execute(p.ofscal(1, 1000), 0.0)
    assert reply.data == p.build_status(1, 0)
    assert len(servo.memory) == size
    assert servo.get("homing_offset") == 1048
    assert servo.memory[31:33] == (1048).to_bytes(2, "little")
    assert servo.get("present_position") == 1000
    assert servo.get("lock") == 1  # the bytes after it are where they were


def test_recovery_leaves_ram_and_read_only_items_alone() -> None:
    servo = StsServo(1, firmware=(3, 9))
    dev = StsDevices([servo])
    dev.execute(p.write(1, 55, b"\x00"), 0.0)  # unlock
    dev.execute(p.write(1, 41, b"\x32"), 0.0)  # Acceleration 50 (RAM)
    dev.execute(p.write(1, 13, b"\x50"), 0.0)  # Max Temperature 80 (EEPROM)
    dev.execute(p.build_instruction(1, p.Instruction.RECOVERY, b""), 0.1)
    assert servo.get("max_temperature") == STS["max_temperature"].default  # back to 70
    assert servo.get("acceleration") == 50
    assert servo.get("lock") == 0
    assert servo.firmware == (3, 9)


def test_an_overload_after_a_power_cycle_is_timed_afresh() -> None:
    # a stalled shaft pushing at full torque: the overload bit comes after Protection Time
    # (200 × 10 ms = 2 s) of overload, before and after a power cycle alike
    def overload_time(servo: StsServo, t0: float) -> float:
        servo.write(40, b"\x01", t0)
        servo.write(42, (3000).to_bytes(2, "little"), t0)
        t = t0
        while not servo.status & ErrorBit.OVERLOAD:
            t += 0.01
            servo.advance(t)
            assert t < t0 + 5.0
        return t - t0

    servo = StsServo(1)
    servo.start(0.0, Faults.parse("stall=1@0.0"))
    first = overload_time(servo, 0.0)
    servo.power_cycle(10.0)
    assert not servo.status & ErrorBit.OVERLOAD
    again = overload_time(servo, 10.0)
    assert again == pytest.approx(first, abs=0.02)


def _goal(servo: StsServo, t: float, goal: int, *, acc: int = 0, speed: int = 0) -> None:
    """Torque on, then the goal block as the SDK's WritePosEx writes it."""
    servo.write(40, b"\x01", t)
    servo.write(41, bytes([acc, goal & 0xFF, goal >> 8, 0, 0, speed & 0xFF, speed >> 8]), t)


def _pushing_a_stalled_shaft(faults: str = "stall=1@0.0") -> StsServo:
    """A servo whose shaft stalls (``faults``) while it pushes at full torque to 3000 from
    0 s: Protection Current 100 × 6.5 mA = 0.65 A for 50 × 10 ms, nothing unloads (Unload
    Condition 0)."""
    servo = StsServo(1)
    servo.set("protection_current", 100)
    servo.set("overcurrent_time", 50)
    servo.set("unload_condition", 0)
    servo.start(0.0, Faults.parse(faults))
    _goal(servo, 0.0, 3000)
    return servo


def test_acceleration_0_is_as_fast_as_possible_at_the_goal_speed() -> None:
    # Acceleration 0: no acceleration limit; Goal Speed 20 × 50 = 1000 step/s: 500 steps
    # take 0.5 s (the position loop lags the reference by a few tens of steps)
    servo = StsServo(1)
    _goal(servo, 0.0, 2048 + 500, speed=20)
    servo.advance(0.25)
    assert abs(servo.get("present_position") - (2048 + 250)) < 60
    servo.advance(0.8)
    assert abs(servo.get("present_position") - (2048 + 500)) <= 3


def test_acceleration_1_is_100_steps_per_s2() -> None:
    # speed unlimited, 100 step/s²: 200 steps as a triangle, 2 × sqrt(200 / 100) = 2.83 s;
    # at 1 s the reference is 0.5 × 100 × 1² = 50 steps on
    servo = StsServo(1)
    _goal(servo, 0.0, 2048 + 200, acc=1)
    servo.advance(1.0)
    assert abs(servo.get("present_position") - (2048 + 50)) < 25
    assert servo.get("moving") == 1
    servo.advance(3.5)
    assert abs(servo.get("present_position") - (2048 + 200)) <= 3


@pytest.mark.parametrize(
    ("lo", "hi", "error"), [(74, 80, False), (75, 80, True), (40, 74, False), (40, 73, True)]
)
def test_a_supply_exactly_at_a_voltage_limit_is_no_error(lo: int, hi: int, error: bool) -> None:
    # the supply is the model's nominal 7.4 V = 74 × 0.1 V; the range [Min, Max] is closed
    # (checked while the servo works: moving to a goal)
    servo = StsServo(1)
    servo.set("min_voltage", lo)
    servo.set("max_voltage", hi)
    _goal(servo, 0.0, 2048 + 100, acc=10, speed=10)
    servo.advance(0.1)
    assert bool(servo.status & ErrorBit.VOLTAGE) is error


def test_over_current_latches_and_stays_when_an_overload_then_limits_the_torque() -> None:
    # a stalled shaft at full push draws about the stall current (2.7 A). Protection Current
    # 100 × 6.5 mA = 0.65 A for 50 × 10 ms latches over-current; nothing unloads (Unload
    # Condition 0), so after 2 s the overload latches too and limits the torque to
    # Protective Torque (20 %): Present Load 200 (0.1 % units), the current drops below
    # 0.65 A, and the latched over-current stays
    servo = _pushing_a_stalled_shaft()
    servo.advance(0.3)
    assert servo.status == 0
    servo.advance(1.0)
    assert servo.status == ErrorBit.OVERCURRENT
    servo.advance(4.0)
    assert servo.status == ErrorBit.OVERCURRENT | ErrorBit.OVERLOAD
    assert abs(servo.get("present_load")) == pytest.approx(200, abs=5)
    assert abs(servo.get("present_current")) * 6.5e-3 < 0.65
    assert servo.get("torque_enable") == 1


def test_an_over_current_time_of_0_latches_only_on_an_over_current() -> None:
    servo = StsServo(1)
    servo.set("overcurrent_time", 0)
    _goal(servo, 0.0, 2048 + 100, acc=10, speed=10)
    servo.advance(2.0)
    assert servo.status == 0


def test_a_latched_over_current_stays_when_the_overload_latches_later() -> None:
    # over-current latches at 0.5 s (Protection Current 0.65 A); from 1 s on the limit is
    # 511 × 6.5 mA = 3.3 A, above the stall current: no over-current any more, but the
    # latched bit stays, also when the overload (torque > 80 % for 2 s) latches beside it
    servo = _pushing_a_stalled_shaft()
    servo.advance(1.0)
    assert servo.status == ErrorBit.OVERCURRENT
    servo.write(28, (511).to_bytes(2, "little"), 1.0)  # Protection Current 3.3 A
    servo.advance(4.0)
    assert servo.status == ErrorBit.OVERCURRENT | ErrorBit.OVERLOAD


def test_an_overload_event_keeps_a_latched_over_current() -> None:
    # as above, with an injected overload at 1.5 s (before the torque's own 2 s)
    servo = _pushing_a_stalled_shaft("stall=1@0.0,overload=1@1.5")
    servo.advance(1.0)
    servo.write(28, (511).to_bytes(2, "little"), 1.0)  # Protection Current 3.3 A
    servo.advance(1.4)
    assert servo.status == ErrorBit.OVERCURRENT
    servo.advance(1.6)
    assert servo.status == ErrorBit.OVERCURRENT | ErrorBit.OVERLOAD


def test_an_overload_is_timed_while_the_servo_holds_still() -> None:
    # Overload Torque 0: any holding torque is an overload; Protection Time 100 × 10 ms
    servo = StsServo(1)
    servo.set("overload_torque", 0)
    servo.set("protection_time", 100)
    servo.set("unload_condition", 0)
    _goal(servo, 0.0, 2050)
    servo.advance(0.8)
    assert servo.motor.velocity == 0.0
    assert servo.status == 0
    servo.advance(1.2)
    assert servo.status == ErrorBit.OVERLOAD


def test_action_answers_an_empty_status() -> None:
    servo = StsServo(1)
    dev = StsDevices([servo])
    assert dev.execute(p.reg_write(1, 40, b"\x01"), 0.0)[0].data == p.build_status(1, 0)
    (reply,) = dev.execute(p.action(1), 0.0)
    assert reply.data == p.build_status(1, 0)
    assert servo.get("torque_enable") == 1


def test_a_silent_servo_neither_hears_nor_answers_in_its_window() -> None:
    servo = StsServo(2)
    servo.start(0.0, Faults.parse("silent=2@1.0-2.0"))
    dev = StsDevices([servo])
    assert [servo.listening(t) for t in (0.5, 1.5, 2.0)] == [True, False, True]
    assert dev.execute(p.ping(2), 1.5) == []
    assert len(dev.execute(p.ping(2), 2.5)) == 1


def test_an_unlocked_id_change_survives_a_power_cycle() -> None:
    servo = StsServo(1)
    dev = StsDevices([servo])
    dev.execute(p.write(1, 55, b"\x00"), 0.0)
    (reply,) = dev.execute(p.write(1, 5, b"\x07"), 0.0)
    assert reply.data == p.build_status(1, 0)  # answered under the old ID
    reply.then(0.0)  # type: ignore[misc]
    assert servo.id == 7
    servo.power_cycle(1.0)
    assert servo.id == 7
    locked = StsServo(1)
    (reply,) = StsDevices([locked]).execute(p.write(1, 5, b"\x07"), 0.0)
    reply.then(0.0)  # type: ignore[misc]
    locked.power_cycle(1.0)
    assert locked.id == 1


def test_servo_arguments_are_refused_by_name() -> None:
    with pytest.raises(SimConfigError) as info:
        StsServo(1, "XL430-W250")
    assert str(info.value) == (
        "servo 1: unknown Feetech model 'XL430-W250'; known: " + ", ".join(MODELS)
    )
    with pytest.raises(SimConfigError) as info:
        StsServo(1, return_delay=-1e-6)
    assert info.value.argument == "return_delay"
    assert StsServo(1, speed_unit=0.5).speed_unit == 0.5  # any positive unit
    with pytest.raises(SimConfigError):
        StsServo(1, speed_unit=0.0)


def test_a_model_needs_the_sts3215_layout_but_not_every_item() -> None:
    items = dict(STS.items)
    del items["goal_time"]
    StsServo(1, dataclasses.replace(STS, name="STS-lite", items=items))
    moved = dict(STS.items)
    moved["goal_speed"] = dataclasses.replace(moved["goal_speed"], address=47)
    with pytest.raises(SimConfigError) as info:
        StsServo(1, dataclasses.replace(STS, name="STS-odd", items=moved))
    assert str(info.value) == (
        "servo 1: STS-odd lays out goal_speed unlike the STS3215; the simulated servo needs "
        "the STS3215 layout"
    )
    assert info.value.argument == "model"


def test_given_motor_parameters_are_the_servos() -> None:
    heavy = sts_motor_params(STS, inertia=2e-3)
    servo = StsServo(1, motor=heavy)
    assert servo.params is heavy
    assert StsServo(1).params == sts_motor_params(STS)
