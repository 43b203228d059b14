"""Feetech streaming benchmark over the pty server: rate vs the wire limit, 200 Hz timing, CPU.

Setup (issue 10): ``hermite sim serve -c configs/so101.toml`` in its own process, 6 STS3215
at 1 Mbps, wire time emulated by the server. The official SDK's stock
``scservo_sdk.PortHandler`` (a non-blocking read the caller polls, 16 ms latency allowance)
drives the same cycle in the same run, next to :class:`drivers.feetech.port.FeetechPort`
(fd waits). :class:`drivers.feetech.FeetechBus` takes either port.

1. Highest sustained rate of the driver's cycle (SYNC WRITE of the 7-byte goal block +
   SYNC READ of position and speed), back to back, next to the wire limit computed for the
   same packets (:func:`drivers.feetech.link.wire_cycle_time`: 130 bytes, 769 Hz) as a
   ratio; the median of ``--repeat`` trials. Target >= 85 %. ``srv CPU`` is the server
   process's CPU time per cycle over all the trials (Linux ``/proc``; ``?`` elsewhere).
   The ``floor`` row is the same two packets and the same reply with no driver at all
   (prebuilt bytes, one ``poll`` + ``read``, nothing checked): the rate the server and the
   pty allow any client on this machine at this moment.
2. ``Streamer`` at 200 Hz (default 5 s; ``--full`` 30 s): p50/p99/max period error,
   missed deadlines, CPU per cycle, stock handler vs ours. Target p99 <= 0.3 ms, no missed
   deadline.

Run: ``python benchmarks/bench_stream_feetech.py [--full] [--duration S] [--repeat K]``. The
machine is shared: every row carries the load average; the ratios are the point.
"""

from __future__ import annotations

import argparse
import functools
import os
import select
from collections.abc import Callable
from typing import Any

import scservo_sdk as scs
from _common import (
    ROOT,
    attempt,
    load,
    long_move_n,
    median_trial,
    open_stock_or_ours,
    served,
    stream_header,
    stream_on,
    stream_parser,
    stream_row,
    stream_seconds,
    timed_cycles,
    write_read_cycle,
)

from drivers.feetech import protocol as p
from drivers.feetech.bus import FeetechBus
from drivers.feetech.link import wire_cycle_time
from drivers.feetech.port import FeetechPort
from trajectory.config import load_config

CONFIG_PATH = ROOT / "configs" / "so101.toml"
BAUD = 1_000_000


def open_port(kind: str, path: str, latency_ms: float) -> Any:
    ours = functools.partial(FeetechPort, latency_ms=latency_ms)
    return open_stock_or_ours(kind, path, scs.PortHandler, ours, BAUD)


def process_cpu(pid: int) -> float | None:
    """CPU seconds (user + system) process ``pid`` has used, from ``/proc`` (None elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def max_rate(
    kind: str, path: str, config: Any, args: argparse.Namespace, server_pid: int
) -> tuple[Any, float | None]:
    """The median trial, and the server's CPU seconds per cycle over all the trials."""
    port = open_port(kind, path, args.latency_ms)
    try:
        with FeetechBus(config, port=port) as bus:
            cycle = write_read_cycle(bus, config.n_joints)
            if kind == "floor":
                cycle = floor_cycle(port, bus.ids)
            count = [0]

            def counted() -> bool:
                count[0] += 1
                return cycle()

            cpu0 = process_cpu(server_pid)
            trial = median_trial(lambda: timed_cycles(counted, args.rate_seconds), args.repeat)
            cpu1 = process_cpu(server_pid)
    finally:
        port.closePort()
    if cpu0 is None or cpu1 is None or not count[0]:
        return trial, None
    return trial, (cpu1 - cpu0) / count[0]


def floor_cycle(port: FeetechPort, ids: tuple[int, ...]) -> Callable[[], bool]:
    """The cycle's bytes with no driver: prebuilt SYNC WRITE (goal 2048, acceleration and
    speed 0) and SYNC READ, then one ``poll`` + ``read`` per burst until the reply's length
    (20 ms at most); False when it did not all come."""
    write = p.sync_write(41, 7, {sid: bytes((0, 0, 8, 0, 0, 0, 0)) for sid in ids})
    read = p.sync_read(56, 4, ids)
    fd = port.ser.fileno()
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    want = 10 * len(ids)

    def cycle() -> bool:
        os.write(fd, write)
        os.write(fd, read)
        got = 0
        while got < want:
            if not poller.poll(20):
                return False
            got += len(os.read(fd, want - got))
        return True

    return cycle


def streamed(kind: str, path: str, config: Any, traj: Any, args: argparse.Namespace) -> Any:
    return stream_on(lambda: open_port(kind, path, args.latency_ms), config, traj, args)


def main() -> int:
    ap = stream_parser(__doc__, "FeetechPort")
    ap.add_argument("--skip-stock", action="store_true", help="measure our port only")
    args = ap.parse_args()
    duration = stream_seconds(args)
    config = load_config(CONFIG_PATH)
    wire = 1.0 / wire_cycle_time(6, BAUD)
    kinds = ("ours",) if args.skip_stock else ("ours", "stock")
    rate_kinds = (*kinds, "floor")
    with served(CONFIG_PATH) as server:
        path = server.path
        print(f"pty server: {path} (6 x STS3215, {BAUD} bps, wire time emulated), {load()}")
        print("\n1. highest sustained FeetechBus cycle rate (SYNC WRITE 7 B + SYNC READ 4 B)")
        print(
            f"   {'port':<8}{'rate Hz':>9}{'wire Hz':>9}{'ratio':>7}{'CPU/cycle':>11}"
            f"{'srv CPU':>11}{'fails':>6}  load"
        )
        pid = server.process.pid
        for kind in rate_kinds:
            got = attempt(kind, lambda kind=kind: max_rate(kind, path, config, args, pid))
            if got is not None:
                (rate, cpu, fails), srv = got
                srv_text = "?" if srv is None else f"{srv * 1e3:.3f} ms"
                print(
                    f"   {kind:<8}{rate:9.0f}{wire:9.0f}{rate / wire:7.2f}{cpu * 1e3:9.3f} ms"
                    f"{srv_text:>11}{fails:6d}  {load()}"
                )

        print(f"\n2. Streamer at {args.rate:g} Hz for {duration:g} s, stock PortHandler vs ours")
        traj = long_move_n(config, duration, seed=2024)
        print(stream_header("port"))
        for kind in reversed(kinds):
            r = attempt(kind, lambda kind=kind: streamed(kind, path, config, traj, args))
            if r is not None:
                print(stream_row(kind, r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
