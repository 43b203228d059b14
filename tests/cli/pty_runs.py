"""Run ``hermite stream`` as a subprocess against ``hermite sim serve`` on a pty, in real time.

Shared by the real-time tests of ``tests/cli/test_stream_cli.py`` and by the table of the
shutdown scenarios (:mod:`tests.cli.pty_table`; ``python tests/cli/pty_table.py``, or this
file run as a script). The waits are bounded by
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
from dataclasses import dataclass, field
from pathlib import Path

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
#: The same for an STS3215 (Feetech): torque enable, status (the error byte), goal, present
#: speed and position; no Bus Watchdog (read as 0).
STS_REGISTERS = {"torque": 40, "hardware_error": 65, "goal": 42, "velocity": 58, "position": 56}


class EndedEarly(AssertionError):
    """``hermite stream`` exited before the run reached the point the test waited for."""


@dataclass
class Servo:
    """One servo read back after the run (raw control-table values, signed)."""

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
    #: Every row of the log, as read after the run.
    rows: list[dict[str, str]] = field(default_factory=list)
    #: The ``hermite stream`` command line that ran.
    command: list[str] = field(default_factory=list)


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


def read_servos(path: str, ids: list[int], family: str = "dynamixel") -> list[Servo]:
    """Every servo's torque, error, watchdog, goal, velocity and position, over the SDK
    (on our port with a 50 ms latency allowance: the stock port's 2 × 16 ms is shorter than
    a loaded server's stall); ``family="feetech"``: through scservo_sdk."""
    if family == "feetech":
        return _read_feetech(path, ids)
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


def _read_feetech(path: str, ids: list[int]) -> list[Servo]:
    """:func:`read_servos` of STS3215 servos, with scservo_sdk's own port and packet handler
    (each read tried up to five times, a late reply drained before the next try)."""
    import scservo_sdk as scs

    from tests._helpers import drain, retried

    port = scs.PortHandler(path)
    if not port.openPort():
        raise AssertionError(f"cannot open {path}")
    ph = scs.PacketHandler(0)
    again = {"between": lambda: drain(port)}
    out = []
    try:
        for sid in ids:
            got: dict[str, int] = {"watchdog": 0}
            for name, addr in STS_REGISTERS.items():
                size = 1 if name in ("torque", "hardware_error") else 2
                read = ph.read1ByteTxRx if size == 1 else ph.read2ByteTxRx
                value, result, _error = retried(
                    lambda r=read, a=addr, i=sid: r(port, i, a), lambda v: v[1] == 0, **again
                )
                if result != scs.COMM_SUCCESS:
                    raise AssertionError(f"ID {sid} address {addr}: {ph.getTxRxResult(result)}")
                got[name] = scs.SCS_TOHOST(value, 15) if size == 2 else value
            out.append(Servo(sid, **got))
    finally:
        port.closePort()
    return out


def plan_move(directory: Path, config: Path = CONFIG, move: Path = MOVE) -> Path:
    traj = directory / "pnp.json"
    subprocess.run(
        [sys.executable, "-m", "hermite", "plan", str(move), "-c", str(config), "-o", str(traj)],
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
    serve: Path = CONFIG,
    move: Path = MOVE,
    preexec: Callable[[], None] | None = None,
) -> Outcome:
    """Stream the pick-and-place move to a fresh ``hermite sim serve``; send the first of
    ``signals`` once the run is ``at`` s in, each further one once the controlled stop has
    begun (a signal sent while the same one is pending would merge with it); wait for the
    exit; read the servos back (none when the server is gone).

    ``act(streamer, server)``, if given, runs once the run is ``at`` s in, before the
    signals (freeze or kill the server, stop the streamer...); ``log`` overrides the log
    path (a small tmpfs, say); ``config`` the robot's limits, ``serve`` the chain served
    (its family and IDs are read back), ``move`` the waypoints planned (once per
    ``directory``); ``preexec`` runs in the streamer's process before it starts (a file
    size limit, say). ``timeout`` bounds the whole run, wall-clock s (a loaded machine
    plays cycles late).
    """
    from trajectory.config import load_config

    deadline = time.monotonic() + timeout
    traj = directory / "pnp.json"
    if not traj.exists():
        plan_move(directory, config, move)
    log = directory / "run.csv" if log is None else log
    log.unlink(missing_ok=True)
    chain = load_config(serve)
    served: ServeProcess = spawn_server(serve, "--return-delay", "0", timeout=20.0)
    try:
        cmd = [
            sys.executable, "-m", "hermite", "stream", str(traj), "-c", str(config),
            "--port", served.path, "--log", str(log), "--no-progress", *TOLERANT, *extra,
        ]  # fmt: skip
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        pipe = subprocess.PIPE
        proc = subprocess.Popen(
            cmd, stdout=pipe, stderr=pipe, text=True, env=env, preexec_fn=preexec
        )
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
                proc.send_signal(signal.SIGCONT)  # a stalled streamer cannot die stopped
                proc.kill()
                proc.wait(5)
        rows = []
        if log.exists():
            with log.open(newline="") as f:
                rows = list(csv.DictReader(f))
        alive = served.process.poll() is None
        ids = [j.id for j in chain.joints]
        servos = read_servos(served.path, ids, chain.bus.family) if alive else []
    finally:
        if served.process.poll() is None:
            served.process.send_signal(signal.SIGCONT)
            served.process.send_signal(signal.SIGTERM)
            served.process.wait(10)
    last = rows[-1] if rows else {}
    return Outcome(proc.returncode, out, err, last, servos, rows, cmd)


if __name__ == "__main__":  # pragma: no cover - the table lives in its own module
    sys.path.insert(0, str(ROOT))
    from tests.cli.pty_table import main

    main()
