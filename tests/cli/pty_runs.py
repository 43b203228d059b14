"""Run ``hermite stream`` as a subprocess against ``hermite sim serve`` on a pty, in real time.

Shared by the real-time tests of ``tests/cli/test_stream_cli.py`` and by anyone who wants
the table of shutdown scenarios (``python tests/cli/pty_runs.py``). The waits are bounded by
a wall-clock deadline and end as soon as the condition holds: the streamer's log is read as
it grows, with :func:`select.select` on the streamer's idle stdout as the bounded pause.
"""

from __future__ import annotations

import csv
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk

from sim import ServeProcess, spawn_server

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "arm6.toml"
MOVE = ROOT / "configs" / "moves" / "pick_and_place.csv"
#: Generous timing, as a user on a loaded machine sets it: these runs prove the shutdown
#: path, not the timing (a busy machine may deschedule the server or the streamer for tens
#: to hundreds of ms; a stall shorter than the failure window and the watchdog is ridden out).
TOLERANT = ("--failure-window", "2.0", "--latency-ms", "20", "--watchdog", "2.5")
#: Control-table addresses read back (XM430, Protocol 2.0).
TORQUE_ENABLE, HARDWARE_ERROR, BUS_WATCHDOG, GOAL, VELOCITY, POSITION = 64, 70, 98, 116, 128, 132


class EndedEarly(AssertionError):
    """``hermite stream`` exited before the run reached the point the test waited for."""


@dataclass
class Servo:
    """One servo read back after the run (raw control-table values)."""

    id: int
    torque: int
    hardware_error: int
    watchdog: int
    goal: int
    velocity: int
    position: int


@dataclass
class Outcome:
    """How a ``hermite stream`` run ended, and the servos afterwards."""

    code: int
    stdout: str
    stderr: str
    last_row: dict[str, str]
    servos: list[Servo]


def wait_for_log(
    proc: subprocess.Popen[str],
    log: Path,
    deadline: float,
    *,
    at: float = 0.0,
    flag: str = "",
    printed: bytearray | None = None,
) -> None:
    """Return once ``log``'s last row has time >= ``at`` s and ``flag`` among its flags.

    Between looks, a bounded pause on the streamer's stdout; what it printed meanwhile is
    moved into ``printed`` (else dropped), so the pause waits again instead of spinning on
    a pipe left readable (a busy loop here takes a core from the streamer and the server).
    """
    held = bytearray() if printed is None else printed
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            out, err = proc.communicate()
            said = (err.strip() or (held.decode() + out).strip() or "(nothing)").splitlines()
            raise EndedEarly(f"hermite stream ended early ({proc.returncode}): {said[-1]}")
        rows = log.read_text().splitlines() if log.exists() else []
        if len(rows) > 1:
            cells = rows[-1].split(",")
            if len(cells) > 4 and cells[1] and float(cells[1]) >= at and flag in cells[3]:
                return
        if select.select([fd], [], [], 0.05)[0]:  # bounded pause; wakes if it prints
            held += os.read(fd, 65536)
    raise AssertionError(f"the run did not reach t = {at} s ({flag or 'any flags'}) in time")


def read_servos(path: str, ids: list[int]) -> list[Servo]:
    """Every servo's torque, error, watchdog, goal, velocity and position, over the SDK
    (on our port with a 50 ms latency allowance: the stock port's 2 × 16 ms is shorter than
    a loaded server's stall)."""
    from drivers.dynamixel.port import SerialPortHandler

    port = SerialPortHandler(path, latency_ms=50.0)
    if not port.openPort():
        raise AssertionError(f"cannot open {path}")
    ph = sdk.PacketHandler(2.0)
    out = []
    try:
        for sid in ids:
            values = []
            for addr, size in (
                (TORQUE_ENABLE, 1),
                (HARDWARE_ERROR, 1),
                (BUS_WATCHDOG, 1),
                (GOAL, 4),
                (VELOCITY, 4),
                (POSITION, 4),
            ):
                read = ph.read1ByteTxRx if size == 1 else ph.read4ByteTxRx
                for _attempt in range(5):  # a busy machine may miss an SDK timeout
                    value, result, _error = read(port, sid, addr)
                    if result == sdk.COMM_SUCCESS:
                        break
                    port.clearPort()  # the late reply is not the next read's
                if result != sdk.COMM_SUCCESS:
                    raise AssertionError(f"ID {sid} address {addr}: {ph.getTxRxResult(result)}")
                if size == 4 and value >= 2**31:
                    value -= 2**32
                values.append(value)
            out.append(Servo(sid, *values))
    finally:
        port.closePort()
    return out


def plan_move(directory: Path, config: Path = CONFIG) -> Path:
    traj = directory / "pnp.json"
    subprocess.run(
        [sys.executable, "-m", "hermite", "plan", str(MOVE), "-c", str(config), "-o", str(traj)],
        check=True,
        capture_output=True,
    )
    return traj


def stream_and_signal(
    directory: Path,
    signals: tuple[signal.Signals, ...],
    *,
    at: float = 3.4,
    extra: tuple[str, ...] = (),
    timeout: float = 150.0,
    act: Callable[[subprocess.Popen[str], ServeProcess], None] | None = None,
    log: Path | None = None,
    config: Path = CONFIG,
) -> Outcome:
    """Stream the pick-and-place move to a fresh ``hermite sim serve``; send the first of
    ``signals`` once the run is ``at`` s in, each further one once the controlled stop has
    begun (a signal sent while the same one is pending would merge with it); wait for the
    exit; read the servos back (none when the server is gone).

    ``act(streamer, server)``, if given, runs once the run is ``at`` s in, before the
    signals (freeze or kill the server, stop the streamer...); ``log`` overrides the log
    path (a small tmpfs, say); ``config`` the robot's limits (the served chain is arm6's).
    ``timeout`` bounds the whole run, wall-clock s (a loaded machine plays cycles late).
    """
    deadline = time.monotonic() + timeout
    traj = directory / "pnp.json"
    if not traj.exists():
        plan_move(directory, config)
    log = directory / "run.csv" if log is None else log
    log.unlink(missing_ok=True)
    served: ServeProcess = spawn_server(CONFIG, "--return-delay", "0", timeout=20.0)
    try:
        cmd = [
            sys.executable, "-m", "hermite", "stream", str(traj), "-c", str(config),
            "--port", served.path, "--log", str(log), "--no-progress", *TOLERANT, *extra,
        ]  # fmt: skip
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        pipe = subprocess.PIPE
        proc = subprocess.Popen(cmd, stdout=pipe, stderr=pipe, text=True, env=env)
        printed = bytearray()  # what it printed while the signals waited
        try:
            if act is not None:
                wait_for_log(proc, log, deadline, at=at, printed=printed)
                act(proc, served)
            for k, signum in enumerate(signals):
                flag = "stopping" if k else ""
                wait_for_log(proc, log, deadline, at=at, flag=flag, printed=printed)
                proc.send_signal(signum)
            out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
            out = printed.decode() + out
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
        rows = []
        if log.exists():
            with log.open(newline="") as f:
                rows = list(csv.DictReader(f))
        alive = served.process.poll() is None
        servos = read_servos(served.path, [1, 2, 3, 4, 5, 6]) if alive else []
    finally:
        if served.process.poll() is None:
            served.process.send_signal(signal.SIGCONT)
            served.process.send_signal(signal.SIGTERM)
            served.process.wait(10)
    return Outcome(proc.returncode, out, err, rows[-1] if rows else {}, servos)


def _pause(process: subprocess.Popen[str], seconds: float) -> None:  # pragma: no cover
    process.send_signal(signal.SIGSTOP)
    time.sleep(seconds)  # a tool, not a test: the freeze is real time
    process.send_signal(signal.SIGCONT)


def _table() -> None:  # pragma: no cover - a tool for the issue's table
    import tempfile

    full = Path(os.environ.get("FULL_TMPFS", "/nonexistent"))
    scenarios: list[tuple[str, tuple[signal.Signals, ...], tuple[str, ...], Any, Any]] = [
        ("SIGTERM", (signal.SIGTERM,), (), None, None),
        ("SIGHUP", (signal.SIGHUP,), (), None, None),
        ("SIGQUIT", (signal.SIGQUIT,), (), None, None),
        ("SIGINT", (signal.SIGINT,), (), None, None),
        ("SIGINT twice", (signal.SIGINT, signal.SIGINT), (), None, None),
        ("SIGTERM twice", (signal.SIGTERM, signal.SIGTERM), (), None, None),
        ("SIGTERM, --hold", (signal.SIGTERM,), ("--hold",), None, None),
        ("server frozen 0.3 s", (), (), lambda p, s: _pause(s.process, 0.3), None),
        ("server frozen 2 s", (), (), lambda p, s: _pause(s.process, 2.0), None),
        ("server killed", (), (), lambda p, s: s.process.kill(), None),
        ("host stall 0.3 s, --watchdog 0", (), ("--watchdog", "0"),
         lambda p, s: _pause(p, 0.3), None),
        ("disk full (64 kB tmpfs)", (), (), None, full / "run.csv"),
        ("completed", (), (), None, None),
    ]  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        only = os.environ.get("SCENARIOS")
        for name, sigs, extra, act, log in scenarios:
            if only and name not in only.split("|"):
                continue
            if log is not None and not log.parent.is_dir():
                print(f"| {name} | skipped: no {log.parent} |")
                continue
            o = stream_and_signal(Path(tmp), sigs, extra=extra, act=act, log=log)
            last = o.stdout.strip().splitlines()[-1] if o.stdout.strip() else ""
            servos = (
                f"torque {sorted({s.torque for s in o.servos})}, watchdog "
                f"{sorted({s.watchdog for s in o.servos})}, hw error "
                f"{sorted({s.hardware_error for s in o.servos})}, max |goal-pos| "
                f"{max(abs(s.goal - s.position) for s in o.servos)} ticks"
                if o.servos
                else "server gone"
            )
            row = f"{o.last_row.get('cycle')}: stop={o.last_row.get('stop')!r} "
            row += f"flags={o.last_row.get('flags')!r}"
            tb = "Traceback" in o.stderr
            print(f"| {name} | {o.code} | {servos} | {row} | traceback: {tb} | {last} |")


if __name__ == "__main__":  # pragma: no cover
    _table()
