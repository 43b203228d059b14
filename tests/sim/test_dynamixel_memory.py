"""Compiled Dynamixel register writes equal the byte-by-byte path and the item codec.

Oracles: the general write path of :mod:`sim.dynamixel.registers` (byte by byte, as every
write went before writes were compiled, kept for Indirect Data) on the same memory, and
the control table's item encoding (little-endian, ``signed`` per item) for what is
stored and what :meth:`SimServo._u` reads; random models, memory contents (torque on or
off, a tripped watchdog, any mode and limits), addresses, lengths and data (hypothesis).
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.dynamixel.control_table import EEPROM_END, WATCHDOG_TRIPPED, Access
from drivers.dynamixel.models import MODELS
from sim.dynamixel import SimServo
from sim.dynamixel.registers import _plan_general, compile_write, plan_write

NAMES = sorted(MODELS)
# the addresses a client writes (goal blocks, gains, limits, EEPROM) and anywhere at all
HOT = [7, 8, 10, 11, 12, 20, 24, 31, 32, 36, 38, 44, 48, 52, 63, 64, 84, 98, 100, 102, 104]
HOT += [108, 112, 116, 120, 168]


@st.composite
def servos(draw: st.DrawFn) -> SimServo:
    """A servo of any model whose RAM and EEPROM hold random bytes (identity kept)."""
    model = MODELS[draw(st.sampled_from(NAMES))]
    servo = SimServo(1, model)
    size = model.table_size
    servo.memory[10:size] = draw(st.binary(min_size=size - 10, max_size=size - 10))
    servo.memory[64] = draw(st.sampled_from((0, 1, 1, 2)))
    servo.memory[98] = draw(st.sampled_from((0, 5, WATCHDOG_TRIPPED & 0xFF)))
    servo.memory[11] = draw(st.sampled_from((0, 1, 3, 4, 5, 16, 200)))
    servo._ctl = None
    return servo


addresses = st.one_of(st.sampled_from(HOT), st.integers(-2, 700))
payloads = st.binary(min_size=0, max_size=16)


@settings(max_examples=400)
@given(servo=servos(), address=addresses, data=payloads)
def test_a_compiled_write_decides_and_decodes_as_the_byte_by_byte_path(
    servo: SimServo, address: int, data: bytes
) -> None:
    want = _plan_general(servo, address, data)
    got = plan_write(servo, address, data)
    assert got == want
    err, items = got
    for item, value in items:
        k = item.address - address
        assert value == int.from_bytes(data[k : k + item.size], "little", signed=item.signed)
        assert item.access is Access.RW
    if err == 0 and items:
        assert not (servo.torque_enabled and items[0][0].address < EEPROM_END)


@given(servo=servos(), address=st.sampled_from(HOT), data=payloads)
def test_a_write_that_goes_through_stores_the_item_encoding(
    servo: SimServo, address: int, data: bytes
) -> None:
    """The bytes of every item not changed by a side effect are those of its value."""
    err, items = plan_write(servo, address, data)
    before = bytes(servo.memory)
    assert servo.write(address, data, t=servo._t) == err
    if err:
        assert bytes(servo.memory[:120]) == before[:120]  # nothing stored below the present
        return
    side = {"torque_enable", "goal_position", "operating_mode", "profile_velocity"}
    side |= {"profile_acceleration", "goal_pwm"}
    for item, value in items:
        if item.name in side:
            continue
        stored = servo.memory[item.address : item.end]
        assert stored == value.to_bytes(item.size, "little", signed=item.signed)
        assert servo._u(item.name) == value


@given(servo=servos())
def test_register_reads_decode_like_the_item_encoding(servo: SimServo) -> None:
    for item in servo.model.items.values():
        raw = bytes(servo.memory[item.address : item.end])
        assert servo._u(item.name) == int.from_bytes(raw, "little", signed=item.signed)


def test_indirect_data_takes_the_general_path_and_follows_its_address() -> None:
    servo = SimServo(1, "XM430-W350")
    data_item = servo.model["indirect_data_1"]
    assert compile_write(servo.model, data_item.address, 1) is None
    servo.set("indirect_address_1", 65)  # LED
    assert servo.write(data_item.address, b"\x01", t=0.0) == 0
    assert servo.get("led") == 1
