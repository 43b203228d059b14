"""What the streaming benchmarks share: the pty server, timed cycles, moves, configs, rows.

Used by ``bench_stream.py`` (Dynamixel, several buses) and ``bench_stream_feetech.py``, and
by ``tests/sim/test_multibus_pty.py`` (:func:`multibus_config`). Rules:

- Every figure is printed with the machine's load average at that moment (:func:`load`):
  the machine is shared, and a figure from a loaded run says so.
- A bus that fails to connect or a run that raises is reported as a row (:func:`attempt`),
  not a traceback: the other rows still count.
- Rates are the median of ``--repeat`` trials (:func:`median_trial`), each trial's CPU time
  from :func:`time.process_time`.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from drivers import MonotonicClock, Streamer
from drivers.errors import DriverError
from drivers.family import make_bus
from sim import ServeProcess, spawn_server
from sim.errors import PtyError
from trajectory import plan
from trajectory.config import RobotConfig, parse_config

__all__ = [
    "ALOHA_BUSES",
    "ROOT",
    "Trial",
    "attempt",
    "load",
    "long_move_n",
    "median_trial",
    "multibus_config",
    "served",
    "stream",
    "stream_header",
    "stream_on",
    "stream_parser",
    "stream_row",
    "stream_seconds",
    "timed_cycles",
]

_T = TypeVar("_T")
#: The repository (``configs/`` is below it).
ROOT = Path(__file__).resolve().parents[1]
#: Bus names of an ALOHA-sized robot (four arms, four adapters).
ALOHA_BUSES = ("left_leader", "left_follower", "right_leader", "right_follower")
#: (rate Hz, CPU s per cycle, failed cycles) of one back-to-back trial.
Trial = tuple[float, float, int]


def load() -> str:
    """The 1-minute load average and core count, e.g. ``load 0.42/2``."""
    if not hasattr(os, "getloadavg"):
        return "load ?"
    return f"load {os.getloadavg()[0]:.2f}/{os.cpu_count()}"


@contextlib.contextmanager
def served(config: str | os.PathLike[str], *args: str) -> Iterator[ServeProcess]:
    """``hermite sim serve`` for the block; on leaving, stopped (SIGTERM, then kill).

    The server's summary line (CPU seconds it used) is printed after it stops.
    """
    try:
        server = spawn_server(config, *args)
    except PtyError as exc:
        raise SystemExit(f"pty server did not start: {exc}") from None
    try:
        yield server
    finally:
        proc = server.process
        proc.terminate()
        try:
            _, err = proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        if err.strip():
            print(f"   server {Path(config).name}: {err.strip().splitlines()[-1]}")


def attempt(what: str, fn: Callable[[], _T]) -> _T | None:
    """``fn()``, or None after printing why it failed (a driver error: connect, a lost port)."""
    try:
        return fn()
    except (DriverError, OSError) as exc:
        print(f"   {what}: FAILED ({type(exc).__name__}: {exc})")
        return None


def timed_cycles(cycle: Callable[[], bool], seconds: float) -> Trial:
    """Run ``cycle`` (True = it succeeded) back to back: (rate Hz, CPU s per cycle, failures)."""
    n = fails = 0
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        fails += not cycle()
        n += 1
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return n / wall, cpu / n, fails


def median_trial(trial: Callable[[], Trial], repeat: int) -> Trial:
    """The trial of median rate among ``repeat`` runs of ``trial`` (failures summed)."""
    runs = sorted((trial() for _ in range(max(1, repeat))), key=lambda r: r[0])
    rate, cpu, _ = runs[len(runs) // 2]
    return rate, cpu, sum(r[2] for r in runs)


def write_read_cycle(bus: Any, n: int) -> Callable[[], bool]:
    """One ``write_positions`` (zeros) + ``read_state`` on ``bus``; False if it raised."""
    q = np.zeros(n)

    def cycle() -> bool:
        try:
            bus.write_positions(q)
            bus.read_state()
        except OSError:  # BusError and PortError are OSErrors
            return False
        return True

    return cycle


def long_move_n(config: RobotConfig, duration: float, seed: int = 11) -> Any:
    """Rest-to-rest random waypoints within half the limits, home to home, >= duration."""
    rng = np.random.default_rng(seed)
    lim = config.limits
    n = config.n_joints
    mid, half = (lim.lower + lim.upper) / 2, (lim.upper - lim.lower) / 4
    pts = [np.zeros(n)]
    while True:
        pts.append(np.clip(mid + half * rng.uniform(-1, 1, n), lim.lower, lim.upper))
        traj = plan(np.vstack([*pts, np.zeros(n)]), lim, joint_names=config.joint_names)
        if traj.duration >= duration:
            return traj


def multibus_config(
    n_buses: int,
    servos_per_bus: int,
    *,
    model: str = "XM430-W350",
    baudrate: int = 1_000_000,
    name: str = "aloha-sized",
) -> RobotConfig:
    """``n_buses`` buses (:data:`ALOHA_BUSES` names) of ``servos_per_bus`` servos each.

    IDs 1..servos_per_bus on every bus, joints ``BUS/jK`` within ±2 rad, 2 rad/s, 6 rad/s².
    """
    joints = [
        {
            "name": f"{bus}/j{k}",
            "id": k + 1,
            "model": model,
            "bus": bus,
            "min": -2.0,
            "max": 2.0,
            "max_velocity": 2.0,
            "max_acceleration": 6.0,
        }
        for bus in ALOHA_BUSES[:n_buses]
        for k in range(servos_per_bus)
    ]
    buses = [{"name": b, "baudrate": baudrate} for b in ALOHA_BUSES[:n_buses]]
    return parse_config({"robot": {"name": name}, "buses": buses, "joints": joints})


def open_stock_or_ours(
    kind: str, path: str, stock: Callable[[str], Any], ours: Callable[[str], Any], baud: int
) -> Any:
    """Open ``path`` with the vendor SDK's own port (``kind == "stock"``: ``stock(path)``,
    opened with ``openPort()``) or with ours (``ours(path)``, opened at ``baud``)."""
    if kind == "stock":
        port = stock(path)
        if not port.openPort():
            raise SystemExit(f"stock PortHandler cannot open {path}")
        return port
    port = ours(path)
    port.open(baud)
    return port


def stream_parser(doc: str | None, port_class: str) -> argparse.ArgumentParser:
    """The options both streaming benchmarks take (``port_class`` names the port whose
    latency allowance ``--latency-ms`` sets); each adds its own."""
    ap = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--full", action="store_true", help="200 Hz run for the full 30 s")
    ap.add_argument("--duration", type=float, default=None, help="200 Hz run length, s (default 5)")
    ap.add_argument("--rate-seconds", type=float, default=1.0, help="per max-rate trial, s")
    ap.add_argument(
        "--repeat", type=int, default=5, help="max-rate trials; the median counts (noise)"
    )
    ap.add_argument("--latency-ms", type=float, default=1.0, help=f"{port_class} latency allowance")
    ap.add_argument("--rate", type=float, default=200.0, help="streaming rate, Hz")
    ap.add_argument(
        "--failure-window",
        type=float,
        default=0.25,
        help="streamer failure window, s (default 0.25: on shared cores the pty server "
        "process itself is sometimes descheduled for tens of ms; the product default is 0.05)",
    )
    return ap


def stream_seconds(args: argparse.Namespace) -> float:
    """How long the streaming section runs, s: ``--duration``, else 30 with ``--full``, else 5."""
    return float(args.duration or (30.0 if args.full else 5.0))


def stream(bus: Any, clock: Any, traj: Any, rate: float, failure_window: float) -> Any:
    """``Streamer(bus, clock, rate=...).run(traj)`` as every benchmark runs it (approach on:
    a run before may have stopped away from the trajectory's start)."""
    streamer = Streamer(
        bus,
        clock,
        rate=rate,
        progress=False,
        start_tolerance=0.1,
        failure_window=failure_window,
        approach=True,
    )
    return streamer.run(traj)


def stream_on(
    open_port: Callable[[], Any], config: RobotConfig, traj: Any, args: argparse.Namespace
) -> Any:
    """:func:`stream` at ``args.rate`` (``args.failure_window``) on ``config``'s family bus
    over ``open_port()``; the port is closed afterwards (the bus does not own it)."""
    port = open_port()
    clock = MonotonicClock()
    try:
        with make_bus(config, port=port, clock=clock) as bus:
            return stream(bus, clock, traj, args.rate, args.failure_window)
    finally:
        port.closePort()


def stream_header(first: str) -> str:
    """The header of a streamer table whose first column is ``first``."""
    return (
        f"   {first:<8}{'cycles':>7}{'p50 ms':>8}{'p99 ms':>8}{'max ms':>8}{'late99':>8}"
        f"{'missed':>7}{'overrun':>8}{'CPU/cycle':>11}{'fails':>6}  stop, load"
    )


def stream_row(first: str, r: Any) -> str:
    """One row: period error p50/p99/max, lateness p99, missed, overruns, CPU, stop, load."""
    per = r.cpu_time / max(r.cycles, 1)
    late99 = r.lateness.percentile(99) if r.lateness.size else 0.0  # no array of samples
    return (
        f"   {first:<8}{r.cycles:7d}{r.period_p50 * 1e3:8.3f}{r.period_p99 * 1e3:8.3f}"
        f"{r.period_max * 1e3:8.3f}{late99 * 1e3:8.3f}{r.missed_deadlines:7d}{r.overruns:8d}"
        f"{per * 1e3:9.3f} ms{r.read_failures:6d}  {r.reason.value}, {load()}"
    )


def spread(values: list[float]) -> str:
    """``median (min-max)`` of ``values``, 2 decimals."""
    return f"{statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})"
