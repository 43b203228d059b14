"""Protocol 2.0 conformance of the simulated chain, through the real dynamixel-sdk.

Every check goes through ``dynamixel_sdk`` (PacketHandler, group classes) talking to
``sim.InProcessPort``: the simulator is exercised as a device, not through its own API,
except to set up faults or to inspect what a real servo would only show physically.
"""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from drivers.dynamixel.control_table import HardwareError
from drivers.dynamixel.protocol import StatusErrorCode as StatusError
from drivers.dynamixel.protocol import build_instruction
from sim import Faults, InProcessPort, SimServo, SimulatedChain

OK = sdk.COMM_SUCCESS
TIMEOUT = sdk.COMM_RX_TIMEOUT
ALERT = 0x80

GOAL_POSITION, PRESENT_POSITION, TORQUE, LED = 116, 132, 64, 65


def le(value: int, size: int = 4) -> list[int]:
    return list((value & ((1 << (8 * size)) - 1)).to_bytes(size, "little"))


@pytest.fixture
def chain() -> SimulatedChain:
    servos = [
        SimServo(1, "XM430-W350"),
        SimServo(2, "XM430-W350"),
        SimServo(3, "XL430-W250"),
        SimServo(4, "XL330-M288"),
    ]
    return SimulatedChain(servos, baudrate=1_000_000)


def raw_exchange(port: InProcessPort, ph: sdk.Protocol2PacketHandler, packet: bytes):
    """Send raw bytes, then receive one status packet with the SDK's own parser."""
    port.clearPort()
    port.writePort(packet)
    port.setPacketTimeout(11)
    return ph.rxPacket(port, False)


# ----------------------------------------------------------------------------- ping
def test_ping_reports_model_number_per_model(port, ph) -> None:
    assert ph.ping(port, 1) == (1020, OK, 0)
    assert ph.ping(port, 3) == (1060, OK, 0)
    assert ph.ping(port, 4) == (1200, OK, 0)


def test_ping_of_absent_id_times_out(port, ph) -> None:
    model, result, _ = ph.ping(port, 9)
    assert (model, result) == (0, TIMEOUT)


def test_broadcast_ping_lists_every_id_with_model_and_firmware(port, ph) -> None:
    found, result = ph.broadcastPing(port)
    assert result == OK
    assert found == {1: [1020, 46], 2: [1020, 46], 3: [1060, 46], 4: [1200, 46]}


# ----------------------------------------------------------------------------- read/write
def test_write_and_read_back_1_2_4_bytes(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, LED, 1) == (OK, 0)
    assert ph.read1ByteTxRx(port, 1, LED) == (1, OK, 0)
    assert ph.write2ByteTxRx(port, 1, 84, 640) == (OK, 0)  # position P gain
    assert ph.read2ByteTxRx(port, 1, 84) == (640, OK, 0)
    assert ph.write4ByteTxRx(port, 1, 112, 123) == (OK, 0)  # profile velocity
    assert ph.read4ByteTxRx(port, 1, 112) == (123, OK, 0)


def test_read_model_number_and_defaults(port, ph) -> None:
    assert ph.read2ByteTxRx(port, 2, 0) == (1020, OK, 0)
    assert ph.read1ByteTxRx(port, 2, 9) == (250, OK, 0)  # factory return delay
    assert ph.read1ByteTxRx(port, 2, 68) == (2, OK, 0)  # status return level
    assert ph.read4ByteTxRx(port, 2, 48) == (4095, OK, 0)  # max position limit


def test_write_to_read_only_item_is_access_error(port, ph) -> None:
    assert ph.write4ByteTxRx(port, 1, PRESENT_POSITION, 0) == (OK, StatusError.ACCESS)


def test_write_to_reserved_gap_is_access_error(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, 66, 0) == (OK, StatusError.ACCESS)


def test_read_past_table_end_is_access_error(port, ph) -> None:
    _, result, error = ph.read4ByteTxRx(port, 1, 700)
    assert (result, error) == (OK, StatusError.ACCESS)


def test_eeprom_is_locked_while_torque_is_on(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (OK, 0)  # extended position, torque off
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, 11, 3) == (OK, StatusError.ACCESS)
    assert ph.read1ByteTxRx(port, 1, 11) == (4, OK, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 0) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, 11, 3) == (OK, 0)


def test_partial_item_write_is_data_length_error(port, ph) -> None:
    assert ph.write2ByteTxRx(port, 1, GOAL_POSITION, 100) == (OK, StatusError.DATA_LENGTH)


def test_value_outside_fixed_range_is_data_range_error(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, LED, 2) == (OK, StatusError.DATA_RANGE)
    assert ph.write1ByteTxRx(port, 1, 11, 2) == (OK, StatusError.DATA_RANGE)  # no mode 2
    # the XL430 has no current-based modes
    assert ph.write1ByteTxRx(port, 3, 11, 0) == (OK, StatusError.DATA_RANGE)
    assert ph.write1ByteTxRx(port, 3, 11, 1) == (OK, 0)


def test_goal_outside_position_limits_is_refused_with_data_limit_error(port, ph) -> None:
    assert ph.write4ByteTxRx(port, 1, 52, 1000) == (OK, 0)  # min position limit
    assert ph.write4ByteTxRx(port, 1, 48, 3000) == (OK, 0)  # max position limit
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 3500) == (OK, StatusError.DATA_LIMIT)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 999) == (OK, StatusError.DATA_LIMIT)
    goal, _, _ = ph.read4ByteTxRx(port, 1, GOAL_POSITION)
    assert goal == 2048  # not clamped: the refused value was not stored
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 2999) == (OK, 0)


def test_goal_velocity_beyond_velocity_limit_is_data_limit_error(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, 11, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, 104, 201) == (OK, StatusError.DATA_LIMIT)
    assert ph.write4ByteTxRx(port, 1, 104, -200) == (OK, 0)


def test_extended_position_mode_accepts_goals_beyond_one_turn(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 10_000) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 1_048_576) == (OK, StatusError.DATA_RANGE)


def test_indirect_address_maps_present_position(port, ph) -> None:
    for k in range(4):
        assert ph.write2ByteTxRx(port, 1, 168 + 2 * k, PRESENT_POSITION + k) == (OK, 0)
    direct, _, _ = ph.read4ByteTxRx(port, 1, PRESENT_POSITION)
    assert ph.read4ByteTxRx(port, 1, 224) == (direct, OK, 0)


def test_stuffed_value_round_trips_through_status_packet(port, ph, chain) -> None:
    # Homing Offset −1 followed by Moving Threshold 253 reads FF FF FF FF FD 00 00 00:
    # the status packet carries FF FF FD, so the servo must stuff it and the SDK un-stuff it.
    data = le(-1) + le(253)
    assert ph.writeTxRx(port, 1, 20, 8, data) == (OK, 0)
    before = chain.stats.servo_bytes
    got, result, error = ph.readTxRx(port, 1, 20, 8)
    assert (result, error) == (OK, 0)
    assert got == data
    assert chain.stats.servo_bytes - before == 11 + 8 + 1  # one stuffed byte on the wire


# ----------------------------------------------------------------------------- SRL
def test_status_return_level_0_answers_ping_only(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 2, 68, 0) == (OK, 0)
    assert ph.ping(port, 2)[1] == OK
    assert ph.read1ByteTxRx(port, 2, LED)[1] == TIMEOUT
    assert ph.write1ByteTxRx(port, 2, LED, 1)[0] == TIMEOUT  # executed, not answered
    assert ph.write1ByteTxRx(port, 2, 68, 2)[0] == TIMEOUT
    assert ph.read1ByteTxRx(port, 2, LED) == (1, OK, 0)


def test_status_return_level_1_answers_reads_not_writes(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 2, 68, 1) == (OK, 0)
    assert ph.write1ByteTxRx(port, 2, LED, 1)[0] == TIMEOUT
    assert ph.read1ByteTxRx(port, 2, LED) == (1, OK, 0)
    sr = sdk.GroupSyncRead(port, ph, LED, 1)
    sr.addParam(2)
    assert sr.txRxPacket() == OK


def test_broadcast_write_gets_no_reply_but_executes(port, ph) -> None:
    assert ph.write1ByteTxOnly(port, sdk.BROADCAST_ID, LED, 1) == OK
    for i in (1, 2, 3, 4):
        assert ph.read1ByteTxRx(port, i, LED) == (1, OK, 0)


# ----------------------------------------------------------------------------- errors
def test_bad_crc_gets_crc_error_status(port, ph) -> None:
    packet = bytearray(build_instruction(1, 0x01))
    packet[-1] ^= 0x55
    rx, result = raw_exchange(port, ph, bytes(packet))
    assert result == OK
    assert rx[4] == 1
    assert rx[8] == StatusError.CRC


def test_bad_crc_to_broadcast_gets_no_reply(port, ph) -> None:
    packet = bytearray(build_instruction(sdk.BROADCAST_ID, 0x03, bytes([65, 0, 1])))
    packet[-2] ^= 0x01
    _, result = raw_exchange(port, ph, bytes(packet))
    assert result == TIMEOUT
    assert ph.read1ByteTxRx(port, 1, LED) == (0, OK, 0)  # not executed


def test_unknown_instruction_is_instruction_error(port, ph) -> None:
    rx, result = raw_exchange(port, ph, build_instruction(1, 0x7E))
    assert result == OK
    assert rx[8] == StatusError.INSTRUCTION


def test_read_with_wrong_parameter_count_is_data_length_error(port, ph) -> None:
    rx, result = raw_exchange(port, ph, build_instruction(1, 0x02, bytes([132, 0, 4])))
    assert result == OK
    assert rx[8] == StatusError.DATA_LENGTH


# ----------------------------------------------------------------------------- reg/action
def test_reg_write_waits_for_action(port, ph) -> None:
    assert ph.regWriteTxRx(port, 1, LED, 1, [1]) == (OK, 0)
    assert ph.regWriteTxRx(port, 2, LED, 1, [1]) == (OK, 0)
    assert ph.read1ByteTxRx(port, 1, LED) == (0, OK, 0)
    assert ph.read1ByteTxRx(port, 1, 69) == (1, OK, 0)  # registered instruction
    assert ph.action(port, sdk.BROADCAST_ID) == OK
    assert ph.read1ByteTxRx(port, 1, LED) == (1, OK, 0)
    assert ph.read1ByteTxRx(port, 2, LED) == (1, OK, 0)
    assert ph.read1ByteTxRx(port, 1, 69) == (0, OK, 0)


def test_reg_write_of_bad_value_is_refused_at_once(port, ph) -> None:
    assert ph.regWriteTxRx(port, 1, LED, 1, [7]) == (OK, StatusError.DATA_RANGE)


def test_action_without_reg_write_is_instruction_error(port, ph) -> None:
    rx, result = raw_exchange(port, ph, build_instruction(1, 0x05))
    assert result == OK
    assert rx[8] == StatusError.INSTRUCTION


# ----------------------------------------------------------------------------- group
def test_sync_write_then_sync_read_positions(port, ph, chain) -> None:
    ids = (1, 2, 3, 4)
    assert ph.write1ByteTxOnly(port, sdk.BROADCAST_ID, TORQUE, 1) == OK
    sw = sdk.GroupSyncWrite(port, ph, GOAL_POSITION, 4)
    for i in ids:
        assert sw.addParam(i, le(2048 + 100 * i))
    assert sw.txPacket() == OK
    chain.clock.advance(1.0)
    sr = sdk.GroupSyncRead(port, ph, PRESENT_POSITION, 4)
    for i in ids:
        sr.addParam(i)
    assert sr.txRxPacket() == OK
    for i in ids:
        assert sr.isAvailable(i, PRESENT_POSITION, 4)
        assert abs(sr.getData(i, PRESENT_POSITION, 4) - (2048 + 100 * i)) <= 2


def test_sync_read_fails_as_a_whole_when_one_id_is_missing(port, ph) -> None:
    sr = sdk.GroupSyncRead(port, ph, PRESENT_POSITION, 4)
    for i in (1, 2, 9):
        sr.addParam(i)
    assert sr.txRxPacket() == TIMEOUT
    assert not sr.isAvailable(1, PRESENT_POSITION, 4)


def test_sync_read_past_a_missing_id_still_gets_the_others_status(port, ph) -> None:
    # On the wire the present servos answer, in list order, around the missing one; only
    # the SDK's group read gives up on the whole (above).
    for i in (1, 3):
        assert ph.write4ByteTxRx(port, i, 112, 10 * i) == (OK, 0)
    port.clearPort()
    port.writePort(build_instruction(0xFE, 0x82, bytes([112, 0, 4, 0, 1, 9, 3])))
    port.setPacketTimeout(20)
    replies = []
    for _ in range(2):
        packet, result = ph.rxPacket(port, False)
        assert result == OK
        replies.append((packet[4], packet[9:13]))
    assert replies == [(1, le(10)), (3, le(30))]
    packet, result = ph.rxPacket(port, False)
    assert result == TIMEOUT  # and nothing for ID 9


def test_fast_sync_read_frame_parses_in_the_sdk(port, ph) -> None:
    for i in (1, 2, 3, 4):
        assert ph.write4ByteTxRx(port, i, 112, 10 * i) == (OK, 0)
    sr = sdk.GroupSyncRead(port, ph, 112, 4)
    for i in (1, 2, 3, 4):
        sr.addParam(i)
    assert sr.fastSyncRead() == OK
    assert [sr.getData(i, 112, 4) for i in (1, 2, 3, 4)] == [10, 20, 30, 40]


def test_fast_sync_read_with_missing_id_fails(port, ph) -> None:
    sr = sdk.GroupSyncRead(port, ph, 112, 4)
    for i in (1, 9, 2):
        sr.addParam(i)
    assert sr.fastSyncRead() != OK


def test_bulk_read_and_fast_bulk_read_with_different_items(port, ph) -> None:
    # IDs chosen so no ID equals an address or length byte of the parameter list: the
    # SDK's fastBulkReadRx finds each ID with list.index() over the flat parameters.
    assert ph.write1ByteTxRx(port, 1, LED, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 2, 112, 77) == (OK, 0)
    for fast in (False, True):
        br = sdk.GroupBulkRead(port, ph)
        assert br.addParam(1, LED, 1)
        assert br.addParam(2, 112, 4)
        assert br.addParam(3, 0, 2)
        assert (br.fastBulkRead() if fast else br.txRxPacket()) == OK
        assert br.getData(1, LED, 1) == 1
        assert br.getData(2, 112, 4) == 77
        assert br.getData(3, 0, 2) == 1060


def test_bulk_write_different_items_per_servo(port, ph) -> None:
    bw = sdk.GroupBulkWrite(port, ph)
    assert bw.addParam(1, LED, 1, [1])
    assert bw.addParam(3, 112, 4, le(55))
    assert bw.txPacket() == OK
    assert ph.read1ByteTxRx(port, 1, LED) == (1, OK, 0)
    assert ph.read4ByteTxRx(port, 3, 112) == (55, OK, 0)


# ----------------------------------------------------------------------------- hardware
def test_shutdown_error_cuts_torque_until_reboot() -> None:
    chain = SimulatedChain([SimServo(1), SimServo(2)], faults=Faults.parse("overload=2@0.01"))
    port = InProcessPort(chain)
    port.openPort()
    ph = sdk.PacketHandler(2.0)
    assert ph.write1ByteTxRx(port, 2, TORQUE, 1) == (OK, 0)
    chain.clock.advance(0.05)
    status, result, error = ph.read1ByteTxRx(port, 2, 70)
    assert result == OK
    assert status == HardwareError.OVERLOAD
    assert error & ALERT
    assert ph.read1ByteTxRx(port, 2, TORQUE)[0] == 0
    assert ph.write1ByteTxRx(port, 2, TORQUE, 1) == (OK, ALERT)  # accepted, no effect
    assert ph.read1ByteTxRx(port, 2, TORQUE)[0] == 0
    assert ph.reboot(port, 2) == (OK, ALERT)
    assert ph.ping(port, 2)[1] == TIMEOUT  # still booting
    chain.clock.advance(0.5)
    assert ph.read1ByteTxRx(port, 2, 70) == (0, OK, 0)
    assert ph.write1ByteTxRx(port, 2, TORQUE, 1) == (OK, 0)
    assert ph.read1ByteTxRx(port, 2, TORQUE) == (1, OK, 0)


def test_reboot_restores_ram_defaults_and_keeps_eeprom(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 1, 9, 10) == (OK, 0)  # EEPROM: return delay
    assert ph.write1ByteTxRx(port, 1, LED, 1) == (OK, 0)  # RAM
    assert ph.reboot(port, 1) == (OK, 0)
    chain.clock.advance(0.5)
    assert ph.read1ByteTxRx(port, 1, LED) == (0, OK, 0)
    assert ph.read1ByteTxRx(port, 1, 9) == (10, OK, 0)


def test_bus_watchdog_trips_refuses_goals_and_clears(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, 98, 5) == (OK, 0)  # 100 ms
    chain.clock.advance(0.09)
    assert ph.read1ByteTxRx(port, 1, 98) == (5, OK, 0)  # fed by the read
    chain.clock.advance(0.15)
    assert ph.read1ByteTxRx(port, 1, 98) == (0xFF, OK, 0)  # tripped: reads −1
    tick, _, _ = ph.read2ByteTxRx(port, 1, 120)  # the servo's time went on past the trip
    assert abs(tick - chain.clock.now() * 1000) <= 1
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 3000) == (OK, StatusError.DATA_RANGE)
    assert ph.write1ByteTxRx(port, 1, 98, 3) == (OK, StatusError.DATA_RANGE)
    assert ph.write1ByteTxRx(port, 1, 98, 0) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 3000) == (OK, 0)


def test_bus_watchdog_stops_motion(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, 112, 20) == (OK, 0)  # slow profile
    assert ph.write1ByteTxRx(port, 1, 98, 5) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 4000) == (OK, 0)
    chain.clock.advance(0.5)
    stopped, _, _ = ph.read4ByteTxRx(port, 1, PRESENT_POSITION)
    chain.clock.advance(0.5)
    later, _, _ = ph.read4ByteTxRx(port, 1, PRESENT_POSITION)
    assert 2048 < stopped < 2300  # 20 units ≈ 313 ticks/s, stopped near 0.1 s
    assert abs(later - stopped) <= 2


# ----------------------------------------------------------------------------- ID / baud
def test_id_change_takes_effect_after_the_reply(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 1, 7, 10) == (OK, 0)
    assert ph.ping(port, 10)[:2] == (1020, OK)
    assert ph.ping(port, 1)[1] == TIMEOUT


def test_baud_change_servo_only_answers_at_its_new_rate(port, ph) -> None:
    assert ph.write1ByteTxRx(port, 3, 8, 1) == (OK, 0)  # 57600
    assert ph.ping(port, 3)[1] == TIMEOUT
    assert ph.ping(port, 1)[1] == OK
    assert port.setBaudRate(57_600)
    assert ph.ping(port, 3)[:2] == (1060, OK)
    assert ph.ping(port, 1)[1] == TIMEOUT


def test_factory_reset_options(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 2, 9, 0) == (OK, 0)
    assert ph.factoryReset(port, 2, 0x02) == (OK, 0)  # keep ID and baud
    chain.clock.advance(0.5)
    assert ph.read1ByteTxRx(port, 2, 9) == (250, OK, 0)
    assert ph.factoryReset(port, 2, 0xFF) == (OK, 0)  # everything: ID 1, 57600
    chain.clock.advance(0.5)
    assert port.setBaudRate(57_600)
    assert ph.ping(port, 1)[:2] == (1020, OK)
    assert ph.factoryReset(port, 1, 0x33) == (OK, StatusError.DATA_RANGE)


def test_clear_multi_turn(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 9000) == (OK, 0)
    chain.clock.advance(0.05)
    assert ph.clearMultiTurn(port, 1) == (OK, StatusError.RESULT_FAIL)  # still moving
    chain.clock.advance(3.0)
    assert abs(ph.read4ByteTxRx(port, 1, PRESENT_POSITION)[0] - 9000) <= 2
    assert ph.clearMultiTurn(port, 1) == (OK, 0)
    present = ph.read4ByteTxRx(port, 1, PRESENT_POSITION)[0]
    assert abs(present - (9000 - 2 * 4096)) <= 2


def test_closed_port_raises_a_sim_error(chain) -> None:
    from sim.errors import PortClosedError

    port = InProcessPort(chain)
    with pytest.raises(PortClosedError, match="openPort"):
        port.writePort(b"\x00")


def test_bus_watchdog_is_fed_by_traffic_to_other_ids(port, ph, chain) -> None:
    # e-Manual: "the communication is defined as all the Instruction Packet"
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, 98, 5) == (OK, 0)  # 100 ms
    for _ in range(6):
        chain.clock.advance(0.06)
        assert ph.ping(port, 2)[1] == OK
    assert chain.servo(1).get("bus_watchdog") == 5
    chain.clock.advance(0.15)
    assert chain.servo(1).get("bus_watchdog") == -1


def test_operating_mode_change_resets_profile_and_goal_pwm(port, ph) -> None:
    assert ph.write4ByteTxRx(port, 1, 112, 100) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, 108, 10) == (OK, 0)
    assert ph.write2ByteTxRx(port, 1, 100, 300) == (OK, 0)  # goal PWM
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (OK, 0)
    assert ph.read4ByteTxRx(port, 1, 112)[0] == 0
    assert ph.read4ByteTxRx(port, 1, 108)[0] == 0
    assert ph.read2ByteTxRx(port, 1, 100)[0] == 885


def test_torque_on_in_position_mode_brings_position_within_one_turn(port, ph, chain) -> None:
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (OK, 0)  # extended position
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (OK, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 6000) == (OK, 0)
    chain.clock.advance(2.0)
    assert abs(ph.read4ByteTxRx(port, 1, PRESENT_POSITION)[0] - 6000) <= 2
    assert ph.write1ByteTxRx(port, 1, TORQUE, 0) == (OK, 0)
    assert ph.write1ByteTxRx(port, 1, 11, 3) == (OK, 0)  # position mode: back within a turn
    assert abs(ph.read4ByteTxRx(port, 1, PRESENT_POSITION)[0] - (6000 - 4096)) <= 2


def test_goal_pwm_caps_the_output_in_position_mode(chain) -> None:
    port = InProcessPort(chain)
    port.openPort()
    ph = sdk.PacketHandler(2.0)
    speeds = []
    for servo_id, pwm in ((1, 885), (2, 442)):
        assert ph.write2ByteTxRx(port, servo_id, 100, pwm) == (OK, 0)
        assert ph.write1ByteTxRx(port, servo_id, TORQUE, 1) == (OK, 0)
        assert ph.write4ByteTxRx(port, servo_id, GOAL_POSITION, 4000) == (OK, 0)
    chain.clock.advance(0.5)
    for servo_id in (1, 2):
        speeds.append(ph.read4ByteTxRx(port, servo_id, 128)[0])
    assert speeds[1] == pytest.approx(speeds[0] / 2, rel=0.05)


def test_secondary_id_executes_without_reply_and_cannot_write_eeprom(port, ph) -> None:
    for i in (1, 2):
        assert ph.write1ByteTxRx(port, i, 12, 100) == (OK, 0)
    assert ph.write1ByteTxRx(port, 100, LED, 1)[0] == TIMEOUT  # no status for secondary
    assert ph.read1ByteTxRx(port, 1, LED) == (1, OK, 0)
    assert ph.read1ByteTxRx(port, 2, LED) == (1, OK, 0)
    ph.write1ByteTxRx(port, 100, 9, 0)  # return delay (EEPROM) via secondary ID
    assert ph.read1ByteTxRx(port, 1, 9) == (250, OK, 0)


def test_sdk_sends_unstuffed_packets_and_the_servo_still_reads_them(chain) -> None:
    # dynamixel-sdk 4.1.0 txPacket() calls addStuffing() but drops the stuffed copy it
    # returns, so FF FF FD inside the parameters goes out unstuffed. A servo parses by LEN
    # and un-stuffs only FF FF FD FD, so the write still lands (as it does on hardware).
    sent: list[bytes] = []

    class Spy(InProcessPort):
        def writePort(self, packet):  # type: ignore[no-untyped-def]
            sent.append(bytes(packet))
            return super().writePort(packet)

    port = Spy(chain)
    port.openPort()
    ph = sdk.PacketHandler(2.0)
    data = le(-1) + le(253)
    assert ph.writeTxRx(port, 1, 20, 8, data) == (OK, 0)
    assert b"\xff\xff\xfd\x00" in sent[-1][7:]
    assert b"\xff\xff\xfd\xfd" not in sent[-1]
    assert chain.servo(1).get("homing_offset") == -1
    assert chain.servo(1).get("moving_threshold") == 253


def test_late_reply_is_abandoned_when_the_next_instruction_comes(chain) -> None:
    from sim import Faults

    slow = SimulatedChain([SimServo(1), SimServo(2)], faults=Faults.parse("latency=0.01:1"))
    port = InProcessPort(slow, latency_ms=1.0)
    port.openPort()
    ph = sdk.PacketHandler(2.0)
    assert ph.ping(port, 1)[1] == TIMEOUT  # 10 ms late: after the 4.1 ms timeout
    assert ph.ping(port, 2)[1] == OK  # sent while ID 1's reply would be on the wire
    assert (slow.stats.abandoned, slow.stats.collisions) == (1, 0)


def test_reply_on_the_wire_collides_with_a_new_instruction() -> None:
    from drivers.dynamixel.protocol import build_instruction

    chain = SimulatedChain([SimServo(1, return_delay_time=0)])
    chain.transmit(build_instruction(1, 0x01), 0.0)  # ping: reply from 100 µs to 240 µs
    chain.transmit(build_instruction(1, 0x01), 155e-6)  # host talks over it
    assert chain.stats.collisions == 1
    assert chain.available(1.0) == 5 + 14  # 5 bytes of the first reply, then a whole one
