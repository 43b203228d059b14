"""The simulated Feetech STS servo on a chain, and its EEPROM instructions, pinned where the
complete mutation run found them loose (tools/mutation.py, module ``sim_feetech``).

Oracles: the unmodified official SDK (``scservo_sdk``) over the in-process port; wire times
worked out by hand from the chain's rules (1 Mbps = 10 µs a byte, a reply's bytes arrive one
byte time each after it starts, broadcast-PING ID slots of 6 byte times); the control
table's defaults and ranges (``drivers.feetech.control_table``); register values by hand
(Homing Offset sign-magnitude with 11 bits, ``Present = shaft − Homing Offset`` modulo 4096).
Virtual time only.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest
import scservo_sdk as sdk

from drivers.feetech import protocol as p
from drivers.feetech.control_table import MODELS, ErrorBit
from sim.chain import SimulatedChain
from sim.clock import VirtualClock
from sim.errors import SimConfigError
from sim.faults import Faults
from sim.feetech import StsDevices, StsServo, sts_chain
from sim.feetech.instructions import FeetechFamily
from sim.feetech.memory import codec, overlapping
from sim.inprocess import InProcessPort

STS = MODELS["STS3215"]
BYTE_S = 10e-6  # 1 Mbps, 10 bits a byte


def _sdk_port(chain: SimulatedChain) -> tuple[InProcessPort, sdk.PacketHandler]:
    port = InProcessPort(chain)
    assert port.openPort()
    return port, sdk.PacketHandler(0)


# ------------------------------------------------------------------ the chain's family
def test_a_silent_servo_on_a_chain_misses_the_sdks_ping_in_its_window_only() -> None:
    clock = VirtualClock()
    chain = sts_chain([StsServo(1), StsServo(2)], clock=clock, faults="silent=2@0.0-1.0")
    port, ph = _sdk_port(chain)
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    clock.sleep_until(1.5)
    assert ph.ping(port, 2)[1:] == (sdk.COMM_SUCCESS, 0)


def test_the_chain_counts_each_bad_checksum() -> None:
    chain = sts_chain([StsServo(1)], clock=VirtualClock())
    bad = bytearray(p.ping(1))
    bad[-1] ^= 0xFF
    for k in range(3):
        chain.transmit(bytes(bad), 0.01 * k)
    assert (chain.stats.crc_errors, chain.stats.instructions) == (3, 0)
    assert chain.stats.status_packets == 0


def test_broadcast_ping_replies_go_out_in_their_id_slots_on_the_wire() -> None:
    # the 6-byte PING ends at 60 µs; with no return delay servo k starts at 60 µs + k × 60 µs
    # (slot = 6 byte times), so servo 1's last byte arrives at 120 + 60 = 180 µs and servo
    # 3's at 60 + 180 + 60 = 300 µs (back to back they would end at 120 and 180 µs)
    servos = [StsServo(3, return_delay=0.0), StsServo(1, return_delay=0.0)]
    chain = SimulatedChain(servos, family=FeetechFamily(), clock=VirtualClock())
    assert chain.transmit(p.ping(p.BROADCAST_ID), 0.0) == pytest.approx(6 * BYTE_S)
    assert chain.arrival_time(6) == pytest.approx(180e-6)
    assert chain.arrival_time(12) == pytest.approx(300e-6)
    data = chain.receive(12, 1.0)
    assert data == p.build_status(1, 0) + p.build_status(3, 0)


def test_check_config_lists_every_known_model(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sim.feetech.instructions.MODELS", {"STS3215": STS, "STS3250": STS})
    config = SimpleNamespace(
        name="arm",
        bus=SimpleNamespace(family="feetech"),
        joints=(SimpleNamespace(name="wrist", model="SCS0009"),),
    )
    with pytest.raises(SimConfigError) as info:
        FeetechFamily().check_config(config)  # type: ignore[arg-type]
    assert str(info.value).endswith("known: STS3215, STS3250")


def test_the_family_builds_the_joints_model_and_its_exact_shaft_angle() -> None:
    family = FeetechFamily()
    with pytest.raises(SimConfigError, match="unknown Feetech model 'SCS0009'"):
        family.device(SimpleNamespace(id=2, model="SCS0009"), 0.0)  # type: ignore[arg-type]
    servo = family.device(SimpleNamespace(id=2, model="STS3215"), math.pi / 2)  # type: ignore[arg-type]
    # a quarter turn is exactly 1024 steps past the centre (unrounded)
    assert servo.present_steps() == pytest.approx(3072.0, abs=1e-9)
    servo = family.device(SimpleNamespace(id=2, model="STS3215"), -1.0)  # type: ignore[arg-type]
    assert servo.present_steps() == pytest.approx(2048.0 - 4096.0 / (2.0 * math.pi), abs=1e-9)


# ------------------------------------------------------------------ memory helpers
@pytest.mark.parametrize(
    ("lo", "hi", "names"),
    [
        (41, 44, ["acceleration", "goal_position"]),
        (43, 44, ["goal_position"]),  # the goal's high byte only
        (44, 44, []),  # an empty range touches nothing
        (44, 46, ["goal_time"]),  # goal_position ends at 44
    ],
)
def test_overlapping_lists_the_items_whose_bytes_meet_the_range(
    lo: int, hi: int, names: list[str]
) -> None:
    assert [item.name for item in overlapping(STS.items.values(), lo, hi)] == names


# ------------------------------------------------------------------ RESET, OFSCAL, RECOVERY
def _until_overload(servo: StsServo, t0: float) -> float:
    t = t0
    while not servo.status & ErrorBit.OVERLOAD:
        t += 0.01
        servo.advance(t)
        assert t < t0 + 5.0
    return t - t0


def _push(servo: StsServo, t: float) -> None:
    servo.write(40, b"\x01", t)
    servo.write(42, (3000).to_bytes(2, "little"), t)


def test_reset_during_an_overload_times_the_next_one_from_the_reset() -> None:
    # a stalled shaft pushed at full torque: the overload (torque > 80 % for Protection Time
    # 200 × 10 ms) latches about 2 s after the push. RESET clears it and its timer; pushed
    # again at once, the next overload takes as long again
    servo = StsServo(1)
    servo.set("unload_condition", 0)
    servo.start(0.0, Faults.parse("stall=1@0.0"))
    _push(servo, 0.0)
    first = _until_overload(servo, 0.0)
    assert first > 2.0
    dev = StsDevices([servo])
    t = first + 0.5
    dev.execute(p.build_instruction(1, p.Instruction.RESET, b""), t)
    assert servo.status == 0
    _push(servo, t)
    assert _until_overload(servo, t) == pytest.approx(first, abs=0.02)


@pytest.mark.parametrize(
    ("shaft", "target", "homing", "reads"),
    [
        # 100 − 4000 = −3900 ≡ 196 (mod 4096): Present = 100 − 196 + 4096 = 4000
        (100, 4000, 196, 4000),
        # half a turn: −2048 has no 11-bit sign-magnitude code, the offset stops at −2047
        # and Present reads one step short: 3000 + 2047 − 4096 = 951
        (3000, 952, -2047, 951),
    ],
)
def test_ofscal_takes_the_offset_modulo_a_turn_within_its_range(
    shaft: int, target: int, homing: int, reads: int
) -> None:
    servo = StsServo(1, initial_position=shaft, firmware=(3, 10))
    (reply,) = StsDevices([servo]).execute(p.ofscal(1, target), 0.0)
    assert reply.data == p.build_status(1, 0)
    assert servo.get("homing_offset") == homing
    assert servo.get("present_position") == reads


def test_an_ofscal_offset_survives_a_power_cycle_and_nothing_else_moves() -> None:
    servo = StsServo(1, initial_position=2048, firmware=(3, 10))
    before = bytes(servo.memory)
    StsDevices([servo]).execute(p.ofscal(1, 1000), 0.0)  # homing 2048 − 1000 = 1048
    servo.power_cycle(1.0)
    after = bytes(servo.memory)
    assert len(after) == len(before)
    assert after[31:33] == (1048).to_bytes(2, "little")
    # every other EEPROM byte as before
    assert after[:31] + after[33:40] == before[:31] + before[33:40]
    assert servo.get("lock") == 1
    assert servo.get("present_position") == 1000


def test_recovery_keeps_the_torque_on() -> None:
    servo = StsServo(1)
    dev = StsDevices([servo])
    dev.execute(p.write(1, 40, b"\x01"), 0.0)
    dev.execute(p.build_instruction(1, p.Instruction.RECOVERY, b""), 0.1)
    assert servo.get("torque_enable") == 1  # address 40: the first RAM item


def test_what_recovery_restores_is_what_a_power_cycle_brings_back() -> None:
    servo = StsServo(1)
    dev = StsDevices([servo])
    dev.execute(p.write(1, 55, b"\x00"), 0.0)  # unlock: EEPROM writes are saved
    dev.execute(p.write(1, 13, b"\x50"), 0.0)  # Max Temperature 80, saved
    dev.execute(p.build_instruction(1, p.Instruction.RECOVERY, b""), 0.1)
    servo.power_cycle(1.0)
    assert servo.get("max_temperature") == STS["max_temperature"].default  # 70, saved


# ------------------------------------------------------------------ power cycle
def test_a_servo_at_rest_stays_where_it_is_across_a_power_cycle() -> None:
    servo = StsServo(1, initial_position=1500)
    servo.advance(0.5)
    servo.power_cycle(0.5)
    assert servo.get("present_speed") == 0
    servo.advance(1.5)
    assert servo.get("present_position") == 1500
    assert servo.get("present_speed") == 0


def test_a_power_cycle_forgets_a_registered_write() -> None:
    servo = StsServo(1)
    dev = StsDevices([servo])
    dev.execute(p.reg_write(1, 40, b"\x01"), 0.0)
    assert servo.get("registered") == 1
    servo.power_cycle(0.5)
    assert servo.get("registered") == 0
    (reply,) = dev.execute(p.action(1), 0.6)
    assert reply.data == p.build_status(1, 0)
    assert servo.get("torque_enable") == 0


# ------------------------------------------------------------------ StsDevices and the bus
def test_a_unicast_reply_may_start_at_the_instruction_time() -> None:
    (reply,) = StsDevices([StsServo(1)]).execute(p.ping(1), 0.5)
    assert reply.after == 0.5


def test_every_packet_of_one_execute_gets_its_replies() -> None:
    dev = StsDevices([StsServo(1), StsServo(2)])
    replies = dev.execute(p.ping(2) + p.ping(1), 0.0)
    assert [r.data for r in replies] == [p.build_status(2, 0), p.build_status(1, 0)]


def test_an_instruction_brings_every_listening_servo_to_its_time() -> None:
    # servo 2 starts a 100-step move at 0 s (speed unlimited); a PING to servo 1 at 1 s
    # integrates servo 2 too: it has arrived by then
    moving = StsServo(2)
    dev = StsDevices([StsServo(1), moving])
    dev.execute(p.write(2, 40, b"\x01"), 0.0)
    dev.execute(p.write(2, 42, (2148).to_bytes(2, "little")), 0.0)
    dev.execute(p.ping(1), 1.0)
    assert abs(moving.get("present_position") - 2148) <= 2


def test_the_default_byte_time_is_10_us_for_the_broadcast_ping_slots() -> None:
    # 1 Mbps: slot 6 × 10 µs; no return delay: servo 2 may start at 2 × 60 µs
    (reply,) = StsDevices([StsServo(2, return_delay=0.0)]).execute(p.ping(p.BROADCAST_ID), 1.0)
    assert reply.after == pytest.approx(1.0 + 120e-6)


@pytest.mark.parametrize("params", [bytes([56]), bytes([56, 2, 0])])
def test_a_read_without_exactly_address_and_length_is_ignored(params: bytes) -> None:
    dev = StsDevices([StsServo(1)])
    assert dev.execute(p.build_instruction(1, p.Instruction.READ, params), 0.0) == []


def test_recovery_answers_an_empty_status() -> None:
    dev = StsDevices([StsServo(1)])
    (reply,) = dev.execute(p.build_instruction(1, p.Instruction.RECOVERY, b""), 0.0)
    assert reply.data == p.build_status(1, 0)


def test_a_broadcast_baud_rate_write_applies_to_every_servo() -> None:
    servos = [StsServo(1), StsServo(2)]
    dev = StsDevices(servos)
    assert dev.execute(p.write(p.BROADCAST_ID, 6, b"\x04"), 0.0) == []  # code 4: 115 200
    assert [s.baudrate for s in servos] == [115200, 115200]
    # an instruction the servos do not know is ignored by all of them
    unknown = p.build_instruction(p.BROADCAST_ID, 0x55, b"")
    assert dev.execute(unknown, 0.1) == []


def test_a_sync_read_of_one_servo_answers() -> None:
    servos = [StsServo(1), StsServo(2, initial_position=1024)]
    replies = StsDevices(servos).execute(p.sync_read(56, 2, [2]), 0.0)
    assert [r.data for r in replies] == [p.build_status(2, 0, (1024).to_bytes(2, "little"))]


@pytest.mark.parametrize(("shaft", "reads"), [(40000.0, 32767), (-40000.0, -32767)])
def test_multi_turn_present_position_saturates_at_the_registers_range(
    shaft: float, reads: int
) -> None:
    # multi-turn feedback, the shaft ±37 952 steps from the centre: beyond ±32 767, the
    # 15-bit sign-magnitude range of Present Position
    # (the servo holds where it is: its Goal Position is the nearest it can hold)
    servo = StsServo(1, initial_position=shaft, phase=0x10)
    assert servo.get("present_position") == reads
    assert servo.get("goal_position") == reads
    assert servo.read(56, 2, 0.0) == p.to_sign_magnitude(reads, 15).to_bytes(2, "little")


# ------------------------------------------------------------------ register access
def test_codec_refuses_items_it_cannot_encode_by_name() -> None:
    with pytest.raises(SimConfigError) as info:
        codec(dataclasses.replace(STS["goal_position"], size=4))
    assert str(info.value) == "goal_position: a 4-byte item is not an STS register"
    with pytest.raises(SimConfigError) as info:
        codec(dataclasses.replace(STS["id"], min=-1))
    assert str(info.value) == "id: an unsigned item cannot have min -1"


def test_a_write_below_an_items_minimum_is_clipped_up_to_it() -> None:
    servo = StsServo(1)
    assert STS["angular_resolution"].min == 1
    (reply,) = StsDevices([servo]).execute(p.write(1, 30, b"\x00"), 0.0)
    assert reply.data == p.build_status(1, 0)
    assert servo.get("angular_resolution") == 1


def test_torque_limit_caps_the_push_on_a_stalled_shaft() -> None:
    # Torque Limit 300 (0.1 % units): a stalled shaft pushed far reads Present Load 300
    servo = StsServo(1)
    servo.set("unload_condition", 0)
    servo.start(0.0, Faults.parse("stall=1@0.0"))
    _push(servo, 0.0)
    servo.write(48, (300).to_bytes(2, "little"), 0.0)
    servo.advance(0.5)
    assert abs(servo.get("present_load")) == pytest.approx(300, abs=5)


def test_one_write_of_id_and_baud_rate_applies_both_after_the_reply() -> None:
    servo = StsServo(1)
    (reply,) = StsDevices([servo]).execute(p.write(1, 5, b"\x07\x04"), 0.0)
    assert reply.data == p.build_status(1, 0)  # answered as ID 1 at 1 Mbps
    assert (servo.id, servo.baudrate) == (1, 1_000_000)
    reply.then(0.0)  # type: ignore[misc]
    assert (servo.id, servo.baudrate) == (7, 115200)
