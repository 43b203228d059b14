"""Config rules a servo imposes, refused when the config is read (library and CLI alike):
one servo turn in position mode, an operating mode the model has, one adapter per bus, at
most one shadow servo (none on Feetech STS), ``shadow_reverse`` only with a shadow."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings

from drivers.dynamixel.models import MODELS
from drivers.family import check_models
from drivers.units import JointUnits, UnitConverter
from tests._helpers import joint_table, mounted_limits
from trajectory.config import parse_config
from trajectory.errors import InvalidInput

STEP = 2 * math.pi / 4096  # one tick


def _joint(**keys: Any) -> dict[str, Any]:
    return joint_table(**{"name": "wrist", **keys})


def _config(*joints: dict[str, Any], family: str = "dynamixel", **top: Any) -> Any:
    data = {"robot": {"name": "r"}, "joints": list(joints) or [_joint()], **top}
    if family != "dynamixel":
        data["bus"] = {"family": family}
    return parse_config(data, source="arm.toml")


# ------------------------------------------------------------------ one turn, position mode


@pytest.mark.parametrize(
    ("keys", "ticks"),
    [
        ({"min": -3.5, "max": 3.0}, "-233..4003"),
        ({"min": -3.0, "max": math.pi}, "93..4096"),
        ({"min": 0.0, "max": 2.0, "offset": 1.5}, "3026..4329"),
        ({"min": -2.0, "max": 2.0, "direction": -1, "offset": -1.5}, "-233..2373"),
    ],
)
def test_position_mode_limits_beyond_one_turn_are_refused(
    keys: dict[str, float], ticks: str
) -> None:
    config = _config(_joint(**keys))  # the file itself is well-formed
    with pytest.raises(InvalidInput) as err:
        check_models(config)
    message = str(err.value)
    assert message.startswith("arm.toml: joint 'wrist': in position mode the servo turns once")
    assert f"map to ticks {ticks};" in message
    assert "extended_position" in message


def test_the_same_limits_pass_in_extended_position_mode() -> None:
    check_models(_config(_joint(min=-6.0, max=6.0, operating_mode="extended_position")))


def test_a_full_turn_just_inside_passes() -> None:
    check_models(_config(_joint(min=-math.pi, max=math.pi - STEP)))


def test_feetech_limits_beyond_one_turn_are_refused() -> None:
    config = _config(_joint(model="STS3215", min=-3.3, max=1.0), family="feetech")
    with pytest.raises(InvalidInput, match="STS servos have no multi-turn mode"):
        check_models(config)


@settings(max_examples=200, deadline=None)
@given(**mounted_limits(lo=(-7.0, 7.0), width=7.0, offset=2.0))
def test_the_rule_is_what_ticks_0_to_4095_represent(
    lo: float, width: float, offset: float, direction: int
) -> None:
    config = _config(_joint(min=lo, max=lo + width, offset=offset, direction=direction))
    # oracle: the servo angles of both limits, within [-pi, pi) as ticks 0..4095 (rounded in)
    ends = sorted(direction * q + offset for q in (lo, lo + width))
    first, last = math.ceil(ends[0] / STEP + 2048 - 1e-9), math.floor(ends[1] / STEP + 2048 + 1e-9)
    fits = first >= 0 and last <= 4095
    try:
        check_models(config)
    except InvalidInput:
        assert not fits
    else:
        assert fits
        units = UnitConverter([JointUnits(offset=offset, direction=direction)])
        a, b = units.tick_limits(np.array([lo]), np.array([lo + width]))
        item = MODELS["XM430-W350"].items["max_position_limit"]
        assert item.min <= a[0] <= b[0] <= item.max


# ------------------------------------------------------------------ operating modes


def test_current_based_mode_on_a_model_without_current_sensing_is_refused() -> None:
    config = _config(_joint(model="XC430-W150", operating_mode="current_based_position"))
    with pytest.raises(InvalidInput) as err:
        check_models(config)
    assert str(err.value) == (
        "arm.toml: joint 'wrist': XC430-W150 has no current_based_position mode "
        "(its modes: position, extended_position)"
    )
    assert err.value.argument == "operating_mode"


def test_feetech_has_position_mode_only() -> None:
    config = _config(_joint(model="STS3215", operating_mode="extended_position"), family="feetech")
    with pytest.raises(InvalidInput, match="STS3215 has no extended_position mode"):
        check_models(config)


@pytest.mark.parametrize("reverse", [False, True])
def test_feetech_has_no_shadow_servos(reverse: bool) -> None:
    joint = _joint(model="STS3215", ids=[1, 2], shadow_reverse=reverse)
    del joint["id"]
    with pytest.raises(InvalidInput) as err:
        check_models(_config(joint, family="feetech"))
    assert str(err.value).startswith(
        "arm.toml: joint 'wrist': ids = [1, 2], but Feetech STS servos have no Secondary ID"
    )
    assert err.value.argument == "ids"


def test_a_feetech_bus_built_directly_applies_the_same_rules() -> None:
    """A library user who builds the bus without ``check_models`` gets the same refusals."""
    from drivers.feetech.bus import FeetechBus

    joint = _joint(model="STS3215", ids=[1, 2])
    del joint["id"]
    with pytest.raises(InvalidInput, match="Feetech STS servos have no Secondary ID"):
        FeetechBus(_config(joint, family="feetech"), port="/dev/null-never-opened")
    moded = _joint(model="STS3215", operating_mode="extended_position")
    with pytest.raises(InvalidInput, match="STS3215 has no extended_position mode"):
        FeetechBus(_config(moded, family="feetech"), port="/dev/null-never-opened")


def test_a_dynamixel_shadow_servo_passes() -> None:
    joint = _joint(ids=[1, 2], shadow_reverse=True)
    del joint["id"]
    check_models(_config(joint))


@pytest.mark.parametrize("mode", ["position", "current_based_position"])
def test_feetech_has_no_current_limit(mode: str) -> None:
    joint = _joint(model="STS3215", current_limit=0.5, operating_mode=mode)
    with pytest.raises(InvalidInput, match="current_based_position"):
        check_models(_config(joint, family="feetech"))


# ------------------------------------------------------------------ the file's own rules


def test_two_buses_on_one_port_are_refused() -> None:
    buses = [
        {"name": "left", "port": "/dev/ttyUSB0"},
        {"name": "right", "port": "/dev/./ttyUSB0"},
    ]
    joints = [_joint(bus="left"), _joint(name="elbow", bus="right")]
    with pytest.raises(InvalidInput) as err:
        _config(*joints, buses=buses)
    assert str(err.value).startswith(
        "arm.toml: buses[1] ('right'): port '/dev/./ttyUSB0' is already the port of "
        "buses[0] ('left'); each bus is its own adapter"
    )


def test_buses_without_ports_or_on_different_ports_pass() -> None:
    joints = [_joint(bus="left"), _joint(name="elbow", bus="right")]
    for ports in ((None, None), ("/dev/ttyUSB0", "/dev/ttyUSB1"), ("/dev/ttyUSB0", None)):
        buses = [
            {"name": n} | ({} if p is None else {"port": p})
            for n, p in zip(("left", "right"), ports, strict=True)
        ]
        assert _config(*joints, buses=buses).bus_names == ("left", "right")


def test_shadow_reverse_on_a_single_servo_joint_is_refused() -> None:
    with pytest.raises(InvalidInput) as err:
        _config(_joint(id=4, shadow_reverse=True))
    assert str(err.value) == (
        "arm.toml: joints[0] ('wrist'): shadow_reverse applies to a joint with a shadow "
        "servo (ids = [primary, shadow]); this joint has one servo (id = 4)"
    )


def test_shadow_reverse_with_a_shadow_passes() -> None:
    joint = _joint(ids=[2, 3], shadow_reverse=True)
    del joint["id"]
    assert _config(joint).joints[0].shadow_ids == (3,)


@pytest.mark.parametrize("ids", [[2, 3, 4], [2, 3, 4, 5]])
def test_three_or_more_ids_are_refused(ids: list[int]) -> None:
    joint = _joint(ids=ids)
    del joint["id"]
    with pytest.raises(InvalidInput) as err:
        _config(joint)
    assert str(err.value) == (
        f"arm.toml: joints[0] ('wrist'): ids {ids} name {len(ids)} servos; a joint has one "
        "servo (id = N) or a primary and one shadow (ids = [primary, shadow])"
    )
