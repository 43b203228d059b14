"""The servo rules of a config on the command line: every command that reads the config
refuses it with one line naming the file, the joint or bus and the rule (exit 2), before
anything is planned, served or moved."""

from __future__ import annotations

from pathlib import Path

import pytest

from hermite import main

HEAD = '[robot]\nname = "r"\n'
JOINT = """
[[joints]]
name = "{name}"
{ids}
model = "{model}"
min = {lo}
max = {hi}
max_velocity = 2.0
max_acceleration = 5.0
{extra}
"""


def _joint(
    name: str = "wrist",
    ids: str = "id = 1",
    model: str = "XM430-W350",
    lo: float = -1.0,
    hi: float = 1.0,
    extra: str = "",
) -> str:
    return JOINT.format(name=name, ids=ids, model=model, lo=lo, hi=hi, extra=extra)


CASES = {
    "beyond one turn": (
        HEAD + _joint(lo=-3.5, hi=3.0),
        "joint 'wrist': in position mode the servo turns once (ticks 0..4095",
    ),
    "mode the model lacks": (
        HEAD + _joint(model="XC430-W150", extra='operating_mode = "current_based_position"'),
        "joint 'wrist': XC430-W150 has no current_based_position mode",
    ),
    "two buses on one port": (
        HEAD
        + '[[buses]]\nname = "a"\nport = "/dev/ttyUSB0"\n'
        + '[[buses]]\nname = "b"\nport = "/dev/ttyUSB0"\n'
        + _joint(extra='bus = "a"')
        + _joint(name="elbow", extra='bus = "b"'),
        "buses[1] ('b'): port '/dev/ttyUSB0' is already the port of buses[0] ('a')",
    ),
    "shadow_reverse without a shadow": (
        HEAD + _joint(extra="shadow_reverse = true"),
        "joints[0] ('wrist'): shadow_reverse applies to a joint with a shadow servo",
    ),
    "feetech shadow servo": (
        HEAD + '[bus]\nfamily = "feetech"\n' + _joint(ids="ids = [1, 2]", model="STS3215"),
        "joint 'wrist': ids = [1, 2], but Feetech STS servos have no Secondary ID",
    ),
    "feetech current limit": (
        HEAD
        + '[bus]\nfamily = "feetech"\n'
        + _joint(
            model="STS3215",
            extra='operating_mode = "current_based_position"\ncurrent_limit = 0.5',
        ),
        "joint 'wrist': STS3215 has no current_based_position mode",
    ),
    "three ids": (
        HEAD + _joint(ids="ids = [2, 3, 4]"),
        "joints[0] ('wrist'): ids [2, 3, 4] name 3 servos",
    ),
}


@pytest.fixture
def waypoints(tmp_path: Path) -> Path:
    path = tmp_path / "move.csv"
    path.write_text("wrist\n0.0\n0.5\n")
    return path


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("command", ["plan", "sim serve", "stream"])
def test_each_command_refuses_the_config_in_one_line(
    case: str,
    command: str,
    tmp_path: Path,
    waypoints: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    text, rule = CASES[case]
    config = tmp_path / "robot.toml"
    config.write_text(text)
    argv = {
        "plan": ["plan", str(waypoints), "-c", str(config), "-o", str(tmp_path / "t.json")],
        "sim serve": ["sim", "serve", "-c", str(config)],
        "stream": ["stream", str(tmp_path / "t.json"), "-c", str(config), "--virtual"],
    }[command]
    if command == "stream":  # a trajectory file that is fine: the config is what is wrong
        (tmp_path / "t.json").write_text("{}")
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1, captured.err
    assert str(config) in captured.err
    assert rule in captured.err, captured.err
    assert not (tmp_path / "t.json").exists() or command == "stream"
