"""The chain's own API: building it from a robot config, looking servos up, its errors."""

from __future__ import annotations

import math
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from sim import InProcessPort, SimServo, SimulatedChain, VirtualClock
from sim.errors import SimConfigError, SimError, UnknownServoError
from trajectory.config import load_config

ROOT = Path(__file__).resolve().parents[2]
OK = sdk.COMM_SUCCESS


@pytest.fixture
def arm6():
    return load_config(ROOT / "configs" / "arm6.toml")


def test_from_config_maps_joint_angles_to_ticks(arm6) -> None:
    chain = SimulatedChain.from_config(arm6, initial_positions={"elbow": 0.5, "base": -1.0})
    assert [s.id for s in chain.servos] == [1, 2, 3, 4, 5, 6]
    assert chain.baudrate == 1_000_000
    tick = 2 * math.pi / 4096
    assert chain.servo(1).get("present_position") == round(2048 - 1.0 / tick)
    assert chain.servo(2).get("present_position") == 2048
    assert chain.servo(3).get("present_position") == round(2048 - 0.5 / tick)  # direction -1


def test_from_config_talks_through_the_sdk_at_the_config_baud(arm6) -> None:
    chain = SimulatedChain.from_config(arm6, return_delay_time=0)
    port = InProcessPort(chain)
    assert port.openPort()
    found, result = sdk.PacketHandler(2.0).broadcastPing(port)
    assert result == OK
    assert sorted(found) == list(arm6.ids)
    assert chain.servo(4).return_delay == 0.0


def test_from_config_rejects_a_wrong_number_of_initial_positions(arm6) -> None:
    with pytest.raises(SimConfigError, match="6 joints"):
        SimulatedChain.from_config(arm6, initial_positions=[0.0, 0.0])
    with pytest.raises(SimConfigError, match="wrist"):
        SimulatedChain.from_config(arm6, initial_positions={"wrist": 0.0})


def test_servo_lookup_and_errors() -> None:
    chain = SimulatedChain([SimServo(1), SimServo(5, "XL330-M288")])
    assert chain.servo(5).model.name == "XL330-M288"
    with pytest.raises(UnknownServoError, match="IDs on the chain: \\[1, 5\\]") as info:
        chain.servo(2)
    assert isinstance(info.value, KeyError)
    with pytest.raises(SimConfigError, match="duplicated: \\[1\\]"):
        SimulatedChain([SimServo(1), SimServo(1)])
    with pytest.raises(SimConfigError, match="unknown model 'XM999'"):
        SimServo(3, "XM999")
    with pytest.raises(SimError, match="does not support 9000000 baud"):
        SimServo(3, baudrate=9_000_000)


def test_a_shared_clock_drives_the_chain() -> None:
    clock = VirtualClock(start=100.0)
    chain = SimulatedChain([SimServo(1)], clock=clock)
    port = InProcessPort(chain)
    port.openPort()
    assert port.getCurrentTime() == pytest.approx(100_000.0)
    ph = sdk.PacketHandler(2.0)
    tick0, _, _ = ph.read2ByteTxRx(port, 1, 120)
    clock.advance(0.25)
    tick1, _, _ = ph.read2ByteTxRx(port, 1, 120)
    assert tick1 - tick0 == 250  # Realtime Tick counts milliseconds
    clock.advance(40.0)
    tick2, _, _ = ph.read2ByteTxRx(port, 1, 120)
    assert tick2 < 32768  # wraps after 32767


def test_xl430_reports_load_and_xl330_current(arm6) -> None:
    chain = SimulatedChain([SimServo(1, "XL430-W250"), SimServo(2, "XL330-M288")])
    assert "present_load" in chain.servo(1).model.items
    assert chain.servo(2).get("present_input_voltage") == 50  # 5.0 V supply
    assert chain.servo(1).get("present_input_voltage") == 120


def test_stats_count_the_traffic() -> None:
    chain = SimulatedChain([SimServo(1)])
    port = InProcessPort(chain)
    port.openPort()
    sdk.PacketHandler(2.0).ping(port, 1)
    assert chain.stats.instructions == 1
    assert chain.stats.status_packets == 1
    assert chain.stats.host_bytes == 10
    assert chain.stats.servo_bytes == 14


@pytest.mark.parametrize("raw", [-1, 255, 300])
def test_return_delay_time_outside_the_register_range_is_refused(raw: int) -> None:
    # the register is one byte, 0-254 (x 2 us): 300 used to be stored as 44
    with pytest.raises(SimConfigError, match=rf"servo 1: return_delay_time {raw} .*0-254"):
        SimServo(1, return_delay_time=raw)
    assert SimServo(1, return_delay_time=254).get("return_delay_time") == 254


def test_next_packet_arrival_within_spans_a_burst_of_statuses() -> None:
    from drivers.feetech import protocol as fp
    from sim.feetech import StsServo, sts_chain

    chain = sts_chain([StsServo(i, return_delay=0.0) for i in (1, 2, 3)])
    chain.transmit(fp.sync_read(56, 4, [1, 2, 3]), 0.0)  # 11 bytes, then 3 x 10 back
    byte = 10e-6
    first, last = (11 + 10) * byte, (11 + 30) * byte
    assert chain.next_packet_arrival() == pytest.approx(first)
    assert chain.next_packet_arrival(within=1e-3) == pytest.approx(last)
    # only the packets complete within `within` of the first one count
    assert chain.next_packet_arrival(within=12 * byte) == pytest.approx(first + 10 * byte)
    assert chain.available(last) == 30
