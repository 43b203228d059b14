"""A bus checks its own port numbers when it is built (before any port opens): ``baudrate``
a positive whole number of bit/s, ``latency_ms`` finite and >= 0; the error names the
argument, so the command line can name its option."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from drivers._bus_common import check_port_settings
from drivers.family import make_bus
from trajectory.config import load_config
from trajectory.errors import InvalidInput

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = {"dynamixel": ROOT / "configs" / "arm6.toml", "feetech": ROOT / "configs" / "so101.toml"}


@pytest.mark.parametrize("family", sorted(CONFIGS))
@pytest.mark.parametrize(
    ("keys", "argument"),
    [
        ({"latency_ms": math.nan}, "latency_ms"),
        ({"latency_ms": math.inf}, "latency_ms"),
        ({"latency_ms": -0.5}, "latency_ms"),
        ({"latency_ms": "1"}, "latency_ms"),
        ({"baudrate": 0}, "baudrate"),
        ({"baudrate": -57600}, "baudrate"),
        ({"baudrate": 1.5e6}, "baudrate"),
        ({"baudrate": True}, "baudrate"),
    ],
)
def test_a_bus_refuses_bad_port_numbers_when_built(
    family: str, keys: dict[str, object], argument: str
) -> None:
    config = load_config(CONFIGS[family])
    with pytest.raises(InvalidInput) as err:
        make_bus(config, port="/dev/null", **keys)  # type: ignore[arg-type]
    assert err.value.argument == argument
    assert str(err.value).startswith(f"{argument} must be")


@pytest.mark.parametrize("family", sorted(CONFIGS))
def test_a_bus_is_built_with_good_port_numbers(family: str) -> None:
    config = load_config(CONFIGS[family])
    baud: Any = np.int64(57600)  # numpy's integers are whole numbers too
    bus: Any = make_bus(config, port="/dev/null", baudrate=baud, latency_ms=0)
    assert bus.port is None  # built, not opened
    assert bus.joint_names == config.joint_names


def test_good_numbers_come_back_as_int_and_float() -> None:
    assert check_port_settings(np.int64(57600), 0) == (57600, 0.0)
    assert check_port_settings() == (None, None)
    baud, latency = check_port_settings(1_000_000, 2)
    assert type(baud) is int
    assert type(latency) is float
