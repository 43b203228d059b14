"""Edges of the simulated servo's instruction handling that mutation testing found unpinned.

(``tools/mutation.py sim_instructions``: ``sim/dynamixel/instructions.py``, ``registers.py``.)
Every packet is built and every status parsed by the unmodified dynamixel-sdk
(``PacketHandler.txRxPacket``, the group classes), talking to ``sim.InProcessPort``; the
expected bytes and rules are those of ``/work/shared/reference/dynamixel.md`` (Protocol 2.0
instruction table: FACTORY_RESET options 0xFF / 0x01 / 0x02, BULK WRITE
``[ID, addr(2), len(2), data×len]×N`` without a reply). Time is the chain's virtual clock.
"""

from __future__ import annotations

from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from drivers.dynamixel.protocol import StatusErrorCode as StatusError
from sim import InProcessPort, SimServo, SimulatedChain

OK = sdk.COMM_SUCCESS
TIMEOUT = sdk.COMM_RX_TIMEOUT
LED, RETURN_DELAY = 65, 9
INDIRECT_ADDRESS_29 = 578  # an item above address 255 (XM430)
FACTORY_RESET = 0x06
BOOT_S = 0.5  # more than a reboot takes
KOCH = Path(__file__).resolve().parents[2] / "configs" / "koch.toml"


@pytest.fixture
def chain() -> SimulatedChain:
    servos = [SimServo(1, "XM430-W350"), SimServo(2, "XM430-W350"), SimServo(3, "XL430-W250")]
    return SimulatedChain(servos, baudrate=1_000_000)


def sdk_txpacket(sid: int, inst: int, params: list[int]) -> list[int]:
    """An instruction packet as the SDK's ``txPacket`` takes it (it adds header and CRC)."""
    txpacket = [0] * (10 + len(params))
    txpacket[sdk.PKT_ID] = sid
    txpacket[sdk.PKT_LENGTH_L] = (len(params) + 3) & 0xFF
    txpacket[sdk.PKT_LENGTH_H] = (len(params) + 3) >> 8
    txpacket[sdk.PKT_INSTRUCTION] = inst
    txpacket[sdk.PKT_PARAMETER0 : sdk.PKT_PARAMETER0 + len(params)] = params
    return txpacket


def exchange(
    port: InProcessPort, ph: sdk.Protocol2PacketHandler, sid: int, inst: int, params: list[int]
) -> tuple[list[int], int, int]:
    """One instruction with any parameters, through the SDK: ``(status packet, result, error)``."""
    txpacket = sdk_txpacket(sid, inst, params)
    # (txRxPacket would not wait for the status of an ACTION)
    port.clearPort()
    assert ph.txPacket(port, txpacket) == OK
    port.setPacketTimeout(11 + len(params))
    status, result = ph.rxPacket(port, False)
    return status, result, status[sdk.PKT_ERROR] if result == OK else 0


def status_params(status: list[int]) -> list[int]:
    """The parameters of a status packet (LENGTH counts instruction, error and CRC)."""
    length = status[sdk.PKT_LENGTH_L] | status[sdk.PKT_LENGTH_H] << 8
    return status[sdk.PKT_PARAMETER0 + 1 : sdk.PKT_PARAMETER0 + 1 + length - 4]


def set_return_delays(port: InProcessPort, ph: sdk.Protocol2PacketHandler, value: int) -> None:
    for sid in (1, 2, 3):
        assert ph.write1ByteTxRx(port, sid, RETURN_DELAY, value) == (OK, 0)


# ----------------------------------------------------------------------------- FACTORY_RESET
@pytest.mark.parametrize("params", [[], [0x01, 0x00]])
def test_factory_reset_with_a_wrong_parameter_count_is_a_length_error(port, ph, params) -> None:
    assert ph.write1ByteTxRx(port, 2, RETURN_DELAY, 0) == (OK, 0)
    status, result, error = exchange(port, ph, 2, FACTORY_RESET, params)
    assert (result, error) == (OK, StatusError.DATA_LENGTH)
    assert status_params(status) == []
    assert ph.read1ByteTxRx(port, 2, RETURN_DELAY) == (0, OK, 0)  # nothing reset


@pytest.mark.parametrize("option", [0x00, 0x03, 0x33])
def test_factory_reset_with_an_unknown_option_is_a_range_error(port, ph, option) -> None:
    assert ph.write1ByteTxRx(port, 2, RETURN_DELAY, 0) == (OK, 0)
    status, result, error = exchange(port, ph, 2, FACTORY_RESET, [option])
    assert (result, error) == (OK, StatusError.DATA_RANGE)
    assert status_params(status) == []
    assert ph.read1ByteTxRx(port, 2, RETURN_DELAY) == (0, OK, 0)


def test_factory_reset_all_but_id_keeps_the_id_and_answers_without_data(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 2, RETURN_DELAY, 0) == (OK, 0)
    status, result, error = exchange(port, ph, 2, FACTORY_RESET, [0x01])
    assert (result, error) == (OK, 0)
    assert status_params(status) == []
    chain.clock.advance(BOOT_S)
    assert port.setBaudRate(57_600)  # all but the ID: the baud rate is back to its default
    assert ph.read1ByteTxRx(port, 2, RETURN_DELAY) == (250, OK, 0)  # factory default
    assert ph.ping(port, 2)[:2] == (1020, OK)  # the ID was kept
    assert ph.ping(port, 1)[1] == TIMEOUT  # (servo 1 is still at 1 Mbaud)


def test_broadcast_factory_reset_of_everything_is_refused(port, ph, chain) -> None:
    # 0xFF to every servo would give them all ID 1 (and 57600 baud): refused
    set_return_delays(port, ph, 0)
    ph.factoryReset(port, sdk.BROADCAST_ID, 0xFF)
    chain.clock.advance(BOOT_S)
    for sid in (1, 2, 3):
        assert ph.read1ByteTxRx(port, sid, RETURN_DELAY) == (0, OK, 0)


@pytest.mark.parametrize("option", [0x01, 0x02])
def test_broadcast_factory_reset_keeping_ids_resets_every_servo(port, ph, chain, option) -> None:
    set_return_delays(port, ph, 0)
    ph.factoryReset(port, sdk.BROADCAST_ID, option)
    chain.clock.advance(BOOT_S)
    if option == 0x01:  # all but the ID: the baud rate is back to its default too
        assert port.setBaudRate(57_600)
    for sid in (1, 2, 3):
        assert ph.read1ByteTxRx(port, sid, RETURN_DELAY) == (250, OK, 0)


# ----------------------------------------------------------------------------- BULK WRITE
def test_bulk_write_to_an_address_above_255(port, ph) -> None:
    bw = sdk.GroupBulkWrite(port, ph)
    assert bw.addParam(1, INDIRECT_ADDRESS_29, 2, [600 & 0xFF, 600 >> 8])
    assert bw.addParam(2, LED, 1, [1])
    assert bw.txPacket() == OK
    assert ph.read2ByteTxRx(port, 1, INDIRECT_ADDRESS_29) == (600, OK, 0)
    assert ph.read2ByteTxRx(port, 2, INDIRECT_ADDRESS_29) == (634, OK, 0)  # its default
    assert ph.read1ByteTxRx(port, 2, LED) == (1, OK, 0)


def test_bulk_write_of_three_parts_of_one_length(port, ph) -> None:
    bw = sdk.GroupBulkWrite(port, ph)
    for sid in (1, 2, 3):
        assert bw.addParam(sid, LED, 1, [1])
    assert bw.txPacket() == OK
    assert [ph.read1ByteTxRx(port, sid, LED) for sid in (1, 2, 3)] == [(1, OK, 0)] * 3


def test_bulk_write_part_of_256_bytes_is_skipped_whole(port, ph) -> None:
    # A part for an absent ID whose 256 data bytes look like a part for servo 1 (LED = 1);
    # a reader that took its length as 0 (or as 512) would write servo 1's LED (or miss the
    # real part for servo 2 after it).
    fake = [1, LED, 0, 1, 0, 1]
    bw = sdk.GroupBulkWrite(port, ph)
    assert bw.addParam(9, 0, 256, fake + [0] * (256 - len(fake)))
    assert bw.addParam(2, LED, 1, [1])
    assert bw.txPacket() == OK
    assert ph.read1ByteTxRx(port, 1, LED) == (0, OK, 0)
    assert ph.read1ByteTxRx(port, 2, LED) == (1, OK, 0)


# ----------------------------------------------------------------------------- READ
def test_a_read_across_unmapped_addresses_above_168_reads_them_as_zero(port, ph) -> None:
    # 147..167 hold no item; the read runs on into Indirect Address 1 (168, default 224)
    data, result, error = ph.readTxRx(port, 1, 146, 24)
    assert (result, error) == (OK, 0)
    assert data[1:22] == [0] * 21
    assert data[22:24] == [224, 0]
    assert data[0] == ph.read1ByteTxRx(port, 1, 146)[0]  # present temperature


# ----------------------------------------------------------------------------- status bytes
def test_replies_to_writes_and_actions_carry_no_parameters(port, ph, chain) -> None:
    # Protocol 2.0: only PING and the reads return parameters; every other status is
    # header, ID, LENGTH = 4, 0x55, ERR, CRC
    cases = [
        (0x03, [LED, 0, 1]),  # WRITE
        (0x04, [LED, 0, 0]),  # REG_WRITE
        (0x05, []),  # ACTION
        (0x10, [0x01, 0x44, 0x58, 0x4C, 0x22]),  # CLEAR
        (0x08, []),  # REBOOT (last: the servo is deaf while it boots)
    ]
    for inst, params in cases:
        status, result, error = exchange(port, ph, 1, inst, params)
        assert (result, error) == (OK, 0), hex(inst)
        assert status[sdk.PKT_LENGTH_L : sdk.PKT_LENGTH_H + 1] == [4, 0], hex(inst)
        assert status_params(status) == [], hex(inst)
    chain.clock.advance(BOOT_S)


@pytest.mark.parametrize(
    ("inst", "params"),
    [(0x02, [LED, 0, 1]), (0x02, [LED, 0, 1, 0, 0]), (0x03, [LED, 0]), (0x04, [LED, 0])],
)
def test_a_read_or_write_with_too_few_parameters_is_a_length_error(port, ph, inst, params) -> None:
    status, result, error = exchange(port, ph, 1, inst, params)
    assert (result, error) == (OK, StatusError.DATA_LENGTH)
    assert status_params(status) == []


# ----------------------------------------------------------------------------- READ
def test_read_and_write_above_address_255(port, ph) -> None:
    assert ph.read2ByteTxRx(port, 1, INDIRECT_ADDRESS_29) == (634, OK, 0)  # its default
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_29, 600) == (OK, 0)
    assert ph.read2ByteTxRx(port, 1, INDIRECT_ADDRESS_29) == (600, OK, 0)
    assert ph.read1ByteTxRx(port, 1, INDIRECT_ADDRESS_29 - 256) == (0, OK, 0)  # untouched


def test_a_read_of_more_than_255_bytes(port, ph) -> None:
    data, result, error = ph.readTxRx(port, 1, 168, 300)
    assert (result, error) == (OK, 0)
    assert len(data) == 300
    assert data[:2] == [224, 0]  # Indirect Address 1 holds 224 by default


@pytest.mark.parametrize(("address", "length"), [(662, 1), (661, 2), (0, 1000)])
def test_a_failed_read_carries_the_asked_number_of_zero_bytes(port, ph, address, length) -> None:
    # 662 bytes of control table: a read past its end is an access error; the status still
    # carries `length` data bytes, all zero (up to 1000, what a status packet can hold)
    data, result, error = ph.readTxRx(port, 1, address, length)
    assert (result, error) == (OK, StatusError.ACCESS)
    assert data == [0] * length


# ----------------------------------------------------------------------------- REG_WRITE
def test_reg_write_through_the_primary_id_may_write_eeprom(port, ph) -> None:
    assert ph.regWriteTxRx(port, 1, RETURN_DELAY, 1, [7]) == (OK, 0)
    assert exchange(port, ph, 1, 0x05, [])[1:] == (OK, 0)  # ACTION
    assert ph.read1ByteTxRx(port, 1, RETURN_DELAY) == (7, OK, 0)


def test_reg_write_through_a_secondary_id_reaches_ram_from_address_64(port, ph) -> None:
    secondary = 7
    assert ph.write1ByteTxRx(port, 3, 12, secondary) == (OK, 0)
    ph.regWriteTxOnly(port, secondary, 64, 1, [1])  # Torque Enable: the first RAM item
    ph.action(port, sdk.BROADCAST_ID)
    assert ph.read1ByteTxRx(port, 3, 64) == (1, OK, 0)
    ph.regWriteTxOnly(port, secondary, LED, 1, [1])
    ph.action(port, sdk.BROADCAST_ID)
    assert ph.read1ByteTxRx(port, 3, LED) == (1, OK, 0)


def test_reg_write_through_a_secondary_id_cannot_register_eeprom(port, ph) -> None:
    secondary = 7
    assert ph.write1ByteTxRx(port, 3, 12, secondary) == (OK, 0)
    ph.regWriteTxOnly(port, secondary, RETURN_DELAY, 1, [7])
    assert ph.read1ByteTxRx(port, 3, 69) == (0, OK, 0)  # Registered Instruction: none
    assert exchange(port, ph, 3, 0x05, [])[1:] == (OK, StatusError.INSTRUCTION)  # nothing
    assert ph.read1ByteTxRx(port, 3, RETURN_DELAY) == (250, OK, 0)


# ----------------------------------------------------------------------------- group reads
def fast_sync_read_bytes(
    port: InProcessPort, chain: SimulatedChain, ids: list[int], address: int, length: int
) -> list[int]:
    """Every byte that arrives within 10 ms of a Fast Sync Read sent by the SDK."""
    ph = sdk.PacketHandler(2.0)
    port.clearPort()
    assert ph.syncReadTx(port, address, length, ids, len(ids), True) == OK
    chain.clock.advance(0.01)
    return list(port.readPort(4096))


def assert_fast_frame(frame: list[int], parts: list[tuple[int, int, list[int]]], n_listed: int):
    """``frame`` = ``FF FF FD 00 FE LEN 55`` then ``[ERR ID DATA CRC2]`` per part, each CRC
    cumulative from the frame's first byte (reference §Fast Sync Read; CRC by the SDK)."""
    length = len(parts[0][2])
    declared = 1 + n_listed * (length + 4)
    assert frame[:8] == [0xFF, 0xFF, 0xFD, 0x00, 0xFE, declared & 0xFF, declared >> 8, 0x55]
    assert len(frame) == 8 + len(parts) * (length + 4)
    ph = sdk.PacketHandler(2.0)
    pos = 8
    for err, sid, data in parts:
        assert frame[pos : pos + 2 + length] == [err, sid, *data]
        crc = ph.updateCRC(0, frame, pos + 2 + length)
        assert frame[pos + 2 + length : pos + 4 + length] == [crc & 0xFF, crc >> 8]
        pos += length + 4


def test_fast_sync_read_stops_at_the_first_absent_id(port, chain) -> None:
    frame = fast_sync_read_bytes(port, chain, [1, 9, 2], 132, 4)
    assert_fast_frame(frame, [(0, 1, [0x00, 0x08, 0, 0])], n_listed=3)  # 2048 ticks


def test_fast_sync_read_stops_at_a_dropped_part() -> None:
    chain = SimulatedChain(
        [SimServo(1), SimServo(2), SimServo(3, "XL430-W250")],
        baudrate=1_000_000,
        faults="drop=1:2",
    )
    port = InProcessPort(chain)
    assert port.openPort()
    frame = fast_sync_read_bytes(port, chain, [1, 2, 3], 132, 4)
    assert_fast_frame(frame, [(0, 1, [0x00, 0x08, 0, 0])], n_listed=3)
    assert chain.stats.dropped == 1


def test_fast_sync_read_of_a_failing_address_sends_zero_data_with_the_error(port, chain) -> None:
    frame = fast_sync_read_bytes(port, chain, [1, 2], 661, 2)
    access = int(StatusError.ACCESS)
    assert_fast_frame(frame, [(access, 1, [0, 0]), (access, 2, [0, 0])], n_listed=2)


def _quiet_servo_2(port, ph) -> None:
    """Status Return Level 1 on servo 2: it answers PING and the reads only."""
    assert ph.write1ByteTxRx(port, 2, 68, 1) == (OK, 0)
    assert ph.write1ByteTxRx(port, 2, LED, 1)[0] == TIMEOUT  # no reply now, written anyway


@pytest.mark.parametrize("fast", [False, True])
def test_status_return_level_1_answers_bulk_reads(port, ph, fast) -> None:
    _quiet_servo_2(port, ph)
    br = sdk.GroupBulkRead(port, ph)
    assert br.addParam(2, LED, 1)
    assert br.addParam(3, 0, 2)
    assert (br.fastBulkRead() if fast else br.txRxPacket()) == OK
    assert br.getData(2, LED, 1) == 1
    assert br.getData(3, 0, 2) == 1060


def test_status_return_level_1_answers_a_fast_sync_read(port, ph) -> None:
    _quiet_servo_2(port, ph)
    sr = sdk.GroupSyncRead(port, ph, LED, 1)
    for sid in (1, 2):
        assert sr.addParam(sid)
    assert sr.fastSyncRead() == OK
    assert [sr.getData(sid, LED, 1) for sid in (1, 2)] == [0, 1]


# ----------------------------------------------------------------------------- from a config
def test_a_chain_from_a_config_has_each_joints_model() -> None:
    from trajectory.config import load_config

    config = load_config(KOCH)
    chain = SimulatedChain.from_config(config)
    assert [chain.servo(j.id).model.name for j in config.joints] == [
        "XL430-W250",
        "XL430-W250",
        "XL330-M288",
        "XL330-M288",
        "XL330-M288",
        "XL330-M288",
    ]


def test_a_protocol_1_config_is_refused_with_the_rule() -> None:
    from dataclasses import replace

    from sim.errors import SimConfigError
    from trajectory.config import load_config

    config = load_config(KOCH)
    with pytest.raises(SimConfigError) as info:
        SimulatedChain.from_config(replace(config, bus=replace(config.bus, protocol=1)))
    assert str(info.value) == (
        "config 'koch': bus protocol 1 is not simulated; the simulated chain speaks "
        "Dynamixel Protocol 2.0 only"
    )


# ----------------------------------------------------------------------------- sync/bulk, more
def send_only(port: InProcessPort, sid: int, inst: int, params: list[int]) -> None:
    """Send one instruction with any parameters through the SDK, waiting for nothing."""
    txpacket = sdk_txpacket(sid, inst, params)
    port.clearPort()
    assert sdk.PacketHandler(2.0).txPacket(port, txpacket) == OK
    port.is_using = False  # (the SDK frees the port when a reply is read; none is)


def test_sync_write_parts_are_read_at_their_stride(port, ph) -> None:
    # Homing Offset (20, 4 bytes, signed): servo 1 gets 65541 = 05 00 01 00, servo 2 gets 0.
    # Read at any other stride, the bytes from servo 1's data on (01 00 02 00 ...) would
    # make a part for servo 1 with the value 512.
    sw = sdk.GroupSyncWrite(port, ph, 20, 4)
    assert sw.addParam(1, [5, 0, 1, 0])
    assert sw.addParam(2, [0, 0, 0, 0])
    assert sw.txPacket() == OK
    assert ph.read4ByteTxRx(port, 1, 20) == (65541, OK, 0)
    assert ph.read4ByteTxRx(port, 2, 20) == (0, OK, 0)


def test_sync_write_above_address_255(port, ph) -> None:
    sw = sdk.GroupSyncWrite(port, ph, INDIRECT_ADDRESS_29, 2)
    assert sw.addParam(1, [600 & 0xFF, 600 >> 8])
    assert sw.addParam(2, [601 & 0xFF, 601 >> 8])
    assert sw.txPacket() == OK
    assert ph.read2ByteTxRx(port, 1, INDIRECT_ADDRESS_29) == (600, OK, 0)
    assert ph.read2ByteTxRx(port, 2, INDIRECT_ADDRESS_29) == (601, OK, 0)
    assert ph.read1ByteTxRx(port, 1, INDIRECT_ADDRESS_29 - 256) == (0, OK, 0)


def test_a_sync_write_with_a_stray_byte_is_ignored_whole(port) -> None:
    # LED (65), length 1: a whole part for servo 1, then one byte more
    send_only(port, sdk.BROADCAST_ID, 0x83, [LED, 0, 1, 0, 1, 1, 2])
    ph = sdk.PacketHandler(2.0)
    assert ph.read1ByteTxRx(port, 1, LED) == (0, OK, 0)


def test_sync_write_through_a_secondary_id_reaches_address_64(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 3, 12, 7) == (OK, 0)  # Secondary ID 7
    sw = sdk.GroupSyncWrite(port, ph, 64, 1)  # Torque Enable, the first RAM address
    assert sw.addParam(7, [1])
    assert sw.txPacket() == OK
    assert ph.read1ByteTxRx(port, 3, 64) == (1, OK, 0)


def test_a_bulk_read_with_a_stray_byte_gets_no_answer(port) -> None:
    send_only(port, sdk.BROADCAST_ID, 0x92, [1, LED, 0, 1, 0, 2, 0])
    chain = port.chain
    chain.clock.advance(0.01)
    assert port.getBytesAvailable() == 0


def test_group_reads_above_address_255_and_of_more_than_255_bytes(port, ph) -> None:
    sr = sdk.GroupSyncRead(port, ph, INDIRECT_ADDRESS_29, 2)
    assert sr.addParam(1)
    assert sr.txRxPacket() == OK
    assert sr.getData(1, INDIRECT_ADDRESS_29, 2) == 634
    sr = sdk.GroupSyncRead(port, ph, 168, 300)
    assert sr.addParam(1)
    assert sr.txRxPacket() == OK
    assert sr.getData(1, 168, 2) == 224  # Indirect Address 1
    assert sr.getData(1, 466, 2) == 0
    br = sdk.GroupBulkRead(port, ph)
    assert br.addParam(1, INDIRECT_ADDRESS_29, 2)
    assert br.addParam(2, 168, 300)
    assert br.txRxPacket() == OK
    assert br.getData(1, INDIRECT_ADDRESS_29, 2) == 634
    assert br.getData(2, 168, 2) == 224


def test_status_return_level_0_keeps_a_servo_silent_in_a_sync_read(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 2, 68, 0) == (OK, 0)  # takes effect after this reply
    assert ph.ping(port, 2)[1] == OK  # PING always answers
    sr = sdk.GroupSyncRead(port, ph, LED, 1)
    assert sr.addParam(2)
    assert sr.txRxPacket() == TIMEOUT


def test_a_baud_rate_the_model_lacks_is_a_range_error(port, ph) -> None:
    # XL330: baud rates 0-6 (no 4.5 Mbaud); the item's range 0-7 alone would allow 7
    chain = SimulatedChain([SimServo(4, "XL330-M288")], baudrate=1_000_000)
    p = InProcessPort(chain)
    assert p.openPort()
    assert ph.write1ByteTxRx(p, 4, 8, 7) == (OK, StatusError.DATA_RANGE)
    assert ph.read1ByteTxRx(p, 4, 8) == (3, OK, 0)


# ----------------------------------------------------------------------------- indirect data
INDIRECT_ADDRESS_1, INDIRECT_DATA_1 = 168, 224
INDIRECT_ADDRESS_56, INDIRECT_DATA_56 = 632, 661  # the last byte of the control table


def test_a_write_to_indirect_data_goes_to_the_address_it_holds(port, ph) -> None:
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_1, LED) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, INDIRECT_DATA_1, 1) == (OK, 0)
    assert ph.read1ByteTxRx(port, 1, LED) == (1, OK, 0)
    assert ph.read1ByteTxRx(port, 1, INDIRECT_DATA_1) == (1, OK, 0)


def test_the_last_byte_of_the_control_table_is_writable(port, ph) -> None:
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_56, LED) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, INDIRECT_DATA_56, 1) == (OK, 0)
    assert ph.read1ByteTxRx(port, 1, LED) == (1, OK, 0)


def test_one_byte_of_a_wider_item_may_be_written_through_indirect_data(port, ph) -> None:
    # Goal Position (116, 4 bytes) = 2048 = 00 08 00 00 after power-on; byte 0 alone -> 0x10
    goal, _, _ = ph.read4ByteTxRx(port, 1, 116)
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_1, 116) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, INDIRECT_DATA_1, 0x10) == (OK, 0)
    assert ph.read4ByteTxRx(port, 1, 116) == ((goal & ~0xFF) | 0x10, OK, 0)


@pytest.mark.parametrize(
    ("target", "why"),
    [(150, "no item at 150"), (INDIRECT_DATA_1 + 1, "indirect data to indirect data")],
)
def test_indirect_data_that_leads_nowhere_is_an_access_error(port, ph, target, why) -> None:
    assert ph.write2ByteTxRx(port, 1, INDIRECT_ADDRESS_1, target) == (OK, 0), why
    assert ph.write1ByteTxRx(port, 1, INDIRECT_DATA_1, 1) == (OK, StatusError.ACCESS), why


@pytest.mark.parametrize(("goal", "error"), [(1000, 0), (3000, 0), (999, 6), (3001, 6)])
def test_a_goal_at_a_position_limit_is_accepted(port, ph, goal, error) -> None:
    # Position mode: Goal Position within [Min, Max Position Limit] (52 / 48), both
    # inclusive; one tick beyond is a Data Limit Error (6)
    assert ph.write4ByteTxRx(port, 1, 52, 1000) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, 48, 3000) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, 116, goal) == (OK, error)
    assert ph.read4ByteTxRx(port, 1, 116)[0] == (2048 if error else goal)
