"""``[robot] rate``: the stream rate a config states (ALOHA: 50 Hz), checked on load."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests._helpers import joint_table
from trajectory.config import config_to_toml, load_config, parse_config
from trajectory.errors import InvalidInput

ROOT = Path(__file__).resolve().parents[2]


def _robot(**robot: object) -> dict[str, object]:
    return {"robot": {"name": "r", **robot}, "joints": [joint_table()]}


def test_aloha_states_its_50_hz() -> None:
    assert load_config(ROOT / "configs" / "aloha.toml").rate == 50.0


def test_no_rate_leaves_it_to_the_command() -> None:
    assert parse_config(_robot()).rate is None
    assert load_config(ROOT / "configs" / "arm6.toml").rate is None


@pytest.mark.parametrize("rate", [50, 200.0, 12.5])
def test_rate_round_trips_through_toml(rate: float, tmp_path: Path) -> None:
    config = parse_config(_robot(rate=rate))
    assert config.rate == float(rate)
    path = tmp_path / "r.toml"
    path.write_text(config_to_toml(config))
    assert load_config(path) == config
    assert load_config(path).rate == float(rate)


def test_each_bus_keeps_the_robots_rate() -> None:
    aloha = load_config(ROOT / "configs" / "aloha.toml")
    assert {aloha.for_bus(name).rate for name in aloha.bus_names} == {50.0}


@pytest.mark.parametrize(
    ("rate", "rule"),
    [
        (0, "rate must be positive (Hz), got 0"),
        (-50, "rate must be positive (Hz), got -50"),
        (math.inf, "rate must be finite (Hz)"),
        (math.nan, "rate must be finite (Hz)"),
        ("50", "rate must be a number (Hz), got '50' (str)"),
        (True, "rate must be a number (Hz), got True (bool)"),
    ],
)
def test_a_bad_rate_is_refused_naming_file_table_and_rule(rate: object, rule: str) -> None:
    with pytest.raises(InvalidInput) as err:
        parse_config(_robot(rate=rate), source="arm.toml")
    assert str(err.value).startswith(f"arm.toml: [robot]: {rule}"), str(err.value)


def test_a_misspelt_robot_key_is_refused() -> None:
    with pytest.raises(InvalidInput, match="unknown key 'rates'; did you mean 'rate'"):
        parse_config(_robot(rates=50))
