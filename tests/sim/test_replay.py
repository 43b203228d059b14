"""sim.replay, the run trace and its CSV, ``hermite replay`` and ``hermite demo`` end to end.

Everything runs on the simulator's virtual clock: seconds of motion in well under a second.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import trajectory as tj
from drivers import StopReason, StreamResult
from drivers.run_log import RunLogError, RunTrace, read_run_log
from hermite import main
from hermite.demo import largest_acceleration_step
from sim import SimulatedArm, assert_completed, assert_stop_reason, assert_tracking, replay
from trajectory.config import RobotConfig, load_config
from trajectory.trajectory_json import read_trajectory, write_trajectory
from trajectory.waypoints import read_waypoints

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "arm6.toml"
MOVES = ROOT / "configs" / "moves"


@pytest.fixture(scope="module")
def arm6() -> RobotConfig:
    return load_config(CONFIG)


def planned(config: RobotConfig, move: str) -> tj.CubicHermite:
    wp = read_waypoints(MOVES / f"{move}.csv").reorder(config.joint_names)
    return tj.plan(wp.positions, config.limits, joint_names=config.joint_names)


@pytest.fixture(scope="module")
def pick_and_place(arm6: RobotConfig) -> tj.CubicHermite:
    return planned(arm6, "pick_and_place")


#: ``record_run(**options)``: the run log of pick-and-place replayed on arm6 with options.
RecordRun = Callable[..., Path]


@pytest.fixture
def record_run(tmp_path: Path, pick_and_place: tj.CubicHermite, arm6: RobotConfig) -> RecordRun:
    """Replay pick-and-place on arm6 (``replay`` options), logged to ``tmp_path/run.csv``."""

    def record(**options: Any) -> Path:
        log = tmp_path / "run.csv"
        replay(pick_and_place, arm6, log=log, **options)
        return log

    return record


@pytest.fixture(scope="module")
def clean_run(pick_and_place: tj.CubicHermite, arm6: RobotConfig) -> StreamResult:
    return replay(pick_and_place, arm6)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


# ------------------------------------------------------------------ sim.replay


@pytest.mark.parametrize("move", ["pick_and_place", "wave"])
def test_example_moves_replay_within_tracking_bounds(arm6: RobotConfig, move: str) -> None:
    traj = planned(arm6, move)
    result = replay(traj, arm6)
    assert_completed(result)
    # The simulated XM430 lags its setpoint by a few cycles: at the arm's velocity limits
    # (2–3.5 rad/s) that is tens of mrad; 0.1 rad bounds every joint with margin.
    assert_tracking(result, 0.1, rms=0.05)
    assert result.cycles == pytest.approx(traj.duration * 100, abs=3)
    assert np.all(result.final_error < 0.05)  # within the default goal tolerance


def test_replay_is_fast_and_deterministic(
    pick_and_place: tj.CubicHermite, arm6: RobotConfig, clean_run: StreamResult
) -> None:
    again = replay(pick_and_place, arm6)
    np.testing.assert_array_equal(again.trace.measured, clean_run.trace.measured)
    assert clean_run.cpu_time < pick_and_place.duration  # faster than the motion itself


def test_trace_holds_every_cycle(clean_run: StreamResult, pick_and_place: tj.CubicHermite) -> None:
    trace: RunTrace = clean_run.trace
    assert isinstance(trace, RunTrace)
    assert trace.n_cycles == clean_run.cycles
    assert trace.joint_names == pick_and_place.joint_names
    np.testing.assert_allclose(trace.time, np.arange(trace.n_cycles) / 100.0, atol=1e-9)
    np.testing.assert_allclose(trace.reference[50], pick_and_place.position(0.5), atol=1e-12)
    np.testing.assert_allclose(
        np.abs(trace.error).max(axis=0), clean_run.max_error, rtol=1e-9, atol=1e-12
    )
    assert trace.stop_reason == "completed"
    assert not trace.stopping.any()


@pytest.mark.parametrize(
    ("faults", "reason", "names"),
    [
        ("overload=2@1.5", StopReason.HARDWARE_FAULT, "shoulder: overload"),
        ("silent=3@1.0-3.0", StopReason.COMMUNICATION, "no complete read-back"),
    ],
)
def test_faults_give_the_right_stop_reason(
    pick_and_place: tj.CubicHermite,
    arm6: RobotConfig,
    faults: str,
    reason: StopReason,
    names: str,
) -> None:
    result = replay(pick_and_place, arm6, faults=faults)
    assert_stop_reason(result, reason)
    assert names in result.message
    trace: RunTrace = result.trace
    assert trace.stop_time is not None
    assert 0.9 <= trace.stop_time <= 1.6  # chain time runs a few ms ahead of the timeline
    with pytest.raises(AssertionError, match=f"stopped with {reason.value!r}"):
        assert_completed(result)


def test_dropped_replies_are_retried_and_the_run_completes(
    pick_and_place: tj.CubicHermite, arm6: RobotConfig
) -> None:
    result = replay(pick_and_place, arm6, faults="drop=0.02", seed=3)
    assert_completed(result)
    assert result.read_failures > 0
    assert result.retries > 0


def test_assert_tracking_names_joint_time_and_amount(clean_run: StreamResult) -> None:
    trace: RunTrace = clean_run.trace
    k = trace.joint_names.index("elbow")
    err = np.abs(trace.error[:, k])
    first = float(trace.time[np.flatnonzero(err > 0.01)[0]])
    worst = int(np.argmax(err))
    with pytest.raises(AssertionError) as info:
        assert_tracking(clean_run, {"elbow": 0.01})
    text = str(info.value)
    assert text.startswith("tracking out of tolerance:\n  joint 'elbow' left its tolerance")
    assert f"of 0.0100 rad at t = {first:.3f} s" in text
    assert f"worst |error| {err[worst]:.4f} rad at t = {trace.time[worst]:.3f} s" in text
    assert f"{err[worst] - 0.01:.4f} rad over" in text
    assert "'base'" not in text  # only the bounded joint is judged
    with pytest.raises(AssertionError, match=r"joint 'gripper' RMS error .* exceeds 0\.0010"):
        assert_tracking(clean_run, np.inf, rms={"gripper": 0.001})


def test_replay_result_is_a_stream_result_with_the_trace(clean_run: StreamResult) -> None:
    assert type(clean_run) is StreamResult  # StreamResult.trace: no run-time subclass
    assert isinstance(clean_run.trace, RunTrace)
    assert clean_run.trace.n_cycles == clean_run.cycles


def test_assert_tracking_refuses_malformed_tolerances(clean_run: StreamResult) -> None:
    from sim.errors import SimConfigError

    with pytest.raises(SimConfigError, match=r"tolerance: unknown joint\(s\) \['knee'\]"):
        assert_tracking(clean_run, {"knee": 0.01})
    with pytest.raises(SimConfigError, match=r"tolerance: expected one number .* 6 numbers"):
        assert_tracking(clean_run, [0.1, 0.1])
    with pytest.raises(ValueError, match=r"rms: expected one number"):  # also a ValueError
        assert_tracking(clean_run, 0.1, rms="small")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("tolerance", "rms", "match"),
    [
        (-0.1, None, r"tolerance: joint 'base' has -0\.1 rad; a bound must be >= 0"),
        ({"elbow": -0.01}, None, r"tolerance: joint 'elbow' has -0\.01 rad"),
        (0.1, {"gripper": -1.0}, r"rms: joint 'gripper' has -1(\.0)? rad"),
        # a bound that is NaN everywhere would make an assertion that cannot fail
        (float("nan"), None, r"checks nothing: no joint has a finite tolerance or rms bound"),
        ({}, None, r"checks nothing"),
        (np.inf, float("nan"), r"checks nothing"),
    ],
)
def test_assert_tracking_refuses_bounds_that_cannot_be_met_or_cannot_fail(
    clean_run: StreamResult, tolerance: object, rms: object, match: str
) -> None:
    from sim.errors import SimConfigError

    with pytest.raises(SimConfigError, match=match):
        assert_tracking(clean_run, tolerance, rms=rms)  # type: ignore[arg-type]


def test_assert_stop_reason_says_what_happened(clean_run: StreamResult) -> None:
    with pytest.raises(AssertionError, match="expected the run to stop with 'watchdog', but"):
        assert_stop_reason(clean_run, StopReason.WATCHDOG)


def test_assert_stop_reason_refuses_a_reason_that_does_not_exist(
    clean_run: StreamResult,
) -> None:
    from sim.errors import SimConfigError

    # a typo would otherwise read as "the run stopped for another reason"
    with pytest.raises(SimConfigError, match=r"'hardware-fault' is not a stop reason; one of "):
        assert_stop_reason(clean_run, "hardware-fault")
    with pytest.raises(SimConfigError, match=r"hardware_fault, watchdog"):
        assert_stop_reason(clean_run, "overload")


def test_simulated_arm_positions_and_bus(arm6: RobotConfig) -> None:
    start = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.2])
    arm = SimulatedArm(arm6, initial_positions=start)
    np.testing.assert_allclose(arm.positions(), start, atol=2e-3)  # one tick is 1.5 mrad
    with arm.bus() as bus:
        np.testing.assert_allclose(bus.read_state().position, start, atol=2e-3)


def test_refused_trajectories_raise_before_moving(arm6: RobotConfig) -> None:
    from drivers import StreamRefused

    fast = tj.CubicHermite(
        [0.0, 0.1], np.zeros((2, 6)), np.full((2, 6), 5.0), joint_names=arm6.joint_names
    )
    with pytest.raises(StreamRefused, match="violates the joint limits"):
        replay(fast, arm6)


@pytest.mark.parametrize("n", [2, 7])
def test_a_trajectory_with_another_number_of_joints_is_refused_naming_them(
    arm6: RobotConfig, n: int
) -> None:
    from drivers import StreamRefused

    names = [f"axis{k}" for k in range(n)]
    traj = tj.CubicHermite([0.0, 1.0], np.zeros((2, n)), np.zeros((2, n)), joint_names=names)
    # (was "initial_positions has 2 values for 6 joints": an argument the caller never gave)
    with pytest.raises(StreamRefused, match=r"trajectory joints \('axis0', .*do not match"):
        replay(traj, arm6)


# ------------------------------------------------------------------ the CSV log


def test_csv_log_reads_back_as_the_in_memory_trace(
    tmp_path: Path, pick_and_place: tj.CubicHermite, arm6: RobotConfig
) -> None:
    result = replay(pick_and_place, arm6, faults="overload=2@1.5", log=tmp_path / "run.csv")
    memory: RunTrace = result.trace
    disk = read_run_log(tmp_path / "run.csv")
    assert disk.joint_names == memory.joint_names
    assert disk.stop_reason == "hardware_fault"
    np.testing.assert_array_equal(disk.stopping, memory.stopping)
    for name in ("time", "command", "reference", "measured"):
        np.testing.assert_allclose(getattr(disk, name), getattr(memory, name), atol=1e-6)


@pytest.mark.parametrize("cut", [1, 9, 40, -2])
def test_a_log_cut_off_mid_row_reads_its_complete_rows(
    tmp_path: Path, pick_and_place: tj.CubicHermite, arm6: RobotConfig, cut: int
) -> None:
    # a writer killed mid-row (no newline after the last line): the complete rows are read
    # and the cut-off one is left out, wherever the cut fell (mid-number, mid-row)
    full = tmp_path / "run.csv"
    replay(pick_and_place, arm6, log=full)
    text = full.read_text()
    whole = read_run_log(full)
    assert not whole.truncated
    last_start = text.rstrip("\n").rfind("\n") + 1
    cut_path = tmp_path / "cut.csv"
    cut_path.write_text(text[: last_start + cut] if cut > 0 else text[: cut - 1])
    trace = read_run_log(cut_path)
    assert trace.truncated
    n = whole.time.size - 1
    assert trace.time.size == n
    np.testing.assert_array_equal(trace.measured, whole.measured[:n])
    assert trace.stop_reason == ""  # the stop row was the one cut off
    # a last line that is a comment loses nothing, newline or not
    cut_path.write_text(text + "# end of run")
    assert not read_run_log(cut_path).truncated


def test_a_ragged_or_bad_last_row_with_its_newline_is_still_an_error(tmp_path: Path) -> None:
    head = "cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas\n0,0,0,,,0,0,0\n"
    for last, match in (("1,0.01,0\n", "line 3: 3 cells"), ("1,0.0x,0,,,0,0,0\n", "line 3")):
        path = tmp_path / "bad.csv"
        path.write_text(head + last)
        with pytest.raises(RunLogError, match=match):
            read_run_log(path)
    # and a bad row that is not the last one, whatever follows it
    path.write_text(head + "1,0.0x,0,,,0,0,0\n2,0.02,0,,,0,0,0")
    with pytest.raises(RunLogError, match="line 3, column 'time'"):
        read_run_log(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty file"),
        ("a,b\n1,2\n", "no 'time' column"),
        ("cycle,time,clock,flags,stop,a:cmd,a:ref\n", r"missing column\(s\) a:meas"),
        (
            "cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas\n0,x,0,,,0,0,0\n",
            "line 2, column 'time'",
        ),
        ("cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas\n0,0,0\n", "line 2: 3 cells"),
    ],
)
def test_bad_run_logs_name_file_line_and_column(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(RunLogError, match=match) as info:
        read_run_log(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ValueError)


# ------------------------------------------------------------------ command line


def test_hermite_replay_trajectory_writes_the_report(
    tmp_path: Path, pick_and_place: tj.CubicHermite, capsys: pytest.CaptureFixture[str]
) -> None:
    traj = tmp_path / "pnp.json"
    write_trajectory(traj, pick_and_place)
    out = tmp_path / "report"
    code = main(
        ["replay", str(traj), "--config", str(CONFIG), "--path-tolerance", "0.1", "-o", str(out)]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert printed.startswith("stop: completed")
    assert sorted(p.name for p in out.iterdir()) == ["replay.csv", "summary.txt", "tracking.png"]
    assert png_size(out / "tracking.png") == (1200, 1200)
    assert (out / "summary.txt").read_text().startswith("stop: completed")
    assert read_run_log(out / "replay.csv").n_cycles > 600


def test_hermite_replay_with_faults_exits_1_with_the_reason(
    tmp_path: Path, pick_and_place: tj.CubicHermite, capsys: pytest.CaptureFixture[str]
) -> None:
    traj = tmp_path / "pnp.json"
    write_trajectory(traj, pick_and_place)
    assert main(["replay", str(traj), "-c", str(CONFIG), "--faults", "overload=2@1.5"]) == 1
    assert (
        "STOPPED: hardware_fault: hardware error on shoulder: overload" in capsys.readouterr().out
    )


def test_hermite_replay_of_a_recorded_run_compares_the_traces(
    tmp_path: Path, arm6: RobotConfig, record_run: RecordRun, capsys: pytest.CaptureFixture[str]
) -> None:
    # "recorded" run: the same move with 2 % of the replies lost (a noisier read-back)
    recorded = record_run(faults="drop=0.02")
    out = tmp_path / "cmp"
    assert main(["replay", str(recorded), "-c", str(CONFIG), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "recorded run run.csv: " in printed
    assert "stop completed" in printed
    assert "measured: replay (sim) vs recorded" in printed
    table = printed.splitlines()[-7:-1]  # the comparison table, before the 'report:' line
    rows = {line.split()[0]: line.split()[1:] for line in table}
    assert set(rows) == set(arm6.joint_names)
    # the same model on the same reference: the two measured traces agree within a few mrad
    assert all(float(rms) < 0.01 and float(mx) < 0.03 for rms, mx in rows.values())
    assert png_size(out / "tracking.png") == (1200, 1200)


def comparison_rows(printed: str) -> dict[str, tuple[float, float]]:
    """The 'measured: replay (sim) vs recorded' table of ``hermite replay RUN.csv``."""
    lines = printed.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("measured: replay"))
    rows = {}
    for line in lines[start + 2 :]:
        if line.startswith("report:"):
            break
        name, rms, mx = line.split()
        rows[name] = (float(rms), float(mx))
    return rows


@pytest.mark.parametrize("lookahead", [0.0, 0.03, 0.05])
def test_hermite_replay_of_a_run_recorded_with_lookahead_replays_it_the_same_way(
    tmp_path: Path,
    pick_and_place: tj.CubicHermite,
    arm6: RobotConfig,
    capsys: pytest.CaptureFixture[str],
    lookahead: float,
) -> None:
    # A run streamed with --lookahead (as 'hermite demo' does) sent commands that lead the
    # logged reference; the re-play must lead it as much, or the model seems not to match.
    recorded = tmp_path / "run.csv"
    replay(pick_and_place, arm6, lookahead=lookahead, log=recorded)
    assert main(["replay", str(recorded), "-c", str(CONFIG)]) == 0
    printed = capsys.readouterr().out
    assert f"lookahead {lookahead:.3f} s (from the recorded commands" in printed
    rows = comparison_rows(printed)
    assert set(rows) == set(arm6.joint_names)
    assert all(mx < 0.003 for _, mx in rows.values()), rows
    # an explicit --lookahead is used as given (here a wrong one: the traces then differ)
    wrong = f"{lookahead + 0.03:g}"
    assert main(["replay", str(recorded), "-c", str(CONFIG), "--lookahead", wrong]) == 0
    printed = capsys.readouterr().out
    assert f"lookahead {lookahead + 0.03:.3f} s (--lookahead)" in printed
    assert max(mx for _, mx in comparison_rows(printed).values()) > 0.03


@pytest.mark.parametrize("lookahead", [0.0, 0.025, 0.2])
def test_recorded_lookahead_of_a_long_synthetic_log(lookahead: float) -> None:
    from drivers.run_log import recorded_lookahead

    # 30 s at 100 Hz (more cycles than the estimate samples), commands = reference
    # sampled one period plus the lookahead ahead, held at the end
    t = np.arange(3000) * 0.01
    ref = np.column_stack([np.sin(0.7 * t), 0.5 * np.cos(1.3 * t)])
    ahead = np.minimum(t + 0.01 + lookahead, t[-1])
    cmd = np.column_stack([np.sin(0.7 * ahead), 0.5 * np.cos(1.3 * ahead)])
    trace = RunTrace(("a", "b"), t, cmd, ref, ref.copy(), np.zeros(t.size, dtype=bool))
    assert recorded_lookahead(trace, 0.01) == pytest.approx(lookahead, abs=2e-4)


def test_hermite_replay_of_a_cut_off_run_log_says_so_and_replays_it(
    record_run: RecordRun, capsys: pytest.CaptureFixture[str]
) -> None:
    recorded = record_run()
    text = recorded.read_text()
    recorded.write_text(text[: len(text) - 25])  # killed while writing the last row
    assert main(["replay", str(recorded), "-c", str(CONFIG)]) == 0
    printed = capsys.readouterr().out
    assert f"note: the last line of {recorded} was cut off mid-row; it is left out" in printed
    assert "measured: replay (sim) vs recorded" in printed


def test_hermite_replay_bad_log_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "run.csv"
    bad.write_text("hello,world\n")
    assert main(["replay", str(bad), "-c", str(CONFIG)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hermite replay: error: ")
    assert "no 'time' column" in err


def test_hermite_replay_lookahead_cancels_the_servo_lag(
    tmp_path: Path, pick_and_place: tj.CubicHermite, capsys: pytest.CaptureFixture[str]
) -> None:
    traj = tmp_path / "pnp.json"
    write_trajectory(traj, pick_and_place)

    def max_errors(*extra: str) -> list[float]:
        assert main(["replay", str(traj), "-c", str(CONFIG), *extra]) == 0
        rows = capsys.readouterr().out.splitlines()[3:9]  # the per-joint table
        return [float(row.split()[2]) for row in rows]

    plain, ahead = max_errors(), max_errors("--lookahead", "0.03")
    assert max(ahead) < 0.2 * max(plain)
    assert main(["replay", str(traj), "-c", str(CONFIG), "--lookahead", "-1"]) == 2
    assert "--lookahead -1: lookahead must be >= 0 s" in capsys.readouterr().err


def test_hermite_replay_over_the_limits_prints_the_report_and_exits_1(
    tmp_path: Path, pick_and_place: tj.CubicHermite, capsys: pytest.CaptureFixture[str]
) -> None:
    fast = tj.CubicHermite(  # twice as fast: over the velocity and acceleration limits
        pick_and_place.times / 2,
        pick_and_place.positions,
        pick_and_place.velocities * 2,
        joint_names=pick_and_place.joint_names,
    )
    traj = tmp_path / "fast.json"
    write_trajectory(traj, fast)
    out = tmp_path / "report"
    assert main(["replay", str(traj), "-c", str(CONFIG), "-o", str(out)]) == 1
    captured = capsys.readouterr()
    assert captured.err == ""
    lines = captured.out.splitlines()
    assert lines[0].split() == ["joint", "position", "velocity", "acceleration", "jerk"]
    assert lines[-1].startswith(f"REFUSED: nothing replayed; {traj} exceeds the limits of ")
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--faults", "drop=2"], "drop is a probability"),
        (["--faults", "dorp=0.1"], "unknown kind 'dorp'"),
        (["--rate", "0"], "--rate 0: rate must be a positive"),
    ],
)
def test_hermite_replay_bad_input_creates_no_report_directory(
    tmp_path: Path,
    pick_and_place: tj.CubicHermite,
    capsys: pytest.CaptureFixture[str],
    args: list[str],
    message: str,
) -> None:
    traj = tmp_path / "pnp.json"
    write_trajectory(traj, pick_and_place)
    out = tmp_path / "a" / "report"
    assert main(["replay", str(traj), "-c", str(CONFIG), "-o", str(out), *args]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert message in line
    assert not (tmp_path / "a").exists()


def test_hermite_replay_of_a_waypoint_file_says_to_plan_it_first(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    move = ROOT / "configs" / "moves" / "pick_and_place.csv"
    out = tmp_path / "report"
    assert main(["replay", str(move), "-c", str(CONFIG), "-o", str(out)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert f"{move} is a waypoint file, not a run log" in line
    assert f"hermite plan {move} -c {CONFIG}" in line
    assert not out.exists()


def test_hermite_replay_failing_mid_run_removes_the_empty_directories(
    tmp_path: Path,
    pick_and_place: tj.CubicHermite,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import importlib

    def broken(*args: object, **kwargs: object) -> StreamResult:
        raise ConnectionError("port vanished")

    # the module, not the function sim/__init__ re-exports under the same name
    monkeypatch.setattr(importlib.import_module("sim.arm"), "replay", broken)
    traj = tmp_path / "pnp.json"
    write_trajectory(traj, pick_and_place)
    out = tmp_path / "a" / "report"
    assert main(["replay", str(traj), "-c", str(CONFIG), "-o", str(out)]) == 2
    assert capsys.readouterr().err == "hermite replay: error: port vanished\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pnp.json"]


def test_hermite_demo_end_to_end_on_virtual_time(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ROOT)  # the demo finds configs/ from the repository root
    out = tmp_path / "demo"
    assert main(["demo", "--virtual", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    for step in (
        "robot   arm6",
        "plan    configs/moves/wave.csv: 12 waypoints, c2 tangents",
        "scale   time-optimal along the path with casadi (jerk-limited)",
        "check   ok",
        "stream  ",
    ):
        assert step in printed
    assert "stop: completed" in printed
    assert f"look at {out / 'tracking.png'}" in printed
    assert sorted(p.name for p in out.iterdir()) == [
        "run.csv",
        "tracking.png",
        "trajectory.json",
        "trajectory.png",
    ]
    assert png_size(out / "trajectory.png") == (1680, 1260)
    assert png_size(out / "tracking.png") == (1200, 1200)
    streamed = read_trajectory(out / "trajectory.json")
    assert tj.check(streamed, load_config(CONFIG).limits).ok
    # Jerk-limited for real: besides the checked jerk inside each segment, acceleration
    # barely steps at a knot (the C1 plan it replaced stepped by 10 rad/s², a full limit).
    step, _, _ = largest_acceleration_step(streamed)
    assert step < 0.5
    assert f"largest acceleration step at a knot {step:.2f} rad/s²" in printed


def test_hermite_demo_without_matplotlib_still_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.chdir(ROOT)
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    assert main(["demo", "--virtual", "-o", str(tmp_path)]) == 0
    assert "plots skipped: plotting needs matplotlib" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "trajectory.json"]


def test_hermite_demo_keeps_the_path_tolerance_a_config_gives(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # the demo's own 0.01 rad is for joints without one: a config's tolerance is the robot's
    monkeypatch.chdir(ROOT)
    text = CONFIG.read_text().replace("[[joints]]\n", "[[joints]]\npath_tolerance = 0.001\n")
    strict = tmp_path / "strict.toml"
    strict.write_text(text)
    assert main(["demo", "--virtual", "-o", str(tmp_path / "demo"), "-c", str(strict)]) == 1
    out = capsys.readouterr().out
    assert "(path tolerance 0.001 rad)" in out
    assert "STOPPED: path_tolerance: " in out


def test_trace_reorder_puts_columns_in_config_order() -> None:
    from trajectory.errors import InvalidInput

    trace = RunTrace.from_rows(["b", "a"], [(0.0, [2.0, 1.0], [2.0, 1.0], None, False)])
    ordered = trace.reorder(["a", "b"])
    assert ordered.joint_names == ("a", "b")
    np.testing.assert_array_equal(ordered.command, [[1.0, 2.0]])
    assert np.isnan(ordered.measured).all()
    with pytest.raises(InvalidInput, match="missing 'c'"):
        trace.reorder(["a", "c"])


def test_replay_takes_a_trajectory_file(
    tmp_path: Path, pick_and_place: tj.CubicHermite, clean_run: StreamResult
) -> None:
    path = tmp_path / "pnp.json"
    write_trajectory(path, pick_and_place)
    result = replay(path, CONFIG)  # a trajectory path, as a config path is taken
    assert result.ok
    assert result.trace is not None
    assert clean_run.trace is not None
    np.testing.assert_allclose(result.trace.measured, clean_run.trace.measured, atol=1e-9)


def test_ctrl_c_inside_the_solver_is_reported_as_interrupted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import signal

    # what casadi does with a Ctrl-C inside IPOPT: it catches the KeyboardInterrupt and
    # reports a failed solve, which retime raises as Infeasible ("did not converge")
    def solve(*args: object, **kwargs: object) -> None:
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            raise tj.Infeasible(
                "jerk-limited path NLP did not converge: NonIpopt_Exception_Thrown; try "
                "fewer gridpoints or a larger jerk limit",
                status="NonIpopt_Exception_Thrown",
            ) from None

    monkeypatch.setattr(tj, "retime", solve)
    assert main(["demo", "--virtual", "-o", str(tmp_path / "demo")]) == 130
    err = capsys.readouterr().err
    assert err == "hermite demo: interrupted\n"


def test_a_solver_failure_without_ctrl_c_is_still_reported_as_such(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def solve(*args: object, **kwargs: object) -> None:
        raise tj.Infeasible("did not converge: Maximum_Iterations_Exceeded", status="x")

    monkeypatch.setattr(tj, "retime", solve)
    assert main(["demo", "--virtual", "-o", str(tmp_path / "demo")]) == 2
    assert "did not converge" in capsys.readouterr().err
