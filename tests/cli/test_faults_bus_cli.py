"""``--faults BUS:ITEM`` on the command line: on a robot with ``[[buses]]`` a fault goes
to the named bus only (``hermite stream --virtual``, ``hermite replay``, ``hermite sim
serve``); ``sim serve`` names each pty's bus."""

from __future__ import annotations

from pathlib import Path

import dynamixel_sdk as sdk
import numpy as np
import pytest

from hermite import main
from sim import spawn_server
from tests._helpers import more_lines, stop_served
from trajectory import plan
from trajectory.config import load_config
from trajectory.trajectory_json import write_trajectory

TOML = """\
[robot]
name = "pair"

[[buses]]
name = "left"

[[buses]]
name = "right"
"""
JOINT = """
[[joints]]
name = "{bus}/j"
id = 1
model = "XM430-W350"
bus = "{bus}"
min = -2.0
max = 2.0
max_velocity = 1.5
max_acceleration = 4.0
"""


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    config = tmp_path / "pair.toml"
    config.write_text(TOML + JOINT.format(bus="left") + JOINT.format(bus="right"))
    robot = load_config(config)
    traj = tmp_path / "move.json"
    points = np.array([[0.0, 0.0], [1.0, -1.0], [0.0, 0.0]])
    write_trajectory(traj, plan(points, robot.limits, joint_names=robot.joint_names))
    return config, traj


@pytest.mark.parametrize("bus", ["left", "right"])
@pytest.mark.parametrize("command", ["stream", "replay"])
def test_an_overload_on_one_named_bus_stops_on_that_bus_only(
    files: tuple[Path, Path], capsys: pytest.CaptureFixture[str], bus: str, command: str
) -> None:
    config, traj = files
    other = "right" if bus == "left" else "left"
    argv = [command, str(traj), "-c", str(config), "--faults", f"{bus}:overload=1@0.8"]
    assert main([*argv, "--virtual"] if command == "stream" else argv) == 1
    out = capsys.readouterr().out
    assert "stop: hardware_fault" in out
    stop = out.split("stop: hardware_fault", 1)[1].splitlines()[0]
    assert f"hardware error on {bus}/j" in stop, stop  # the same ID on the other bus: fine
    assert f"{other}/j" not in stop


def test_an_unaddressed_fault_reaches_every_bus(
    files: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    config, traj = files
    argv = ["stream", str(traj), "-c", str(config), "--virtual", "--faults", "overload=1@0.8"]
    assert main(argv) == 1
    stop = capsys.readouterr().out.split("stop: hardware_fault", 1)[1].splitlines()[0]
    assert "left/j" in stop
    assert "right/j" in stop


@pytest.mark.parametrize("command", ["stream", "sim serve", "replay"])
def test_a_bus_the_robot_lacks_is_a_one_line_error(
    files: tuple[Path, Path], capsys: pytest.CaptureFixture[str], command: str
) -> None:
    config, traj = files
    faults = ["--faults", "middle:drop=0.1"]
    argv = {
        "stream": ["stream", str(traj), "-c", str(config), "--virtual", *faults],
        "sim serve": ["sim", "serve", "-c", str(config), *faults],
        "replay": ["replay", str(traj), "-c", str(config), *faults],
    }[command]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "name bus 'middle', which the robot" in err
    assert "its buses: left, right" in err


def test_help_documents_the_bus_prefix(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["sim", "serve", "--help"], ["stream", "--help"], ["replay", "--help"]):
        assert main(argv) == 0
        assert "BUS:ITEM" in capsys.readouterr().out, argv


@pytest.mark.realtime
@pytest.mark.timeout(60)
def test_sim_serve_names_each_bus_and_faults_only_the_named_one(
    files: tuple[Path, Path],
) -> None:
    config, _ = files
    served = spawn_server(config, "--faults", "right:silent=1@0-600")
    try:
        lines = [served.banner, *more_lines(served.process, 1)]
        assert len(lines) == 2, "the server printed one pty line for two buses"
        assert [line.rsplit(" ", 1)[0] for line in lines] == [
            "serving 1 servos on bus left:",
            "serving 1 servos on bus right:",
        ]
        answers = []
        for line in lines:
            port = sdk.PortHandler(line.split()[-1])
            assert port.openPort()
            ph = sdk.PacketHandler(2.0)
            try:  # five tries: the stock SDK's timeout is shorter than a loaded server's stall
                pings = [ph.ping(port, 1)[1] for _ in range(5)]
            finally:
                port.closePort()
            answers.append(sdk.COMM_SUCCESS if sdk.COMM_SUCCESS in pings else set(pings))
        # the left bus answers; the right one is silent every time
        assert answers == [sdk.COMM_SUCCESS, {sdk.COMM_RX_TIMEOUT}]
    finally:
        stop_served(served.process)
