"""Faults addressed to one bus of a ``[[buses]]`` robot (``BUS:ITEM``): the grammar, the
split per bus, and the chains they reach (virtual time)."""

from __future__ import annotations

from typing import Any

import pytest

from sim import Faults, SimulatedArm, SimulatedChain
from sim.errors import FaultSpecError, SimConfigError
from sim.multi import faults_by_bus
from tests._helpers import joint_table
from trajectory.config import parse_config


def _joint(name: str, bus: str | None) -> dict[str, Any]:
    return joint_table(name) if bus is None else joint_table(name, bus=bus)


TWO = parse_config(
    {
        "robot": {"name": "pair"},
        "buses": [{"name": "left"}, {"name": "right-arm"}],
        "joints": [_joint("left/j", "left"), _joint("right/j", "right-arm")],
    },
    source="pair.toml",
)
ONE = parse_config({"robot": {"name": "one"}, "joints": [_joint("j", None)]}, source="one.toml")


def test_a_bus_prefix_addresses_one_item_and_round_trips() -> None:
    f = Faults.parse("right-arm:silent=1@1.0-2.0, drop=0.01, left:latency=0.001:1@0.5")
    assert f.buses == ("left", "right-arm")
    assert [r.bus for r in f.rates] == [None, "left"]
    assert [e.bus for e in f.events] == ["right-arm"]
    assert Faults.parse(str(f)) == f
    assert str(f.for_bus("left")) == "drop=0.01,latency=0.001:1@0.5"
    assert str(f.for_bus("right-arm")) == "drop=0.01,silent=1@1.0-2.0"
    assert not f.for_bus("right-arm").buses  # the chain's faults are its own, unaddressed


@pytest.mark.parametrize(
    ("spec", "said"),
    [
        ("x/y:drop=0.1", "fault 'x/y:drop=0.1': 'x/y' is not a bus name"),
        ("left:drop=2", "fault 'left:drop=2': drop is a probability in [0, 1]"),
        ("left:silent=1", "fault 'left:silent=1': expected silent=IDS@START[-END]"),
        ("left:boom=1", "fault 'left:boom=1': unknown kind 'boom'"),
    ],
)
def test_a_bad_item_is_named_with_its_bus(spec: str, said: str) -> None:
    with pytest.raises(FaultSpecError) as err:
        Faults.parse(spec)
    assert str(err.value).startswith(said), str(err.value)


def test_each_bus_gets_its_own_and_the_shared_items() -> None:
    each = faults_by_bus(TWO, "left:overload=1@0.5,drop=0.02")
    assert str(each["left"]) == "drop=0.02,overload=1@0.5"
    assert str(each["right-arm"]) == "drop=0.02"


def test_a_mapping_by_bus_name_still_works() -> None:
    each = faults_by_bus(TWO, {"right-arm": "silent=1@0.0-1.0"})
    assert str(each["right-arm"]) == "silent=1@0.0-1.0"
    assert not each["left"]


@pytest.mark.parametrize(
    ("config", "faults", "said"),
    [
        (TWO, "middle:drop=0.1", "name bus 'middle', which the robot (pair.toml) does not have"),
        (ONE, "left:drop=0.1", "name bus 'left', but the robot (one.toml) has no [[buses]]"),
        (TWO, {"left": "right-arm:drop=0.1"}, "the faults of bus 'left'"),
        (TWO, {"middle": "drop=0.1"}, "faults name unknown buses ['middle']"),
    ],
)
def test_faults_for_a_bus_the_robot_lacks_are_refused(config: Any, faults: Any, said: str) -> None:
    with pytest.raises(SimConfigError) as err:
        faults_by_bus(config, faults)
    assert said in str(err.value), str(err.value)


def test_a_chain_refuses_faults_addressed_to_a_bus() -> None:
    with pytest.raises(FaultSpecError, match="addressed to bus 'left'; one chain is one bus"):
        SimulatedChain.from_config(ONE, faults="left:drop=0.5")


def test_a_fault_on_one_named_bus_hits_only_that_bus() -> None:
    # the same servo ID 1 on both buses: only the addressed one goes silent
    arm = SimulatedArm(TWO, faults="right-arm:silent=1@0.0-100.0")
    left, right = arm.arms["left"].chain, arm.arms["right-arm"].chain
    assert left.faults.active("silent", 1, 1.0) is False
    assert right.faults.active("silent", 1, 1.0) is True


def test_connecting_names_the_silent_servo_on_its_bus_only() -> None:
    from drivers.errors import HermiteError

    arm = SimulatedArm(TWO, faults="right-arm:silent=1@0.0-100.0")
    with pytest.raises(HermiteError) as err:
        arm.bus().__enter__()
    message = str(err.value)
    assert "ID 1 (right/j)" in message, message
    assert "left/j" not in message
