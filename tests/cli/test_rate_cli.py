"""The stream rate of ``hermite stream``, ``replay`` and ``demo``: the config's ``[robot] rate``
unless ``--rate`` says otherwise; a completed run that did not keep its rate is LATE
(exit status 1), not a success. Virtual time throughout."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from hermite import main
from sim.clock import VirtualClock
from tests._helpers import joint_table
from trajectory import plan
from trajectory.config import config_to_toml, load_config, parse_config
from trajectory.trajectory_json import write_trajectory


def _pair_toml() -> str:
    """Two like joints (XM430-W350, ±2 rad, 0.8 rad/s, 3 rad/s², tolerance 0.1 rad), 40 Hz."""
    limits = {"min": -2.0, "max": 2.0, "max_velocity": 0.8, "max_acceleration": 3.0}
    joints = [joint_table(n, id=i, path_tolerance=0.1, **limits) for i, n in ((1, "a"), (2, "b"))]
    return config_to_toml(parse_config({"robot": {"name": "pair", "rate": 40}, "joints": joints}))


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path, Path]:
    """(config with rate = 40, a 2.5 s trajectory, its waypoints CSV)."""
    config = tmp_path / "pair.toml"
    config.write_text(_pair_toml())
    robot = load_config(config)
    points = np.array([[0.0, 0.0], [1.0, -0.8], [0.2, 0.1]])
    traj_path = tmp_path / "move.json"
    write_trajectory(traj_path, plan(points, robot.limits, joint_names=robot.joint_names))
    move = tmp_path / "move.csv"
    move.write_text("a,b\n" + "\n".join(f"{p[0]},{p[1]}" for p in points) + "\n")
    return config, traj_path, move


def _log_rate(log: Path) -> float:
    with open(log, newline="") as f:
        times = [float(row["time"]) for row in csv.DictReader(f)]
    return float(1.0 / np.median(np.diff(times)))


@pytest.mark.parametrize("command", ["stream", "demo"])
@pytest.mark.parametrize(("option", "hz"), [([], 40.0), (["--rate", "25"], 25.0)])
def test_the_configs_rate_is_used_unless_told(
    files: tuple[Path, Path, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    command: str,
    option: list[str],
    hz: float,
) -> None:
    config, traj, move = files
    if command == "stream":
        log = tmp_path / "run.csv"
        argv = ["stream", str(traj), "-c", str(config), "--log", str(log)]
    else:
        log = tmp_path / "demo" / "run.csv"
        argv = ["demo", "-c", str(config), "--move", str(move), "-o", str(log.parent)]
    code = main([*argv, "--virtual", *option])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f" at {hz:g} Hz over " in out  # the summary
    assert _log_rate(log) == pytest.approx(hz, rel=1e-6)


def test_replay_uses_the_configs_rate_unless_told(
    files: tuple[Path, Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    config, traj, _ = files
    assert main(["replay", str(traj), "-c", str(config)]) == 0
    assert " at 40 Hz over " in capsys.readouterr().out
    assert main(["replay", str(traj), "-c", str(config), "--rate", "25"]) == 0
    assert " at 25 Hz over " in capsys.readouterr().out


@pytest.mark.parametrize("command", ["stream", "replay", "demo"])
def test_an_error_about_the_configs_rate_names_its_key(
    files: tuple[Path, Path, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    command: str,
) -> None:
    _, traj, move = files
    config = tmp_path / "slow.toml"  # 5 Hz: a 200 ms period trips the 100 ms Bus Watchdog
    config.write_text(_pair_toml().replace("rate = 40", "rate = 5"))
    argv = {
        "stream": ["stream", str(traj), "--virtual"],
        "replay": ["replay", str(traj)],
        "demo": ["demo", "--move", str(move), "--virtual", "-o", str(tmp_path / "demo")],
    }[command]
    assert main([*argv, "-c", str(config)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(
        f"hermite {command}: error: [robot] rate = 5 in {config}: rate 5 Hz: a period of "
        "200 ms would trip the servos' Bus Watchdog (100 ms)"
    ), err


def test_a_bad_rate_option_is_bad_input(
    files: tuple[Path, Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    config, traj, _ = files
    assert main(["stream", str(traj), "-c", str(config), "--virtual", "--rate", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "--rate" in err


@pytest.fixture
def host_stall(monkeypatch: pytest.MonkeyPatch) -> None:
    """The host stalls for 60 ms once, 1 s into the run: 2 deadlines at 40 Hz go by (the
    Bus Watchdog, 0.1 s by default, does not trip: the stall ends before it)."""
    plain = VirtualClock.sleep_until
    state: dict[str, float] = {}

    def sleep_until(self: VirtualClock, deadline: float) -> None:
        plain(self, deadline)
        first = state.setdefault("first", deadline)
        if "done" not in state and deadline - first >= 1.0:
            state["done"] = 1.0
            self.advance(0.06)

    monkeypatch.setattr(VirtualClock, "sleep_until", sleep_until)


@pytest.mark.usefixtures("host_stall")
@pytest.mark.parametrize("command", ["stream", "replay"])
def test_a_completed_run_that_missed_deadlines_is_late_not_a_success(
    files: tuple[Path, Path, Path], capsys: pytest.CaptureFixture[str], command: str
) -> None:
    config, traj, _ = files
    argv = [command, str(traj), "-c", str(config)]
    code = main([*argv, "--virtual"] if command == "stream" else argv)
    out = capsys.readouterr().out
    assert code == 1, out
    assert "stop: completed" in out
    missed = int(out.split("missed deadlines ")[1].split(",")[0])
    cycles = int(out.split("cycles ")[1].split(" ")[0])
    assert missed >= 2
    assert missed > 0.01 * cycles
    assert f"LATE: rate not kept: {missed} deadlines missed in {cycles} cycles" in out
    assert "ABORTED" not in out
    assert "STOPPED" not in out


@pytest.mark.usefixtures("host_stall")
def test_the_demo_says_late_and_exits_1(
    files: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config, _, move = files
    argv = ["demo", "-c", str(config), "--move", str(move), "--virtual", "-o", str(tmp_path)]
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 1, out
    assert "LATE: rate not kept: " in out
    assert "look at" not in out  # the success line


def test_aloha_streams_at_its_50_hz_with_an_aligned_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    aloha_path = Path(__file__).resolve().parents[2] / "configs" / "aloha.toml"
    aloha = load_config(aloha_path)
    n = aloha.n_joints
    points = np.vstack([np.zeros(n), np.full(n, 0.2), np.zeros(n)])
    traj = tmp_path / "aloha.json"
    write_trajectory(traj, plan(points, aloha.limits, joint_names=aloha.joint_names))
    assert main(["stream", str(traj), "-c", str(aloha_path), "--virtual"]) == 0
    out = capsys.readouterr().out
    assert " at 50 Hz over " in out
    lines = out.splitlines()
    header = next(k for k, line in enumerate(lines) if line.startswith("joint "))
    rows = lines[header + 1 : header + 1 + n]
    assert [row.split()[0] for row in rows] == list(aloha.joint_names)
    # one column per number: each row's numbers end where the header's titles end
    ends = [lines[header].index(t) + len(t) for t in ("rms err", "max err", "margin", "goal err")]
    for row in rows:
        assert [row[e - 1] != " " for e in ends] == [True] * 4, row
        assert len(row) == ends[-1], row
