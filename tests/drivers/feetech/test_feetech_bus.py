"""FeetechBus against the simulated STS3215 chain (in-process port, virtual clock).

Oracles: register values read straight from the simulated servos' memory, the unit figures
of the reference (4096 steps/rev, 100 step/s² and 50 step/s per unit), and the config.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from drivers.errors import (
    BusTimeout,
    ChainMismatch,
    CorruptPacket,
    HardwareFault,
    MixedFirmware,
    SetpointOutOfRange,
)
from drivers.feetech.bus import FeetechBus
from drivers.feetech.link import scan_feetech
from sim.chain import SimulatedChain
from sim.clock import VirtualClock
from sim.feetech import StsServo, sts_chain
from sim.inprocess import InProcessPort
from trajectory.config import RobotConfig, load_config
from trajectory.errors import InvalidInput

CONFIG = load_config("configs/so101.toml")
STEP = 2 * math.pi / 4096


def chain_for(servos: list[StsServo] | None = None, **kwargs: object) -> SimulatedChain:
    if servos is None:
        servos = [StsServo(j.id) for j in CONFIG.joints]
    return sts_chain(servos, clock=VirtualClock(), **kwargs)  # type: ignore[arg-type]


def bus_on(chain: SimulatedChain, **kwargs: object) -> FeetechBus:
    return FeetechBus(CONFIG, port=InProcessPort(chain), clock=chain.clock, **kwargs)  # type: ignore[arg-type]


def test_connect_writes_limits_through_the_lock_and_turns_torque_on() -> None:
    servos = [StsServo(j.id, phase=0x10 | 0x01) for j in CONFIG.joints]
    chain = chain_for(servos)
    with bus_on(chain) as bus:
        for s, j in zip(servos, CONFIG.joints, strict=True):
            lo = math.ceil(2048 + j.min / STEP - 1e-9)
            hi = math.floor(2048 + j.max / STEP + 1e-9)
            assert (s.get("min_angle_limit"), s.get("max_angle_limit")) == (lo, hi)
            assert s.get("phase") == 0x01  # bit 4 cleared, the others kept
            assert s.get("lock") == 1
            assert s.get("torque_enable") == 1
            assert s.get("acceleration") == math.ceil(j.max_acceleration / (100 * STEP) - 1e-9)
            assert s.get("goal_speed") == math.ceil(j.max_velocity / (50 * STEP) - 1e-9)
        gripper = servos[5]
        assert (gripper.get("torque_limit"), gripper.get("max_torque")) == (500, 500)
        assert servos[0].get("max_torque") == 1000
        assert [i.firmware for i in bus.info] == [310] * 6
    assert [s.get("torque_enable") for s in servos] == [0] * 6
    # the EEPROM writes were saved (Lock 0 while writing): they survive a power cycle
    servos[2].power_cycle(chain.clock.now())
    assert servos[2].get("max_angle_limit") == math.floor(2048 + 1.5708 / STEP + 1e-9)
    assert servos[5].get("torque_limit") == 500  # Max Torque copied at power-up


def test_missing_and_wrong_servos_are_named_together() -> None:
    servos = [StsServo(j.id) for j in CONFIG.joints if j.id != 4]
    servos[0].set("model_number", 1000)
    with pytest.raises(ChainMismatch) as info:
        bus_on(chain_for(servos)).open()
    assert info.value.missing == (4,)
    assert info.value.wrong_models == ((1, "STS3215", "unknown model 1000"),)
    assert "wrist_flex" in str(info.value)


def test_mixed_firmware_is_named() -> None:
    servos = [StsServo(j.id, firmware=(3, 9) if j.id == 2 else None) for j in CONFIG.joints]
    with pytest.raises(MixedFirmware, match=r"ID 2: 3\.9.*ID 3: 3\.10"):
        bus_on(chain_for(servos)).open()
    with bus_on(chain_for([StsServo(j.id) for j in CONFIG.joints])) as bus:
        assert bus.info


def test_goals_move_the_servos_and_reads_come_back_in_radians() -> None:
    chain = chain_for()
    with bus_on(chain) as bus:
        goal = np.array([-1.0, 0.5, -1.5, 1.2, -2.5, 0.0])
        for _ in range(300):  # 3 s of 100 Hz goals at the same place
            bus.write_positions(goal)
            chain.clock.sleep_until(chain.clock.now() + 0.01)
        state = bus.read_state()
        np.testing.assert_allclose(state.position, goal, atol=2 * STEP)
        np.testing.assert_allclose(state.velocity, 0.0, atol=0.05)
        assert state.hardware_error == (0,) * 6
        assert np.isnan(state.current).all()
        expected = [round(2048 + q / STEP) for q in goal]
        assert [s.get("goal_position") for s in chain.servos] == expected


def test_a_goal_outside_the_limits_is_not_sent() -> None:
    chain = chain_for()
    with bus_on(chain) as bus:
        before = chain.stats.instructions
        with pytest.raises(SetpointOutOfRange, match="elbow_flex"):
            bus.write_positions([0.0, 0.0, 1.6, 0.0, 0.0, 0.0])
        with pytest.raises(SetpointOutOfRange):
            bus.write_positions([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])
        assert chain.stats.instructions == before


def test_a_dropped_reply_raises_and_names_the_servo_then_reads_recover() -> None:
    chain = chain_for(faults="drop=1.0:3@1.0-1.1")
    with bus_on(chain) as bus:
        error = _read_times_out(chain, bus, at=1.0)
        assert error.ids == (3,)
        assert "elbow_flex" in str(error)
        chain.clock.sleep_until(1.2)
        assert bus.read_state().time >= 1.2


def test_corrupt_replies_are_never_passed_on() -> None:
    chain = chain_for(faults="corrupt=0.3:2@1.0")
    with bus_on(chain) as bus:
        chain.clock.sleep_until(1.0)
        outcomes = []
        for _ in range(40):
            try:
                state = bus.read_state()
            except (CorruptPacket, BusTimeout):
                outcomes.append("error")
            else:
                outcomes.append("ok")
                assert abs(state.position[1]) < 4 * STEP  # never a garbled value
        assert "error" in outcomes


def test_silent_servo_times_out_by_name() -> None:
    chain = chain_for(faults="silent=5@1.0")
    with bus_on(chain) as bus:
        assert _read_times_out(chain, bus, at=1.0).ids == (5,)


def _read_times_out(chain: SimulatedChain, bus: FeetechBus, *, at: float) -> BusTimeout:
    """The BusTimeout that ``bus.read_state()`` raises at chain time ``at`` (s)."""
    chain.clock.sleep_until(at)
    with pytest.raises(BusTimeout) as info:
        bus.read_state()
    return info.value


def test_overload_reaches_the_state_bits_and_a_faulted_servo_refuses_connect() -> None:
    chain = chain_for(faults="overload=6@0.5")
    with bus_on(chain) as bus:
        chain.clock.sleep_until(0.6)
        state = bus.read_state()
        assert state.hardware_error == (0, 0, 0, 0, 0, 0x20)
        assert state.faulted == (5,)
    chain2 = chain_for(faults="overload=6@0.0")
    chain2.clock.sleep_until(0.01)
    with pytest.raises(HardwareFault) as info:
        bus_on(chain2).open()
    assert dict(info.value.faults) == {"gripper": ("overload",)}
    assert "power-cycle" in str(info.value)


def test_status_return_level_zero_is_set_back_to_one() -> None:
    servos = [StsServo(j.id) for j in CONFIG.joints]
    servos[3].set("status_return_level", 0)
    with bus_on(chain_for(servos)):
        assert servos[3].get("status_return_level") == 1


def test_host_stall_the_servo_reaches_the_last_goal_within_its_limits() -> None:
    chain = chain_for()
    with bus_on(chain) as bus:
        bus.write_positions([1.5, 0, 0, 0, 0, 0])  # one goal, then silence
        s = chain.servos[0]
        j = CONFIG.joints[0]
        peak_speed, last_v, peak_acc = 0.0, 0.0, 0.0
        for k in range(1, 300):
            s.advance(k * 0.005 + chain.clock.now())
            v = s.get("present_speed") * 50 * STEP
            peak_speed = max(peak_speed, abs(v))
            peak_acc = max(peak_acc, abs(v - last_v) / 0.005)
            last_v = v
        assert abs((s.get("present_position") - 2048) * STEP - 1.5) < 3 * STEP
        assert peak_speed <= j.max_velocity * 1.05
        assert peak_acc <= j.max_acceleration * 1.5  # finite differences of rounded speeds


def test_load_and_current_are_read_where_asked() -> None:
    chain = chain_for()
    with bus_on(chain, read_current=True) as bus:
        bus.write_positions([1.0, 0, 0, 0, 0, 0])
        chain.clock.sleep_until(chain.clock.now() + 0.05)
        state = bus.read_state()
        assert np.isfinite(state.current).all()
        assert bus.last_load is not None
        assert abs(bus.last_load[0]) > 0.0


def test_scan_finds_every_servo_and_its_model() -> None:
    chain = chain_for()
    found = scan_feetech(InProcessPort(chain), [1_000_000])
    assert [(i.id, i.model, i.firmware, i.baudrate) for i in found] == [
        (k, "STS3215", 310, 1_000_000) for k in range(1, 7)
    ]


def test_a_range_across_the_encoder_wrap_is_refused_before_any_io() -> None:
    joints = list(CONFIG.joints)
    joints[4] = replace(joints[4], offset=3.0)  # wrist_roll ±2.79 rad around 3.0: past 2π
    bad = RobotConfig(CONFIG.name, CONFIG.bus, tuple(joints))
    with pytest.raises(InvalidInput, match=r"'wrist_roll'.*0/4095 wrap.*calibrate") as info:
        FeetechBus(bad, port=InProcessPort(chain_for()))
    assert info.value.argument == "config"


def test_on_close_hold_keeps_torque_and_holds_where_the_joints_are() -> None:
    chain = chain_for()
    with bus_on(chain, on_close="hold") as bus:
        bus.write_positions([0.5, 0, 0, 0, 0, 0])
        chain.clock.sleep_until(chain.clock.now() + 0.3)  # mid-move when the bus closes
    servo = chain.servos[0]
    assert all(s.get("torque_enable") == 1 for s in chain.servos)
    held = servo.get("goal_position")
    assert 2048 < held < 2048 + round(0.5 / STEP)  # the position read at close, not the goal
    chain.clock.sleep_until(chain.clock.now() + 2.0)
    servo.advance(chain.clock.now())
    assert abs(servo.get("present_position") - held) <= 3


def test_every_model_lays_the_goal_block_out_contiguously() -> None:
    from drivers.feetech.bus import GOAL_BLOCK
    from drivers.feetech.control_table import MODELS

    for model in MODELS.values():
        items = [model[name] for name in GOAL_BLOCK]
        assert all(a.end == b.address for a, b in itertools.pairwise(items))
        assert items[-1].end - items[0].address == 7  # the SDK's SyncWritePosEx block
