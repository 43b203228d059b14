"""`hermite calibrate` writes the whole input config back, with only the calibrated keys new.

The sweep runs in-process on the simulated chain and its virtual clock (a scripted hand,
:class:`sim.hand.Hand`, moves the shafts; shadow servos move with their primaries). Oracle:
the input and the written config, both read with :func:`trajectory.config.load_config`, agree
on every field of the robot, its buses and every joint except the calibrated joints'
``offset``, ``min`` and ``max``; those match the ranges the hand swept.
"""

from __future__ import annotations

import math
import re
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest

import drivers.clock
import drivers.family
from drivers.calibration import calibrate_bus, calibrated_config
from hermite import main
from sim import InProcessPort, SimulatedChain
from sim.hand import Hand
from trajectory.config import JointConfig, RobotConfig, load_config, write_config
from trajectory.errors import InvalidInput

ROOT = Path(__file__).resolve().parents[2]
ALOHA = ROOT / "configs" / "aloha.toml"
SO101 = ROOT / "configs" / "so101.toml"
STEP = 2 * math.pi / 4096
CALIBRATED = {"offset", "min", "max"}
SWEEP_S = 4.0


def hand_for(config: RobotConfig) -> tuple[Hand, dict[str, tuple[float, float]]]:
    """A there-and-back move of every servo (shadows mirrored as they are mounted)."""
    spec, ranges = [], {}
    for k, joint in enumerate(config.joints):
        lo, hi = 1000.0 + 40 * k, 3000.0 - 30 * k
        ranges[joint.name] = (lo, hi)
        spec.append(f"{joint.id}:{lo}-{hi}@0-{SWEEP_S}")
        for sid in joint.shadow_ids:
            a, b = (4096 - lo, 4096 - hi) if joint.shadow_reverse else (lo, hi)
            spec.append(f"{sid}:{a}-{b}@0-{SWEEP_S}")
    return Hand.parse(",".join(spec)), ranges


def sim_chain(part: RobotConfig) -> tuple[SimulatedChain, dict[str, tuple[float, float]]]:
    chain = SimulatedChain.from_config(part)
    chain.hand, ranges = hand_for(part)
    return chain, ranges


def assert_kept(old: RobotConfig, new: RobotConfig, calibrated: dict[str, Any]) -> None:
    """Every field equal except the calibrated joints' offset/min/max (checked on range)."""
    assert (new.name, new.rate, new.bus, new.buses) == (old.name, old.rate, old.bus, old.buses)
    assert new.joint_names == old.joint_names
    for a, b in zip(old.joints, new.joints, strict=True):
        for f in fields(JointConfig):
            if a.name in calibrated and f.name in CALIBRATED:
                continue
            assert getattr(b, f.name) == getattr(a, f.name), (a.name, f.name)
        if a.name in calibrated:
            lo, hi = calibrated[a.name]
            assert b.max - b.min == pytest.approx((hi - lo) * STEP, abs=3 * STEP), a.name
        else:
            assert b == a


def test_one_bus_of_aloha_calibrates_into_the_whole_config(tmp_path: Path) -> None:
    whole = load_config(ALOHA)
    part = whole.for_bus("left_follower")
    assert any(j.shadow_ids for j in part.joints)  # the case this test is about
    assert any(j.current_limit is not None for j in part.joints)
    chain, ranges = sim_chain(part)
    clock = chain.clock
    from drivers import DynamixelBus

    bus = DynamixelBus(part, port=InProcessPort(chain), clock=clock)
    bus.open(configure=False)
    start = clock.now()
    try:
        _, cals = calibrate_bus(
            bus, clock, part.joints, until=lambda _: clock.now() - start >= SWEEP_S, period=0.02
        )
    finally:
        bus.close()
    out = tmp_path / "aloha_cal.toml"
    write_config(out, calibrated_config(whole, cals))
    assert_kept(whole, load_config(out), ranges)


def test_a_calibration_of_a_joint_the_robot_lacks_is_refused() -> None:
    whole = load_config(ALOHA)
    from drivers.calibration import JointCalibration

    stray = JointCalibration(whole.for_bus("left_leader").joints[0], None, 0.0, 1.0)
    other = load_config(SO101)
    with pytest.raises(InvalidInput, match="left_leader/waist"):
        calibrated_config(other, [stray])


@pytest.fixture
def simulated_port(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """`hermite calibrate` on the in-process simulator and its virtual clock."""
    made: dict[str, Any] = {}
    make_bus = drivers.family.make_bus

    def fake_make_bus(config: RobotConfig, **kw: Any) -> Any:
        chain, ranges = sim_chain(config)
        made.update(config=config, ranges=ranges, port=kw["port"], chain=chain)
        clock.chain = chain
        return make_bus(config, **{**kw, "port": InProcessPort(chain), "clock": chain.clock})

    class clock:  # the CLI's clock is the chain's: built first, bound when the bus is made
        chain: SimulatedChain | None = None

        def now(self) -> float:
            assert self.chain is not None
            return self.chain.clock.now()

        def sleep_until(self, deadline: float) -> None:
            assert self.chain is not None
            self.chain.clock.sleep_until(deadline)

    monkeypatch.setattr(drivers.family, "make_bus", fake_make_bus)
    monkeypatch.setattr(drivers.clock, "MonotonicClock", clock)
    return made


@pytest.mark.parametrize(
    ("config", "bus"), [(SO101, None), (ALOHA, "right_follower"), (ALOHA, "left_leader")]
)
def test_calibrate_cli_keeps_every_key_but_the_calibrated_ones(
    config: Path,
    bus: str | None,
    simulated_port: dict[str, Any],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "cal.toml"
    args = ["calibrate", "-c", str(config), "--port", "/dev/fake0", "-o", str(out)]
    args += ["--duration", str(SWEEP_S)] + (["--bus", bus] if bus else [])
    code = main(args)
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert simulated_port["port"] == "/dev/fake0"
    old = load_config(config)
    part = simulated_port["config"]
    assert part.joint_names == (old.for_bus(bus).joint_names if bus else old.joint_names)
    assert_kept(old, load_config(out), simulated_port["ranges"])


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ([], r"4 buses \(left_leader, .*right_follower\).*--bus NAME"),
        (
            ["--bus", "middle"],
            r"^hermite calibrate: error: --bus middle: no bus 'middle'.*left_leader",
        ),
    ],
)
def test_calibrate_cli_refuses_a_multi_bus_config_without_a_known_bus(
    extra: list[str], expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cal.toml"
    code = main(["calibrate", "-c", str(ALOHA), "--port", "/dev/null", "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert re.search(expected, err.strip()), err
    assert not out.exists()


def test_calibrate_cli_refuses_bus_on_a_single_bus_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["calibrate", "-c", str(SO101), "--bus", "x", "-o", str(tmp_path / "c.toml")])
    err = capsys.readouterr().err
    assert code == 2
    assert "drop --bus" in err
    assert len(err.strip().splitlines()) == 1


def test_calibrate_cli_keeps_a_single_bus_robots_rate(
    simulated_port: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = SO101.read_text()
    config = tmp_path / "so101_30hz.toml"
    config.write_text(text.replace('name = "so101"', 'name = "so101"\nrate = 30', 1))
    assert load_config(config).rate == 30
    out = tmp_path / "cal.toml"
    args = ["calibrate", "-c", str(config), "--port", "/dev/fake0", "-o", str(out)]
    assert main([*args, "--duration", str(SWEEP_S)]) == 0, capsys.readouterr().err
    assert_kept(load_config(config), load_config(out), simulated_port["ranges"])
