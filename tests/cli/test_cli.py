"""The hermite command line, in process: help, plan, check, exit codes and error reporting."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hermite import SUBCOMMANDS, available_subcommands, main
from tests._helpers import packages_loaded_by
from tests.cli._cli import one_error_line
from trajectory.config import load_config
from trajectory.hermite import CubicHermite
from trajectory.limits import check
from trajectory.trajectory_json import read_trajectory, write_trajectory

ROOT = Path(__file__).resolve().parents[2]
ARM6 = ROOT / "configs" / "arm6.toml"
MOVES = ROOT / "configs" / "moves"
ARM6_JOINTS = "base,shoulder,elbow,wrist_pitch,wrist_roll,gripper"


def _check(path: Path, capsys: pytest.CaptureFixture[str], *, status: int) -> str:
    """``hermite check PATH -c arm6.toml``, asserted to exit ``status``: its stdout alone
    (what was printed before is dropped)."""
    capsys.readouterr()
    assert main(["check", str(path), "-c", str(ARM6)]) == status
    return capsys.readouterr().out


# --------------------------------------------------------------------------- help


def test_top_level_help_lists_commands_and_examples(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "usage: hermite" in out
    for name in ("plan", "check"):
        assert f"    {name}" in out
    assert "hermite plan configs/moves/wave.csv --config configs/arm6.toml" in out
    assert "exit status" in out


@pytest.mark.parametrize("command", ["plan", "check"])
def test_subcommand_help_explains_and_gives_examples(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert f"usage: hermite {command}" in out
    assert "--config" in out
    assert "examples:" in out
    assert "exit status" in out


def test_every_available_subcommand_has_help(capsys: pytest.CaptureFixture[str]) -> None:
    available = available_subcommands()
    assert {"plan", "check"} <= set(available)
    assert set(available) <= set(SUBCOMMANDS)
    for name in available:
        assert main([name, "--help"]) == 0, name
        assert f"usage: hermite {name}" in capsys.readouterr().out


def test_no_command_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "usage: hermite" in capsys.readouterr().err


def test_unknown_command_and_missing_option_are_usage_errors(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["frobnicate"]) == 2
    assert "invalid choice" in capsys.readouterr().err
    assert main(["plan", "x.csv"]) == 2
    assert "--config" in capsys.readouterr().err
    assert main(["plan", "x.csv", "-c", str(ARM6), "--tangents", "spline"]) == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["frobnicate"], "hermite: error: argument COMMAND: invalid choice: 'frobnicate'"),
        (["plan", "x.csv"], "hermite plan: error: the following arguments are required: "),
        (["check", "t.json", "-c", "c.toml", "--bogus"], "hermite: error: unrecognized"),
    ],
)
def test_usage_errors_are_one_line_with_a_help_hint(
    capsys: pytest.CaptureFixture[str], argv: list[str], expected: str
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(expected)
    assert err.count("\n") == 1
    assert err.rstrip().endswith("--help')")


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("hermite ")


# --------------------------------------------------------------------------- plan


def test_readme_first_command_works(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The README's main job, verbatim except for where the output goes.
    monkeypatch.chdir(ROOT)
    out_path = tmp_path / "wave.json"
    argv = ["plan", "configs/moves/wave.csv", "--config", "configs/arm6.toml", "-o", str(out_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "duration" in out
    assert "12 (11 segments)" in out
    assert f"wrote {out_path}" in out
    traj = read_trajectory(out_path)
    config = load_config(ARM6)
    assert traj.joint_names == config.joint_names
    assert check(traj, config.limits).ok
    # ... and the trajectory passes exactly through the file's waypoints, in config order.
    from trajectory.waypoints import read_waypoints

    wp = read_waypoints(MOVES / "wave.csv")
    np.testing.assert_array_equal(traj.positions, wp.positions)


@pytest.mark.parametrize("tangents", ["monotone", "catmull-rom", "c2", "zero"])
def test_plan_pick_and_place_with_each_tangent_method_then_check(
    tangents: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "pnp.json"
    argv = ["plan", str(MOVES / "pick_and_place.csv"), "-c", str(ARM6), "--tangents", tangents]
    assert main([*argv, "-o", str(out_path)]) == 0
    summary = capsys.readouterr().out
    assert f"velocities  {tangents}" in summary
    for quantity in ("position", "velocity", "acceleration", "jerk"):
        assert quantity in summary
    out = _check(out_path, capsys, status=0)
    assert "OK: within every limit" in out
    assert "wrist_pitch" in out


def test_check_states_the_verdict_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_path = tmp_path / "pnp.json"
    assert (
        main(["plan", str(MOVES / "pick_and_place.csv"), "-c", str(ARM6), "-o", str(out_path)]) == 0
    )
    lines = _check(out_path, capsys, status=0).splitlines()
    # a heading, the table (header, rule, one row per joint), then one verdict line
    assert len(lines) == 1 + 2 + 6 + 1
    assert lines[-1].startswith("OK: within every limit; worst ")
    assert not any("worst" in line for line in lines[:-1])


def test_plan_summary_after_a_path_retime_tells_waypoints_from_refit_segments(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["plan", str(MOVES / "wave.csv"), "-c", str(ARM6), "--tangents", "c2"]
    assert main([*argv, "--retime", "path", "--gridpoints", "100"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("  waypoints   12 (11 segments; the trajectory has ")
    assert lines[1].endswith(" segments after the refit)")
    assert lines[2].endswith(", then minimum time by --retime path (below)")


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--jerk"], "--jerk applies only with --retime knots|path"),
        (["--continuity", "c2"], "--continuity applies only with --retime knots"),
        (["--gridpoints", "50"], "--gridpoints applies only with --retime path"),
        # were silently ignored:
        (["--retime", "path", "--continuity", "c2"], "--continuity applies only with --retime k"),
        (["--retime", "knots", "--gridpoints", "50"], "--gridpoints applies only with --retime p"),
    ],
)
def test_plan_refuses_a_time_scaling_option_that_would_not_apply(
    tmp_path: Path, options: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "m.csv"
    src.write_text(f"{ARM6_JOINTS}\n0,0,0,0,0,0\n0.5,0.1,0.2,0.3,0.4,0.6\n")
    assert main(["plan", str(src), "-c", str(ARM6), "--tangents", "c2", *options]) == 2
    assert message in one_error_line(capsys.readouterr().err, "plan")


def test_plan_retime_path_on_file_velocities_does_not_advise_the_given_tangents(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # The file's velocities (not --tangents) make the path: 'add --tangents c2' was the advice
    # even with --tangents c2 given.
    argv = ["plan", str(MOVES / "reach_timed.json"), "-c", str(ARM6), "--tangents", "c2"]
    assert main([*argv, "--retime", "path"]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert "add --tangents c2" not in line
    assert "velocities of " in line
    assert "--ignore-times --tangents c2" in line


def test_check_heading_counts_in_the_singular(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "m.csv"
    src.write_text(f"{ARM6_JOINTS}\n0,0,0,0,0,0\n0.5,0.1,0.2,0.3,0.4,0.6\n")
    out_path = tmp_path / "m.json"
    assert _plan_file(src, out_path) == 0
    assert ": 6 joints, 1 segment, " in _check(out_path, capsys, status=0)  # was '1 segments'


def test_plan_names_the_file_line_or_key_of_a_waypoint_outside_the_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Columns in another order than the config's, comment and blank lines: the message used
    # to give the index in the config's order ('positions[1][0]'), not the file's place.
    names = ARM6_JOINTS.split(",")
    order = names[::-1]  # gripper first ... base last
    row = dict.fromkeys(names, 0.0)
    far = {**row, "elbow": 9.0}
    csv_path = tmp_path / "m.csv"
    csv_path.write_text(
        "# a move\n"
        + ",".join(order)
        + "\n"
        + ",".join(str(row[n]) for n in order)
        + "\n\n# far\n"
        + ",".join(str(far[n]) for n in order)
        + "\n"
    )
    assert main(["plan", str(csv_path), "-c", str(ARM6)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert f"{csv_path}:6: column 'elbow' = 9.0 is outside its position limits" in line
    json_path = tmp_path / "m.json"
    json_path.write_text(
        json.dumps(
            {"joint_names": order, "positions": [[row[n] for n in order], [far[n] for n in order]]}
        )
    )
    assert main(["plan", str(json_path), "-c", str(ARM6)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert f"{json_path}: positions[1][{order.index('elbow')}] (joint 'elbow') = 9.0 " in line


def test_plan_without_output_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["plan", str(MOVES / "wave.csv"), "-c", str(ARM6)]) == 0
    assert "duration" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


def test_plan_keeps_the_file_times_and_velocities(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "reach.json"
    assert (
        main(["plan", str(MOVES / "reach_timed.json"), "-c", str(ARM6), "-o", str(out_path)]) == 0
    )
    out = capsys.readouterr().out
    assert "times from the waypoint file" in out
    assert "velocities  from the waypoint file" in out
    traj = read_trajectory(out_path)
    source = json.loads((MOVES / "reach_timed.json").read_text())
    np.testing.assert_array_equal(traj.times, source["times"])
    np.testing.assert_array_equal(traj.velocities, source["velocities"])


def test_plan_reorders_columns_to_the_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "m.csv"
    src.write_text(
        "gripper,wrist_roll,wrist_pitch,elbow,shoulder,base\n0,0,0,0,0,0\n0.5,0.1,0.2,0.3,0.4,0.6\n"
    )
    out_path = tmp_path / "m.json"
    assert main(["plan", str(src), "-c", str(ARM6), "-o", str(out_path)]) == 0
    traj = read_trajectory(out_path)
    assert traj.joint_names == tuple(ARM6_JOINTS.split(","))
    np.testing.assert_array_equal(traj.positions[-1], [0.6, 0.4, 0.3, 0.2, 0.1, 0.5])


def _plan_file(src: Path, out: Path, *options: str) -> int:
    """``hermite plan SRC -c arm6.toml -o OUT [options]``; its exit status."""
    return main(["plan", str(src), "-c", str(ARM6), "-o", str(out), *options])


def _too_fast(tmp_path: Path) -> Path:
    src = tmp_path / "fast.csv"
    src.write_text(f"time,{ARM6_JOINTS}\n0,0,0,0,0,0,0\n0.2,2.0,0,0,0,0,0\n")
    return src


def test_plan_with_times_that_violate_exits_1_and_leaves_output_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "out.json"
    out_path.write_text("precious")
    assert _plan_file(_too_fast(tmp_path), out_path) == 1
    out = capsys.readouterr().out
    assert "EXCEEDED" in out
    assert "base" in out
    assert "not written" in out
    assert out_path.read_text() == "precious"


def test_plan_force_writes_a_violating_trajectory_but_still_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "out.json"
    assert _plan_file(_too_fast(tmp_path), out_path, "--force") == 1
    assert read_trajectory(out_path).duration == pytest.approx(0.2)
    out = _check(out_path, capsys, status=1)
    assert "VIOLATED" in out
    assert "base" in out


def test_plan_ignore_times_lets_the_planner_fit_the_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "out.json"
    assert _plan_file(_too_fast(tmp_path), out_path, "--ignore-times") == 0
    assert "file times ignored" in capsys.readouterr().out
    assert read_trajectory(out_path).duration > 0.2


@pytest.mark.parametrize(
    ("content", "names"),
    [
        ("base,shoulder\n0,0\n1,1\n", ["missing", "'elbow'", "configs/arm6.toml"]),
        (f"{ARM6_JOINTS},knee\n" + "0," * 6 + "0\n" + "0," * 6 + "1\n", ["unknown 'knee'"]),
        (f"{ARM6_JOINTS}\n0,0,0,0,0,0\n0,0,abc,0,0,0\n", ["m.csv:3", "column 'elbow'"]),
        (f"{ARM6_JOINTS}\n0,0,0,0,0,0\n0,0,0,0,0\n", ["m.csv:3", "expected 6 columns"]),
        ("0,0,0,0,0,0\n1,1,1,1,1,1\n", ["m.csv:1", "missing header"]),
        (f"{ARM6_JOINTS}\n0,0,0,0,0,0\n0,0,0,0,0,2.0\n", ["m.csv", "gripper"]),
    ],
)
def test_plan_bad_input_is_one_line_exit_2_and_output_untouched(
    content: str,
    names: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(ROOT)
    src = tmp_path / "m.csv"
    src.write_text(content)
    out_path = tmp_path / "out.json"
    out_path.write_text("precious")
    assert main(["plan", str(src), "--config", "configs/arm6.toml", "-o", str(out_path)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    for name in names:
        assert name in line
    assert out_path.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "out.json"]


@pytest.mark.parametrize(
    ("output", "reason"),
    [
        ("no/such/dir/x.json", "directory '{tmp}/no/such/dir' does not exist"),
        ("m.csv/x.json", "'{tmp}/m.csv' is not a directory"),
        (".", "is a directory, not a file"),
    ],
)
def test_plan_unwritable_output_fails_before_planning(
    output: str, reason: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "m.csv"
    src.write_text((MOVES / "pick_and_place.csv").read_text())
    target = tmp_path / output
    assert main(["plan", str(src), "-c", str(ARM6), "-o", str(target)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # no summary printed before the error
    line = one_error_line(captured.err, "plan")
    assert line == f"hermite plan: error: {target}: {reason.format(tmp=tmp_path)}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]


@pytest.mark.parametrize("command", ["plot", "demo", "replay"])
def test_outputs_under_a_file_fail_before_any_work(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traj = tmp_path / "t.json"
    assert main(["plan", str(MOVES / "pick_and_place.csv"), "-c", str(ARM6), "-o", str(traj)]) == 0
    capsys.readouterr()
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    argv = {
        "plot": ["plot", str(traj), "-c", str(ARM6), "-o", str(blocker / "x.png")],
        "demo": ["demo", "--virtual", "-c", str(ARM6), "-o", str(blocker / "demo")],
        "replay": ["replay", str(traj), "-c", str(ARM6), "-o", str(blocker / "a" / "b")],
    }[command]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # nothing planned, streamed or printed first
    line = one_error_line(captured.err, command)
    assert f"'{blocker}' is " in line
    assert line.endswith("not a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "t.json"]


def test_plan_velocities_without_times_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    vel = ",".join(f"{j}.vel" for j in ARM6_JOINTS.split(","))
    src = tmp_path / "v.csv"
    src.write_text(f"{ARM6_JOINTS},{vel}\n" + "0," * 11 + "0\n1," + "0," * 10 + "0\n")
    assert main(["plan", str(src), "-c", str(ARM6)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert "v.csv: velocity columns need a time column" in line
    assert "--ignore-times" in line
    assert main(["plan", str(src), "-c", str(ARM6), "--ignore-times"]) == 0
    assert "(1 segment)" in capsys.readouterr().out
    # the same rule for a JSON waypoint file, in its own words
    src_json = tmp_path / "v.json"
    names = ARM6_JOINTS.split(",")
    src_json.write_text(
        json.dumps(
            {"joint_names": names, "positions": [[0] * 6, [0.1] * 6], "velocities": [[0] * 6] * 2}
        )
    )
    assert main(["plan", str(src_json), "-c", str(ARM6)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert "v.json: 'velocities' need 'times'" in line


def test_plan_refuses_to_overwrite_its_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "reach.json"
    src.write_bytes((MOVES / "reach_timed.json").read_bytes())
    assert main(["plan", str(src), "-c", str(ARM6), "-o", str(src)]) == 2
    assert "would overwrite the waypoint file" in one_error_line(capsys.readouterr().err, "plan")
    assert src.read_bytes() == (MOVES / "reach_timed.json").read_bytes()


def test_plan_missing_files_and_bad_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", str(tmp_path / "none.csv"), "-c", str(ARM6)]) == 2
    assert "none.csv" in one_error_line(capsys.readouterr().err, "plan")
    assert main(["plan", str(MOVES / "wave.csv"), "-c", str(tmp_path / "none.toml")]) == 2
    assert "none.toml" in one_error_line(capsys.readouterr().err, "plan")
    bad = tmp_path / "bad.toml"
    bad.write_text(ARM6.read_text().replace("max_velocity = 3.0", "max_velocity = -3.0"))
    assert main(["plan", str(MOVES / "wave.csv"), "-c", str(bad)]) == 2
    line = one_error_line(capsys.readouterr().err, "plan")
    assert "bad.toml: joints[0] ('base')" in line
    assert "max_velocity must be positive" in line


def test_plan_output_directory_missing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_path = tmp_path / "no" / "such" / "dir.json"
    assert main(["plan", str(MOVES / "wave.csv"), "-c", str(ARM6), "-o", str(out_path)]) == 2
    assert "dir.json" in one_error_line(capsys.readouterr().err, "plan")


# --------------------------------------------------------------------------- check


def _write(tmp_path: Path, traj: CubicHermite) -> Path:
    path = tmp_path / "t.json"
    write_trajectory(path, traj)
    return path


def test_check_reorders_joints_by_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    names = ARM6_JOINTS.split(",")[::-1]
    traj = CubicHermite([0, 2], np.zeros((2, 6)), np.zeros((2, 6)), joint_names=names)
    assert main(["check", str(_write(tmp_path, traj)), "-c", str(ARM6), "-q"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("OK")
    assert len(out.strip().splitlines()) == 1


def test_check_violation_exits_1_with_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    positions = np.zeros((2, 6))
    positions[1, 2] = -2.5  # elbow beyond its -2.2 rad limit
    traj = CubicHermite([0, 5], positions, np.zeros((2, 6)), joint_names=ARM6_JOINTS.split(","))
    assert main(["check", str(_write(tmp_path, traj)), "-c", str(ARM6)]) == 1
    out = capsys.readouterr().out
    assert "VIOLATED" in out
    assert "elbow position" in out
    assert "joint" in out  # the table header


def test_check_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "t.json"
    path.write_text('{"joint_names": ["base"], "points": [}')
    assert main(["check", str(path), "-c", str(ARM6)]) == 2
    assert "t.json:1:" in one_error_line(capsys.readouterr().err, "check")
    traj = CubicHermite([0, 1], np.zeros((2, 1)), np.zeros((2, 1)), joint_names=["base"])
    assert main(["check", str(_write(tmp_path, traj)), "-c", str(ARM6)]) == 2
    line = one_error_line(capsys.readouterr().err, "check")
    assert "missing 'shoulder'" in line
    assert main(["check", str(tmp_path / "none.json"), "-c", str(ARM6)]) == 2
    one_error_line(capsys.readouterr().err, "check")


# --------------------------------------------------------------------------- real processes


def _hermite_command() -> list[str]:
    script = Path(sys.executable).parent / "hermite"
    return [str(script)] if script.exists() else [sys.executable, "-m", "hermite"]


def test_console_script_end_to_end(tmp_path: Path) -> None:
    out_path = tmp_path / "wave.json"
    argv = ["plan", "configs/moves/wave.csv", "--config", "configs/arm6.toml", "-o", str(out_path)]
    proc = subprocess.run(
        [*_hermite_command(), *argv], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert read_trajectory(out_path).n_joints == 6
    proc = subprocess.run(
        [*_hermite_command(), "check", str(tmp_path / "none.json"), "-c", "configs/arm6.toml"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    one_error_line(proc.stderr, "check")


def test_python_dash_m_runs_the_cli() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hermite", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0
    assert "usage: hermite" in proc.stdout


def test_building_the_parser_imports_no_hardware_sim_or_plotting_modules() -> None:
    heavy = ("drivers", "sim", "matplotlib", "casadi", "scipy", "dynamixel_sdk", "serial")
    statements = "from hermite import build_parser\nbuild_parser()"
    assert packages_loaded_by(statements, heavy) == []


def test_demo_finds_its_files_in_the_checkout_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hermite.demo import find_file

    monkeypatch.chdir(tmp_path)
    assert find_file("configs/arm6.toml") == ROOT / "configs" / "arm6.toml"


def test_ctrl_c_during_the_retime_solve_is_an_interrupt_not_a_failed_solve(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # casadi swallows the KeyboardInterrupt inside IPOPT and reports a failed solve.
    import signal

    import trajectory
    from trajectory.errors import Infeasible

    def solve_then_swallow_ctrl_c(*args: object, **kwargs: object) -> None:
        with contextlib.suppress(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
        raise Infeasible(
            "path NLP did not converge: NonIpopt_Exception_Thrown; try fewer gridpoints",
            status="NonIpopt_Exception_Thrown",
        )

    monkeypatch.setattr(trajectory, "retime", solve_then_swallow_ctrl_c)
    argv = ["plan", str(MOVES / "wave.csv"), "-c", str(ARM6), "--tangents", "c2"]
    assert main([*argv, "--retime", "path"]) == 130
    assert capsys.readouterr().err == "hermite plan: interrupted\n"


@pytest.mark.parametrize("command", ["check", "plan", "plot"])
def test_a_servo_model_stream_would_refuse_is_refused_by_every_command(
    tmp_path: Path, command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(ARM6.read_text().replace('"XM430-W350"', '"XM999-NOPE"', 1))
    assert bad.read_text() != ARM6.read_text()
    traj = tmp_path / "t.json"
    assert main(["plan", str(MOVES / "wave.csv"), "-c", str(ARM6), "-o", str(traj)]) == 0
    capsys.readouterr()
    source = MOVES / "wave.csv" if command == "plan" else traj
    assert main([command, str(source), "-c", str(bad)]) == 2
    line = one_error_line(capsys.readouterr().err, command)
    assert "unknown dynamixel servo model 'XM999-NOPE'" in line
    assert "XM430-W350" in line  # the known models are listed
