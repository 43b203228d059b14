"""``sim.replay`` streams at the config's ``[robot] rate`` unless told a rate, like the CLI."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

import sim
from trajectory import plan
from trajectory.config import load_config

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def arm6_at_50hz():  # type: ignore[no-untyped-def]
    return replace(load_config(ROOT / "configs" / "arm6.toml"), rate=50.0)


def _short_move(config):  # type: ignore[no-untyped-def]
    start = [0.0] * config.n_joints
    end = [0.2] * config.n_joints
    return plan([start, end], config.limits, joint_names=config.joint_names)


@pytest.mark.parametrize(("rate", "expected"), [(None, 50.0), (125.0, 125.0)])
def test_replay_rate_defaults_to_the_config(arm6_at_50hz, rate, expected) -> None:  # type: ignore[no-untyped-def]
    result = sim.replay(_short_move(arm6_at_50hz), arm6_at_50hz, rate=rate)
    assert result.rate == expected
    # the cycles on the trace are one period apart on the virtual clock
    times = result.trace.time
    assert times[1] - times[0] == pytest.approx(1.0 / expected)


def test_a_config_without_rate_streams_at_100hz() -> None:
    config = load_config(ROOT / "configs" / "arm6.toml")
    assert config.rate is None
    assert sim.replay(_short_move(config), config).rate == 100.0
