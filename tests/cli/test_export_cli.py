"""Issue 14 on the command line: --urdf/--joint-limits, hermite export --ros-goal, --dwell,
--time-format and --fit-tolerance, end to end in process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from hermite import main
from tests.cli._cli import one_error_line
from trajectory.config_sources import load_robot
from trajectory.limits import check
from trajectory.trajectory_json import read_trajectory

ROOT = Path(__file__).resolve().parents[2]
ARM6 = ROOT / "configs" / "arm6.toml"
WAVE = ROOT / "configs" / "moves" / "wave.csv"
FIX = ROOT / "tests" / "fixtures" / "urdf"
SO101, SO101_TOML = FIX / "so101.urdf", FIX / "so101.toml"
FANUC, FANUC_YAML = FIX / "fanuc_m10ia.urdf", FIX / "fanuc_joint_limits.yaml"
ARM6_JOINTS = "base,shoulder,elbow,wrist_pitch,wrist_roll,gripper"


def _write_csv(path: Path, header: str, rows: np.ndarray) -> Path:
    lines = [header] + [",".join(repr(float(x)) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------- URDF options


def test_plan_and_check_with_urdf_and_moveit_yaml(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    wp = _write_csv(
        tmp_path / "fanuc.csv",
        ",".join(f"joint_{i}" for i in range(1, 7)),
        np.array([[0.0] * 6, [0.5, 0.3, -0.2, 1.0, -1.0, 2.0], [0.0] * 6]),
    )
    out = tmp_path / "fanuc.json"
    argv = ["--urdf", str(FANUC), "--joint-limits", str(FANUC_YAML)]
    assert main(["plan", str(wp), *argv, "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "skipped fixed joint 'joint_6-tool0'" in text
    config, _ = load_robot(urdf=FANUC, joint_limits=FANUC_YAML)
    assert check(read_trajectory(out), config.limits).ok
    # the URDF has no acceleration limits: the YAML's (2.094 rad/s² on joint_6) is used
    assert "acceleration   1.000  joint_6" in text
    assert "vs limit 2.094)" in text
    assert main(["check", str(out), *argv]) == 0
    assert "OK: within every limit" in capsys.readouterr().out


def test_urdf_without_acceleration_is_one_line_saying_where(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    wp = _write_csv(tmp_path / "so.csv", "shoulder_pan,gripper", np.array([[0.0, 0.0]] * 2))
    assert main(["plan", str(wp), "--urdf", str(SO101)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert "joint 'gripper' has no acceleration limit" in line
    assert "--joint-limits" in line
    assert "[[joints]]" in line


def test_so101_toml_beside_its_urdf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    names = "shoulder_pan,shoulder_lift,elbow_flex,wrist_flex,wrist_roll,gripper"
    wp = _write_csv(tmp_path / "so.csv", names, np.array([[0.0] * 6, [1.0, 0.5, -0.5, 0, 0, 1.0]]))
    out = tmp_path / "so.json"
    assert main(["plan", str(wp), "-c", str(SO101_TOML), "--urdf", str(SO101), "-o", str(out)]) == 0
    assert "for so101 (6 joints: shoulder_pan, " in capsys.readouterr().out
    traj = read_trajectory(out)
    # shoulder_pan: the TOML's 4 rad/s over the URDF's 10 rad/s
    assert np.abs(traj.velocity(np.linspace(0, traj.duration, 400))[:, 0]).max() <= 4.0 + 1e-9


def test_plot_with_urdf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    wp = _write_csv(
        tmp_path / "f.csv",
        ",".join(f"joint_{i}" for i in range(1, 7)),
        np.array([[0.0] * 6, [0.5, 0.3, -0.2, 1.0, -1.0, 2.0]]),
    )
    robot = ["--urdf", str(FANUC), "--joint-limits", str(FANUC_YAML)]
    traj, png = tmp_path / "f.json", tmp_path / "f.png"
    assert main(["plan", str(wp), *robot, "-o", str(traj)]) == 0
    assert main(["plot", str(traj), *robot, "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_robot_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "t.json"]) == 2
    line = one_error_line(capsys.readouterr().err, "check")
    assert "required: -c/--config (or --urdf FILE" in line


# --------------------------------------------------------------------------- export


def test_export_ros_goal_is_send_goal_yaml(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traj_path = tmp_path / "wave.json"
    assert main(["plan", str(WAVE), "-c", str(ARM6), "-o", str(traj_path)]) == 0
    config_text = ARM6.read_text().replace(
        'name = "base"\n', 'name = "base"\npath_tolerance = 0.2\ngoal_tolerance = 0.02\n', 1
    )
    config = tmp_path / "arm6.toml"
    config.write_text(config_text)
    capsys.readouterr()
    goal_path = tmp_path / "goal.yaml"
    argv = ["export", str(traj_path), "--ros-goal", "-c", str(config), "-o", str(goal_path)]
    assert main([*argv, "--goal-time-tolerance", "0.5"]) == 0
    assert "wrote" in capsys.readouterr().out
    goal = yaml.safe_load(goal_path.read_text())
    traj = read_trajectory(traj_path)
    points = goal["trajectory"]["points"]
    assert goal["trajectory"]["joint_names"] == ARM6_JOINTS.split(",")
    assert len(points) == traj.n_segments + 1
    assert np.array_equal([p["positions"] for p in points], traj.positions)
    assert goal["path_tolerance"] == [
        {"name": "base", "position": 0.2, "velocity": 0.0, "acceleration": 0.0}
    ]
    assert goal["goal_tolerance"][0]["position"] == 0.02
    assert goal["goal_time_tolerance"] == {"sec": 0, "nanosec": 500000000}
    # without -o the YAML goes to stdout, nothing else
    assert main(["export", str(traj_path), "--ros-goal"]) == 0
    assert yaml.safe_load(capsys.readouterr().out)["trajectory"] == goal["trajectory"]


def test_export_refuses_a_trajectory_beyond_the_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fast = tmp_path / "fast.json"
    fast.write_text(
        json.dumps(
            {
                "joint_names": ARM6_JOINTS.split(","),
                "points": [
                    {"positions": [0.0] * 6, "velocities": [0.0] * 6, "time_from_start": 0},
                    {"positions": [2.0] + [0.0] * 5, "velocities": [0.0] * 6,
                     "time_from_start": 0.2},
                ],
            }
        )
    )  # fmt: skip
    out = tmp_path / "goal.yaml"
    assert main(["export", str(fast), "--ros-goal", "-c", str(ARM6), "-o", str(out)]) == 1
    assert "not exported" in capsys.readouterr().out
    assert not out.exists()


def test_export_needs_a_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(tmp_path / "x.json")]) == 2
    assert "--ros-goal" in one_error_line(capsys.readouterr().err, "export")


# --------------------------------------------------------------------------- repeats, dwell


def test_repeated_waypoint_merged_or_dwell(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rows = np.zeros((4, 6))
    rows[1:3, 0] = 0.5  # waypoint 1 repeated
    rows[3, 0] = 1.0
    wp = _write_csv(tmp_path / "rep.csv", ARM6_JOINTS, rows)
    out = tmp_path / "rep.json"
    assert main(["plan", str(wp), "-c", str(ARM6), "-o", str(out)]) == 0
    assert "1 repeated waypoint merged" in capsys.readouterr().out
    times = [p["time_from_start"] for p in json.loads(out.read_text())["points"]]
    assert len(times) == 3
    assert times == sorted(set(times))
    argv = ["plan", str(wp), "-c", str(ARM6), "-o", str(out), "--dwell", "0.4"]
    assert main([*argv, "--time-format", "duration"]) == 0
    stamps = [p["time_from_start"] for p in json.loads(out.read_text())["points"]]
    ns = [s["sec"] * 10**9 + s["nanosec"] for s in stamps]
    assert len(ns) == 4
    assert abs(ns[2] - ns[1] - 400_000_000) <= 10  # (a uniform stretch of ~1e-8)
    assert check(read_trajectory(out), load_robot(ARM6)[0].limits).ok


# --------------------------------------------------------------------------- recording fit


def test_plan_fit_tolerance_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 6.0, 1 / 30)
    clean = np.column_stack([0.3 * np.sin(0.9 * t + j) for j in range(6)])
    rec = np.column_stack([t, clean + rng.normal(0, 0.001, clean.shape)])
    path = _write_csv(tmp_path / "rec.csv", "time," + ARM6_JOINTS, rec)
    out, png = tmp_path / "fit.json", tmp_path / "fit.png"
    argv = ["plan", str(path), "-c", str(ARM6), "--fit-tolerance", "0.005", "-o", str(out)]
    assert main([*argv, "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert f"fit         {t.size} samples -> " in text
    assert "the recording's timing kept" in text
    assert png.stat().st_size > 0
    traj = read_trajectory(out)
    assert traj.n_segments + 1 < t.size / 5
    assert np.abs(traj.position(t) - rec[:, 1:]).max() <= 0.005 + 1e-12
    assert main(["check", str(out), "-c", str(ARM6), "-q"]) == 0


def test_fit_needs_times(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(WAVE), "-c", str(ARM6), "--fit-tolerance", "0.01"]) == 2
    assert "needs a recording with a 'time' column" in capsys.readouterr().err
