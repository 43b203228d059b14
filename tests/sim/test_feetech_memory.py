"""Compiled STS register writes and reads equal the item-by-item codec, byte for byte.

Oracle: the control table's own codec (:meth:`ControlItem.decode` / ``encode``) applied
item by item, as the simulated servo did before writes were compiled; random memory
contents, addresses, lengths and data (hypothesis).
"""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from drivers.feetech import protocol as p
from drivers.feetech.control_table import EEPROM_END, MODELS, Access
from sim.feetech import StsDevices, StsServo
from sim.feetech.memory import DEFERRED, apply_write, compile_write, value_at

STS = MODELS["STS3215"]
SIZE = STS.table_size


def reference_write(memory: bytearray, address: int, data: bytes) -> dict[str, bytes]:
    """Item by item: clip each touched writable item, store it unless deferred; return the
    encoded bytes of every touched item."""
    touched: dict[str, bytes] = {}
    k = 0
    while k < len(data):
        item = STS.item_at(address + k)
        if item is None or item.access is not Access.RW:
            k += 1
            continue
        first = address + k - item.address
        take = min(item.size - first, len(data) - k)
        buf = bytearray(memory[item.address : item.end])
        buf[first : first + take] = data[k : k + take]
        raw = item.encode(min(max(item.decode(buf), item.min), item.max))
        touched[item.name] = raw
        if item.name not in DEFERRED:
            memory[item.address : item.end] = raw
        k += take
    return touched


memories = st.binary(min_size=SIZE, max_size=SIZE)
addresses = st.integers(0, SIZE + 4)
payloads = st.binary(min_size=0, max_size=40)


@given(memory=memories, address=addresses, data=payloads)
def test_compiled_write_stores_what_the_item_codec_stores(
    memory: bytes, address: int, data: bytes
) -> None:
    want = bytearray(memory)
    touched = reference_write(want, address, data)
    got = bytearray(memory)
    plan = compile_write(STS, address, len(data))
    rest = apply_write(plan, got, data)
    assert got == want
    assert [f.name for f in plan.fields] == list(touched)
    names = {f.address: f.name for f in plan.fields}
    for item_address, size, deferred, raw in rest:
        name = names[item_address]
        assert raw.to_bytes(size, "little") == touched[name]
        assert deferred == (name in DEFERRED)
    assert {names[r[0]] for r in rest} == {
        n for n in touched if n in DEFERRED or STS[n].address < EEPROM_END
    }


@given(memory=memories)
def test_value_at_decodes_like_the_item_codec(memory: bytes) -> None:
    mem = bytearray(memory)
    for item in STS.items.values():
        sign = 0 if item.sign_bit is None else 1 << item.sign_bit
        assert value_at(mem, item.address, item.size, sign) == item.decode(
            mem[item.address : item.end]
        )


@given(
    goals=st.lists(st.integers(0, 4095), min_size=6, max_size=6),
    accels=st.lists(st.integers(0, 255), min_size=6, max_size=6),
    speeds=st.lists(st.integers(0, 65535), min_size=6, max_size=6),
    length=st.integers(1, 12),
    start=st.integers(50, 72),
    when=st.floats(0.0105, 0.5),
)
def test_a_sync_read_of_any_range_equals_that_slice_of_a_whole_table_read(
    goals: list[int], accels: list[int], speeds: list[int], length: int, start: int, when: float
) -> None:
    """Each servo's SYNC READ bytes are the same range of a READ of the whole table at the
    same instant, mid-move (a read refreshes only the present values it covers)."""

    def chain() -> StsDevices:
        dev = StsDevices([StsServo(i, initial_position=500.0 * i) for i in range(1, 7)])
        dev.execute(p.write(p.BROADCAST_ID, 40, b"\x01"), 0.0)
        blocks = {
            i + 1: bytes([a]) + g.to_bytes(2, "little") + bytes(2) + s.to_bytes(2, "little")
            for i, (g, a, s) in enumerate(zip(goals, accels, speeds, strict=True))
        }
        dev.execute(p.sync_write(41, 7, blocks), 0.01)
        return dev

    synced = chain().execute(p.sync_read(start, length, range(1, 7)), when)
    whole = chain()
    tables = [whole.execute(p.read(i, 0, SIZE), when)[0].data[5:-1] for i in range(1, 7)]
    want = [(t + bytes(80))[start : start + length] for t in tables]
    assert [r.data[5:-1] for r in synced] == want
