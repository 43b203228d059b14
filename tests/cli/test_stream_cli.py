"""``hermite scan`` and ``hermite stream`` in-process (simulated chain, virtual time), plus
one real-time run over the pty server exactly as over a USB adapter."""

from __future__ import annotations

import csv
import re
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from drivers import DynamixelBus, MonotonicClock, Streamer
from drivers.dynamixel import scan_bus
from hermite import main
from tests._helpers import frozen_heap
from trajectory import CubicHermite, plan
from trajectory.config import load_config
from trajectory.trajectory_json import write_trajectory

ROOT = Path(__file__).resolve().parents[2]
CONFIG_PATH = ROOT / "configs" / "arm6.toml"
CONFIG = load_config(CONFIG_PATH)


def short_move(scale: float = 1.0) -> CubicHermite:
    b = scale * np.array([0.4, 0.3, -0.3, 0.3, 0.5, 0.4])
    return plan(np.vstack([np.zeros(6), b]), CONFIG.limits, joint_names=CONFIG.joint_names)


@pytest.fixture
def traj_file(tmp_path: Path) -> Path:
    path = tmp_path / "move.json"
    write_trajectory(path, short_move())
    return path


def test_stream_to_the_simulated_chain(
    traj_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "run.csv"
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "stop: completed" in out
    assert "fast sync read" in out
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[-1]["stop"] == "completed"
    assert f"log: {log} ({len(rows)} rows)" in out


def test_stream_prints_the_read_method_before_the_first_cycle(
    traj_file: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    seen: list[str] = []
    run = Streamer.run

    def spy(self: Streamer, *args: object, **kwargs: object) -> object:
        seen.append(capsys.readouterr().out)  # printed before the run started
        return run(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Streamer, "run", spy)
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual"])
    rest = capsys.readouterr().out
    assert code == 0
    assert seen[0].rstrip().endswith("read method: fast sync read")
    assert "read method" not in rest  # no fallback: said once


def test_stream_plot_without_a_log(
    traj_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("matplotlib")
    png = tmp_path / "run.png"
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--plot", str(png)])
    assert code == 0
    assert png.stat().st_size > 10_000
    assert f"plot: {png}" in capsys.readouterr().out


def test_stream_aborted_run_exits_1_with_the_reason(
    traj_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "stream",
            str(traj_file),
            "-c",
            str(CONFIG_PATH),
            "--virtual",
            "--faults",
            "overload=2@0.3",
        ]
    )
    out = capsys.readouterr().out
    assert code == 1
    assert "ABORTED: hardware_fault: hardware error on shoulder: overload" in out


def test_stream_refuses_a_trajectory_over_the_limits(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import drivers

    fast = CubicHermite(
        [0.0, 0.1],
        np.vstack([np.zeros(6), np.full(6, 0.3)]),
        np.zeros((2, 6)),
        joint_names=CONFIG.joint_names,
    )
    path = tmp_path / "fast.json"
    write_trajectory(path, fast)

    def no_bus(*args: object, **kwargs: object) -> None:
        raise AssertionError("the bus was opened for a trajectory over the limits")

    monkeypatch.setattr(drivers, "DynamixelBus", no_bus)
    code = main(["stream", str(path), "-c", str(CONFIG_PATH), "--port", "/dev/nonexistent"])
    captured = capsys.readouterr()
    assert code == 1
    assert captured.err == ""
    lines = captured.out.strip().splitlines()
    assert lines[-1].startswith(f"REFUSED: nothing streamed; {path} exceeds the limits of ")
    assert "!" in captured.out  # the table marks the violations
    assert len(lines) > 3
    assert not any(line.startswith("streaming") for line in lines)


@pytest.mark.parametrize(
    ("option", "name", "message"),
    [
        ("--plot", "run.jpgg", "cannot write a 'jpgg' image"),
        ("--plot", "missing/run.png", "does not exist"),
        ("--log", "missing/run.csv", "does not exist"),
    ],
)
def test_stream_bad_outputs_fail_before_the_bus_is_opened(
    traj_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    option: str,
    name: str,
    message: str,
) -> None:
    import drivers

    if option == "--plot":
        pytest.importorskip("matplotlib")

    def no_bus(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"the bus was opened with a bad {option}")

    monkeypatch.setattr(drivers, "DynamixelBus", no_bus)
    out = tmp_path / name
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", option, str(out)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""  # not even the 'streaming ...' line
    assert captured.err.startswith("hermite stream: error: ")
    assert message in captured.err
    assert str(out) in captured.err


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--watchdog", "-1", "watchdog must be in (0, 2.54] seconds"),  # was: silently off
        ("--watchdog", "nan", "watchdog must be in (0, 2.54] seconds"),
        ("--baud", "0", "--baud 0: baudrate must be a positive whole number of bit/s"),
        ("--baud", "-1", "--baud -1: baudrate must be a positive whole number of bit/s"),
        ("--latency-ms", "-1", "--latency-ms -1: latency_ms must be a finite number of ms >= 0"),
        ("--latency-ms", "nan", "--latency-ms nan: latency_ms must be a finite number of ms"),
        ("--latency-ms", "inf", "--latency-ms inf: latency_ms must be a finite number of ms"),
        (
            "--start-tolerance",
            "nan",
            "--start-tolerance nan: start_tolerance must be a number >= 0",
        ),
        ("--start-tolerance", "-1", "--start-tolerance -1: start_tolerance must be a number >= 0"),
        ("--goal-time", "nan", "--goal-time nan: goal_time_tolerance must be a number >= 0"),
        ("--goal-time", "-1", "--goal-time -1: goal_time_tolerance must be a number >= 0"),
        ("--failure-window", "nan", "--failure-window nan: failure_window must be > 0 s"),
        ("--lookahead", "nan", "--lookahead nan: lookahead must be >= 0 s"),
        ("--rate", "5", "--rate 5: rate 5 Hz: a period of 200 ms would trip the servos' Bus"),
    ],
)
def test_stream_bad_numbers_fail_before_the_bus_is_opened(
    traj_file: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    option: str,
    value: str,
    message: str,
) -> None:
    import drivers

    def no_bus(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"the bus was opened with {option} {value}")

    # the bus and the streamer are built (and check their numbers) before the bus opens
    monkeypatch.setattr(drivers.DynamixelBus, "open", no_bus)
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", option, value])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    assert captured.err.startswith(f"hermite stream: error: {message}")
    assert len(captured.err.splitlines()) == 1


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--baud", "0"], "--baud 0: baudrate must be a positive whole number of bit/s"),
        (["--latency-ms", "nan"], "--latency-ms nan: latency_ms must be a finite number"),
        (["--virtual"], "--faults and --virtual apply to the simulated chain only (drop --port)"),
        (["--faults", "drop=0.1"], "--faults and --virtual apply to the simulated chain only"),
        (["--rate", "2000"], "--rate 2000: more than the bus allows: one cycle needs"),
    ],
)
def test_stream_to_a_port_refuses_bad_options_before_opening_it(
    traj_file: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    extra: list[str],
    message: str,
) -> None:
    def no_bus(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"the bus was opened with {extra}")

    monkeypatch.setattr(DynamixelBus, "open", no_bus)
    argv = ["stream", str(traj_file), "-c", str(CONFIG_PATH), "--port", "/dev/null", *extra]
    code = main([*argv, "--watchdog", "0"])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.startswith(f"hermite stream: error: {message}"), captured.err
    assert len(captured.err.splitlines()) == 1


@pytest.mark.parametrize(
    ("rate", "extra", "message"),
    [
        ("2000", ["--port", "/dev/null"], "more than the bus allows: one cycle needs"),
        ("5", ["--virtual"], "rate 5 Hz: a period of 200 ms would trip the servos' Bus"),
    ],
)
def test_a_rate_from_the_config_is_named_by_its_key_not_as_rate_option(
    traj_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    rate: str,
    extra: list[str],
    message: str,
) -> None:
    # the error used to say '--rate 2000: ...' although no --rate was given
    def no_bus(*args: object, **kwargs: object) -> None:
        raise AssertionError("the bus was opened with a refused rate")

    monkeypatch.setattr(DynamixelBus, "open", no_bus)
    config = tmp_path / "fast.toml"
    config.write_text(CONFIG_PATH.read_text().replace("[robot]\n", f"[robot]\nrate = {rate}\n", 1))
    assert load_config(config).rate == float(rate)
    code = main(["stream", str(traj_file), "-c", str(config), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"hermite stream: error: [robot] rate = {rate} in {config}: {message}")
    assert "--rate" not in err
    assert len(err.splitlines()) == 1
    # given on the command line, the option is named (and wins over the config)
    assert main(["stream", str(traj_file), "-c", str(config), *extra, "--rate", rate]) == 2
    assert capsys.readouterr().err.startswith(f"hermite stream: error: --rate {rate}: {message}")


def test_stream_at_a_low_rate_with_the_watchdog_off_runs(
    traj_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--rate", "5"]
    code = main([*args, "--watchdog", "0", "--goal-time", "2"])
    assert code == 0, capsys.readouterr().out


def test_stream_start_mismatch_names_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib

    sim_replay = importlib.import_module("sim.arm")  # the module of sim.replay()
    path = tmp_path / "away.json"
    away = short_move()
    write_trajectory(
        path,
        CubicHermite(
            away.times, away.positions[::-1], -away.velocities[::-1], joint_names=away.joint_names
        ),
    )
    real_arm = sim_replay.SimulatedArm

    def arm_at_zero(config: object, **kwargs: object) -> object:  # not at the first point
        kwargs["initial_positions"] = np.zeros(6)
        return real_arm(config, **kwargs)

    monkeypatch.setattr(sim_replay, "SimulatedArm", arm_at_zero)
    code = main(["stream", str(path), "-c", str(CONFIG_PATH), "--virtual"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("hermite stream: error: the trajectory starts ")
    assert err.rstrip().endswith("pass --approach (plans a move to it)")
    assert "approach=True" not in err
    code = main(["stream", str(path), "-c", str(CONFIG_PATH), "--virtual", "--approach"])
    assert code == 0, capsys.readouterr().out


def test_stream_bad_port_is_one_line_exit_2(
    traj_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--port", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2
    assert "cannot open it" in err
    assert "--faults" not in err


def test_servos_that_never_answer_are_reported_as_silent_not_as_a_config_mismatch(
    traj_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--faults", "drop=1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "do not answer: missing ID 1 (base)" in err
    assert "check power, cabling, IDs and baud rate" in err
    assert "match the config" not in err


def test_scan_the_simulated_chain(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["scan", "--sim", "-c", str(CONFIG_PATH), "--baud", "1000000"])
    out = capsys.readouterr().out
    assert code == 0
    lines = [line.split() for line in out.splitlines()[2:]]
    assert [int(line[0]) for line in lines] == list(CONFIG.ids)
    assert all(line[1] == "XM430-W350" and line[-1] == "1000000" for line in lines)


ALOHA_PATH = ROOT / "configs" / "aloha.toml"


def _bus_ids(bus_name: str) -> list[int]:
    """Every servo ID on one bus of ALOHA (primaries and shadows), sorted."""
    joints = load_config(ALOHA_PATH).for_bus(bus_name).joints
    return sorted({i for j in joints for i in (j.id, *j.shadow_ids)})


@pytest.fixture
def aloha_traj(tmp_path: Path) -> Path:
    """ALOHA's example move (four arms), planned."""
    traj = tmp_path / "aloha.json"
    argv = ["plan", str(ROOT / "configs/moves/aloha.csv"), "-c", str(ALOHA_PATH), "-o", str(traj)]
    assert main(argv) == 0
    return traj


def test_stream_a_multi_bus_config_drives_every_bus_on_virtual_time(
    tmp_path: Path, aloha_traj: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = load_config(ALOHA_PATH)
    traj = aloha_traj
    capsys.readouterr()
    log = tmp_path / "run.csv"
    argv = ["stream", str(traj), "-c", str(ALOHA_PATH), "--sim", "--virtual", "--rate", "50"]
    assert main([*argv, "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "(4 buses)" in out
    assert "stop: completed" in out
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[-1]["stop"] == "completed"
    # every arm on every bus reached the move's end (oracle: the trajectory file)
    from trajectory.trajectory_json import read_trajectory

    planned = read_trajectory(traj)
    end = planned.position(planned.end_time)
    measured = np.array([float(rows[-1][f"{name}:meas"]) for name in planned.joint_names])
    assert set(planned.joint_names) == set(config.joint_names)
    assert np.abs(measured - end).max() < 0.02
    assert np.ptp(end - planned.position(planned.start_time)) > 0  # the arms did move


def test_stream_a_multi_bus_config_refuses_one_port_for_several_buses(
    tmp_path: Path, aloha_traj: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    argv = ["stream", str(aloha_traj), "-c", str(ALOHA_PATH), "--port", "/dev/ttyUSB0"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--port names one adapter" in err
    assert "left_leader, left_follower, right_leader, right_follower" in err
    # a port on some buses only: which buses lack one
    partial = tmp_path / "aloha.toml"
    partial.write_text(
        ALOHA_PATH.read_text().replace('# port = "/dev/ttyDXL_leader_left"', 'port = "/dev/x"')
    )
    assert main(["stream", str(aloha_traj), "-c", str(partial)]) == 2
    err = capsys.readouterr().err
    assert "buses left_follower, right_leader, right_follower have no port" in err


def test_scan_a_multi_bus_config_scans_every_bus(capsys: pytest.CaptureFixture[str]) -> None:
    buses = load_config(ALOHA_PATH).bus_names
    assert len(buses) == 4
    assert main(["scan", "--sim", "-c", str(ALOHA_PATH), "--baud", "1000000"]) == 0
    out = capsys.readouterr().out
    tables = out.split(" servo(s) on simulated chain of ")[1:]
    assert [t.split("(bus ")[1].split(")")[0] for t in tables] == list(buses)
    for name, table in zip(buses, tables, strict=True):
        rows = [line.split() for line in table.splitlines()[2:]]
        assert [int(r[0]) for r in rows if len(r) == 5] == _bus_ids(name)
    # one bus by name; --port names one adapter, so it needs --bus
    assert main(["scan", "--sim", "-c", str(ALOHA_PATH), "--bus", buses[1], "-b", "1000000"]) == 0
    out = capsys.readouterr().out
    assert out.count("servo(s) on") == 1
    assert f"(bus {buses[1]})" in out
    assert main(["scan", "-c", str(ALOHA_PATH), "--port", "/dev/null"]) == 2
    assert "add --bus NAME" in capsys.readouterr().err
    assert main(["scan", "--sim", "-c", str(ALOHA_PATH), "--bus", "nope"]) == 2
    assert "has no such bus" in capsys.readouterr().err


def test_scan_skips_a_rate_the_adapter_refuses(capsys: pytest.CaptureFixture[str]) -> None:
    # the simulated adapter, like many USB ones, cannot do 4.5 Mbps: '--baud all' (which the
    # 'no servo answered' hint suggests) used to end the scan there with an error, exit 2
    code = main(["scan", "--sim", "-c", str(CONFIG_PATH), "--baud", "all"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "4500000 baud skipped: the adapter refused it" in out
    assert "tried 9600, 57600, 115200, 1000000, 2000000, 3000000, 4000000 baud" in out
    ids = [int(line.split()[0]) for line in out.splitlines() if line.endswith(" 1000000")]
    assert ids == list(CONFIG.ids)
    # a rate the adapter refuses alone is still an error
    assert main(["scan", "--sim", "-c", str(CONFIG_PATH), "--baud", "4500000"]) == 2
    assert "cannot set 4500000 baud" in capsys.readouterr().err


@pytest.mark.parametrize("value", ["inf", "nan", "-1"])
@pytest.mark.parametrize("where", [["--sim", "-c", str(CONFIG_PATH)], ["--port", "/dev/null"]])
def test_scan_refuses_a_latency_allowance_a_bus_refuses(
    capsys: pytest.CaptureFixture[str], value: str, where: list[str]
) -> None:
    # '--latency-ms inf' was accepted (and ignored with --sim); it is the bus's own rule
    assert main(["scan", *where, "--latency-ms", value]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"hermite scan: error: --latency-ms {value}: latency_ms must be a ")
    assert "finite number of ms >= 0" in err
    assert len(err.splitlines()) == 1


def test_scan_needs_a_port(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scan"]) == 2
    assert "no port" in capsys.readouterr().err
    assert main(["scan", "--sim"]) == 2


# --------------------------------------------------------------------------- real time
@pytest.fixture
def pty_chain() -> Iterator[str]:
    from sim import SimulatedChain
    from sim.pty import PtyServer

    chain = SimulatedChain.from_config(CONFIG, clock=MonotonicClock(), return_delay_time=0)
    server = PtyServer(chain)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server.path
    server.stop()
    thread.join(5.0)


@pytest.mark.realtime
def test_stream_over_the_pty_server_like_a_usb_adapter(pty_chain: str, tmp_path: Path) -> None:
    found = scan_bus(pty_chain, [1_000_000], latency_ms=50.0)
    assert [i.id for i in found] == list(CONFIG.ids)
    traj = short_move(0.5)
    clock = MonotonicClock()
    # generous latency, failure window and watchdog: this proves the path, not the timing (a
    # busy machine may deschedule the server thread for tens to hundreds of ms; the benchmark
    # measures timing); the server thread shares this process: its heap is frozen out of
    # the garbage collector for the run
    with (
        frozen_heap(),
        DynamixelBus(CONFIG, port=pty_chain, clock=clock, latency_ms=20.0, watchdog=1.0) as bus,
    ):
        assert bus.read_method == "fast sync read"
        streamer = Streamer(bus, clock, rate=100, log=tmp_path / "rt.csv", failure_window=1.0)
        result = streamer.run(traj)
    assert result.ok, result.summary()
    assert result.duration >= traj.duration
    assert np.all(result.max_error < 0.1)


# --------------------------------------------------------------------------- shutdown paths
def test_stream_plot_without_a_log_leaves_no_file_behind(
    traj_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("matplotlib")
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    png = tmp_path / "run.png"
    assert (
        main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--plot", str(png)])
        == 0
    )
    assert list(scratch.iterdir()) == []  # the plot is drawn from the run's trace
    assert sorted(p.name for p in tmp_path.iterdir()) == ["move.json", "run.png", "tmp"]


@pytest.mark.parametrize("target", ["trajectory", "config", "waypoints"])
def test_stream_log_refuses_to_overwrite_an_input(
    traj_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], target: str
) -> None:
    config = tmp_path / "arm6.toml"
    config.write_text(CONFIG_PATH.read_text())
    waypoints = tmp_path / "moves.csv"
    waypoints.write_text("time,base,shoulder\n0,0,0\n1,0.1,0.2\n")
    log = {"trajectory": traj_file, "config": config, "waypoints": waypoints}[target]
    before = log.read_bytes()
    code = main(["stream", str(traj_file), "-c", str(config), "--virtual", "--log", str(log)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"hermite stream: error: --log {log}: ")
    assert ("that is the trajectory file" if target == "trajectory" else "") in err
    assert ("that is the config file" if target == "config" else "") in err
    assert ("is not a run log" if target == "waypoints" else "") in err
    assert log.read_bytes() == before


def test_stream_log_replaces_an_earlier_run_log(traj_file: Path, tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    args = ["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--log", str(log)]
    assert main(args) == 0
    first = log.read_text()
    assert main(args) == 0
    assert log.read_text().splitlines()[0] == first.splitlines()[0]


class FullDisk:
    """A text file that takes ``room`` characters, then fails as a full disk does."""

    def __init__(self, room: int) -> None:
        self.room, self.text = room, ""

    def write(self, text: str) -> int:
        if len(self.text) + len(text) > self.room:
            raise OSError(28, "No space left on device")
        self.text += text
        return len(text)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass


def test_stream_log_on_a_full_disk_is_a_controlled_stop_naming_the_file(
    traj_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import drivers.run_log.rows as rows

    disk = FullDisk(room=5_000)  # the header and a dozen rows
    monkeypatch.setattr(rows, "open", lambda *a, **k: disk, raising=False)
    log = tmp_path / "run.csv"
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", "--log", str(log)])
    captured = capsys.readouterr()
    assert code == 1
    assert f"ABORTED: log_failed: cannot write the run log {log}: No space left on device" in (
        captured.out
    )
    assert "stop: log_failed" in captured.out  # the summary is printed
    assert "Traceback" not in captured.err
    assert disk.text.endswith("\n")  # whole rows only


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--lookahead", "100", "--lookahead 100: lookahead 100 s is more than 0.1 s"),
        (
            "--failure-window",
            "inf",
            "--failure-window inf: failure_window must be > 0 s and finite",
        ),
    ],
)
def test_stream_refuses_option_values_that_defeat_safety(
    traj_file: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, message: str
) -> None:
    code = main(["stream", str(traj_file), "-c", str(CONFIG_PATH), "--virtual", option, value])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"hermite stream: error: {message}")


@pytest.mark.realtime
@pytest.mark.timeout(200)
@pytest.mark.parametrize("signum", ["SIGTERM", "SIGHUP", "SIGQUIT"])
def test_a_stop_signal_to_hermite_stream_over_the_pty(tmp_path: Path, signum: str) -> None:
    import signal

    from tests.cli.pty_runs import stream_and_signal

    outcome = stream_and_signal(tmp_path, (getattr(signal, signum),))
    assert outcome.code == 1, outcome.stdout + outcome.stderr
    assert "Traceback" not in outcome.stderr
    assert f"ABORTED: interrupted: {signum}" in outcome.stdout
    assert "stop: interrupted" in outcome.stdout  # the summary
    assert outcome.last_row["stop"] == "interrupted"
    assert set(outcome.last_row["flags"].split(";")) >= {"stopping", "done"}
    for servo in outcome.servos:  # the documented state: torque off, watchdog restored
        assert servo.torque == 0, servo
        assert servo.watchdog == 0, servo  # what the servos had before the run
        assert servo.hardware_error == 0, servo
        # braked before torque off: the base moved at ~2.3 rad/s (~100 units of 0.024 rad/s)
        # when the signal came; up to 5 units (5 %) of settling is left as torque goes off
        signed = servo.velocity - (1 << 32) if servo.velocity >= 1 << 31 else servo.velocity
        assert abs(signed) <= 5, servo
        assert abs(servo.goal - servo.position) <= 5, servo  # braked to rest at its goal


@pytest.mark.realtime
@pytest.mark.timeout(480)
def test_a_second_ctrl_c_holds_position_and_keeps_torque_on(tmp_path: Path) -> None:
    import signal

    from tests.cli.pty_runs import CONFIG as ARM6
    from tests.cli.pty_runs import EndedEarly, stream_and_signal

    # the second Ctrl-C must come during the controlled stop, which the test process sees
    # in the log (50 ms looks, slower on a loaded machine): with a quarter of arm6's
    # accelerations the move is planned 2x slower, and braking from its speed at 7.2 s
    # takes 0.61 s at least, against 0.28 s from the usual move's at 3.4 s
    slow = tmp_path / "arm6_slow_stop.toml"
    quarter = re.sub(
        r"^max_acceleration = ([0-9.]+)$",
        lambda m: f"max_acceleration = {float(m.group(1)) / 4:g}",
        ARM6.read_text(),
        flags=re.MULTILINE,
    )
    assert quarter.count("max_acceleration") == 6
    slow.write_text(quarter)
    for attempt in range(3):
        # a starved streamer rejoins from rest after long stalls, so its stop can be over
        # before the second signal lands (exit 1, a completed controlled stop), or a stall
        # beyond the watchdog ends it before the first: that run says nothing about a second
        # Ctrl-C; try again (the race is lost, not the property; three losses fail)
        try:
            outcome = stream_and_signal(
                tmp_path, (signal.SIGINT, signal.SIGINT), at=7.2, config=slow
            )
        except EndedEarly:
            if attempt == 2:
                raise
            continue
        lost = outcome.code == 1 and outcome.last_row.get("flags", "").endswith("done")
        if not lost:
            break
    assert outcome.code == 128 + signal.SIGINT, outcome.stdout + outcome.stderr
    assert "Traceback" not in outcome.stderr
    assert "torque left ON" in outcome.stdout
    assert outcome.last_row["stop"] == "interrupted"
    assert outcome.last_row["flags"] == "forced"
    for servo in outcome.servos:  # never torque off on a joint that may be moving
        assert servo.torque == 1, servo
        assert servo.watchdog == 0, servo
        assert servo.hardware_error == 0, servo
        assert abs(servo.goal - servo.position) <= 20, servo  # holding where it was
