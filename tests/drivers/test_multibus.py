"""Several buses in one robot: MultiBus through the real driver against simulated chains.

Virtual time: each bus is its own chain on its own clock (sim.multi), the streamer sees one
ParallelClock. Oracles: the config's acceleration limits, the single-bus run of the same
servos, and per-bus joint bookkeeping written out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import trajectory as tj
from drivers import StopReason
from drivers.errors import BusError, PortError
from drivers.multibus import MultiBus, open_buses
from sim.arm import SimulatedArm, replay
from tests.drivers._multibus import ARMS, robot
from trajectory.config import parse_config
from trajectory.errors import InvalidInput


def move(config, amplitude: float = 0.6):
    n = config.n_joints
    goal = amplitude * np.cos(np.arange(n))
    return tj.plan([np.zeros(n), goal, np.zeros(n)], config.limits, joint_names=config.joint_names)


def test_four_buses_replay_completes_and_every_arm_ends_at_its_goal() -> None:
    config = robot()
    traj = move(config)
    arm = SimulatedArm(config)
    result = arm.replay(traj, rate=50)
    assert result.ok, result.message
    assert np.max(np.abs(arm.positions() - traj.position(traj.end_time))) < 0.02
    assert set(arm.arms) == set(ARMS)


def test_joint_arrays_are_in_config_order_across_buses() -> None:
    # interleave the buses' joints in the config: each joint must still reach its own goal
    base = robot(2, 3)
    joints = sorted(base.joints, key=lambda j: j.id)  # l0 r0 l1 r1 ...
    config = parse_config(
        {
            "robot": {"name": "mixed"},
            "buses": [{"name": n} for n in base.bus_names],
            "joints": [
                {k: v for k, v in vars(j).items() if v is not None and k != "shadow_ids"}
                for j in joints
            ],
        }
    )
    traj = move(config, 0.8)
    arm = SimulatedArm(config)
    result = arm.replay(traj, rate=50)
    assert result.ok
    bus = arm.bus()
    assert list(bus.joints_of("left_leader")) == [0, 2, 4]  # type: ignore[attr-defined]
    np.testing.assert_allclose(arm.positions(), traj.position(traj.end_time), atol=0.02)


def test_a_silent_bus_stops_every_arm_within_the_acceleration_limits() -> None:
    config = robot()
    traj = move(config, 1.0)
    # every servo of one bus goes silent mid-move: its reads fail, the other three work
    result = replay(traj, config, faults={"right_follower": "silent=*@1.0-30"}, rate=100)
    assert result.reason is StopReason.COMMUNICATION
    cmd = result.trace.command
    stopping = result.trace.stopping
    assert stopping.any()
    first = int(np.argmax(stopping))
    dt = 1.0 / 100
    accel = np.diff(cmd[first - 2 :], n=2, axis=0) / dt**2
    assert np.all(np.abs(accel) <= config.limits.acceleration * (1 + 1e-6) + 1e-6)
    # every arm, not only the silent one, is at rest at the end
    velocity = (cmd[-1] - cmd[-2]) / dt
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)
    moving_at_stop = np.abs(cmd[first] - cmd[first - 1]) / dt
    others = [k for k, n in enumerate(config.joint_names) if not n.startswith("right_follower")]
    assert moving_at_stop[others].max() > 0.1  # they were moving when the stop began


def test_a_hardware_fault_on_one_bus_stops_all_arms() -> None:
    config = robot(2, 3)
    traj = move(config, 1.0)
    result = replay(traj, config, faults={"left_follower": "overload=2@1.0"}, rate=100)
    assert result.reason is StopReason.HARDWARE_FAULT
    assert "left_follower/j1" in result.message
    cmd = result.trace.command
    assert np.allclose(cmd[-1], cmd[-2])  # every arm ends at rest


def test_four_buses_cost_the_slowest_bus_not_the_sum() -> None:
    """Virtual time: four buses' reads overlap, so a cycle costs what one bus costs."""
    one, four = robot(1), robot(4)
    times = {}
    for name, config in (("one", one), ("four", four)):
        arm = SimulatedArm(config)
        with arm.bus() as bus:
            t0 = arm.clock.now()
            for _ in range(20):
                state = bus.read_state()
                bus.write_positions(state.position)
            times[name] = (arm.clock.now() - t0) / 20
    assert times["four"] <= 1.05 * times["one"]
    assert times["one"] > 0.0


def test_period_holds_with_four_buses_at_200_hz() -> None:
    config = robot()
    result = replay(move(config, 0.3), config, rate=200)
    assert result.ok
    assert result.missed_deadlines == 0
    assert result.period_max < 1e-9  # virtual time: every cycle wakes on its deadline


def test_a_lost_port_on_one_bus_is_a_bus_error_naming_it_and_all_lost_is_port_error() -> None:
    class Lost:
        def __init__(self, names, lost):
            self.joint_names, self.lost = names, lost

        def read_state(self):
            if self.lost:
                raise PortError("/dev/x", "gone")
            n = len(self.joint_names)
            from drivers.bus import JointState

            return JointState(0.0, np.zeros(n), np.zeros(n), np.zeros(n), (0,) * n)

    limits = tj.JointLimits([[-1, 1]] * 2, 1.0, 1.0, joint_names=("a", "b"))
    bus = MultiBus({"x": Lost(("a",), True), "y": Lost(("b",), False)}, limits)
    with pytest.raises(BusError, match="read on bus 'x'") as info:
        bus.read_state()
    assert not isinstance(info.value, PortError)
    bus.buses["y"].lost = True  # type: ignore[attr-defined]
    with pytest.raises(PortError):
        bus.read_state()
    bus.close()


def test_buses_must_cover_every_joint_once() -> None:
    class Named:
        def __init__(self, names):
            self.joint_names = names

    limits = tj.JointLimits([[-1, 1]] * 2, 1.0, 1.0, joint_names=("a", "b"))
    with pytest.raises(InvalidInput, match=r"joints \['b'\] are on no bus"):
        MultiBus({"x": Named(("a",))}, limits)
    with pytest.raises(InvalidInput, match="is on two buses"):
        MultiBus({"x": Named(("a", "b")), "y": Named(("b",))}, limits)


def test_open_buses_builds_one_bus_per_config_bus() -> None:
    config = robot(2, 2)
    bus = open_buses(config, lambda sub: SimulatedArm(sub).bus())
    assert isinstance(bus, MultiBus)
    assert tuple(bus.buses) == ("left_leader", "left_follower")
    assert bus.joint_names == config.joint_names


def test_on_close_hold_reaches_every_bus_and_every_arm_keeps_torque() -> None:
    # hermite stream switches a run to "hold" after a repeated signal: on a MultiBus that
    # must reach each bus, or the other arms would drop torque at speed.
    config = robot(n_buses=2, servos=2)
    arm = SimulatedArm(config)
    bus = arm.bus()
    assert bus.on_close == "torque_off"
    assert bus.read_method == "fast sync read"
    with bus:
        bus.on_close = "hold"
    assert [b.on_close for b in bus.buses.values()] == ["hold", "hold"]
    torque = [s.get("torque_enable") for a in arm.arms.values() for s in a.chain.servos]
    assert torque == [1, 1, 1, 1]
