"""Streaming benchmark over the pty server: rate vs the wire limit, timing and CPU at 200 Hz.

Setup (issue 4): ``hermite sim serve`` in its own process, 6 XM430-W350 at 1 Mbps, Return
Delay Time 0, wire time emulated by the server. The SDK's stock ``PortHandler`` is measured
in the same run, against the same server, next to :class:`drivers.port.SerialPortHandler`.

1. Highest sustained cycle rate, back to back, for the cycle of reference §5 (sync write of
   Goal Position + read of Present Position, 4 bytes) with Fast Sync Read and Sync Read,
   shown next to the wire limit computed for the same packets (833 / 649 Hz) as a ratio;
   then the full ``DynamixelBus`` cycle (``write_positions`` + ``read_state``, the 10-byte
   current/velocity/position block) against its own wire limit.
2. ``Streamer`` at 200 Hz (default 5 s; ``--full`` for 30 s): p50/p99/max period error,
   missed deadlines, overruns, CPU per cycle; stock handler vs ours.
3. The cost of one timeout (a servo that does not answer): wall and CPU time.
4. Several buses (issue 11): four buses x 7 XM430-W350 (ALOHA-sized), each on its own pty
   (four adapters), each served by its own ``hermite sim serve`` process (``--servers
   one``: one process for all, a thread per bus), driven by one
   :class:`drivers.multibus.MultiBus` (every bus driven from the calling thread: all
   writes, all read requests, then each reply), next to one bus of the same 7 servos in the
   same run: back-to-back cycle time in ``--trials`` rounds (one bus, then four, each the
   median of ``--repeat`` trials; the ratio's median counts) with the client's CPU per
   cycle and the servers' CPU (cores busy, from ``/proc``), then the
   ``Streamer`` at 50 Hz and 200 Hz (p50/p99 period error, missed deadlines). Target: four
   buses cost <= 1.3x one bus's cycle time (the adapters work in parallel).

Run: ``python benchmarks/bench_stream.py [--full] [--duration S] [--repeat K] [--trials R]
[--only-multibus] [--servers one|per-bus]``; the median of ``--repeat`` max-rate trials
counts, every row carries the load average, a bus that fails to connect is a row, not a
traceback (shared machine).
Targets: sustained rate ≥ 75 % of the wire limit, p99 period error ≤ 0.3 ms at 200 Hz, no
missed deadline, CPU per cycle well below the stock handler's. The machine is shared (two
cores): absolute figures drift between runs, the ratios are the point.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from _common import (
    ALOHA_BUSES,
    ROOT,
    attempt,
    load,
    long_move_n,
    median_trial,
    multibus_config,
    open_stock_or_ours,
    served,
    spread,
    stream,
    stream_header,
    stream_on,
    stream_parser,
    stream_row,
    stream_seconds,
    timed_cycles,
    write_read_cycle,
)
from dynamixel_sdk import (
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from drivers import DynamixelBus, MonotonicClock
from drivers.dynamixel import wire_cycle_time
from drivers.dynamixel.port import SerialPortHandler
from drivers.multibus import MultiBus
from trajectory.config import config_to_toml, load_config

CONFIG_PATH = ROOT / "configs" / "arm6.toml"
BAUD = 1_000_000
READ_NAMES = {True: "fast sync read", False: "sync read"}


def wire_limit_hz(n: int, length: int, *, fast: bool, baud: int = BAUD) -> float:
    """Reference §5 wire-only bound for the same packets, Hz (RDT 0)."""
    return 1.0 / wire_cycle_time(n, baud, fast=fast, read_length=length)


def open_port(kind: str, path: str, latency_ms: float = 1.0) -> Any:
    ours = functools.partial(SerialPortHandler, latency_ms=latency_ms)
    return open_stock_or_ours(kind, path, PortHandler, ours, BAUD)


def raw_cycle_rate(port: Any, *, fast: bool, seconds: float) -> tuple[float, float, int]:
    """Back-to-back sync write (116, 4 B) + (fast) sync read (132, 4 B) with the bare SDK."""
    ph = PacketHandler(2.0)
    ids = range(1, 7)
    gsw = GroupSyncWrite(port, ph, 116, 4)
    for i in ids:
        gsw.addParam(i, list((2048).to_bytes(4, "little")))
    gsr = GroupSyncRead(port, ph, 132, 4)
    for i in ids:
        gsr.addParam(i)

    def cycle() -> bool:
        gsw.txPacket()
        return bool((gsr.fastSyncRead() if fast else gsr.txRxPacket()) == COMM_SUCCESS)

    return timed_cycles(cycle, seconds)


def print_rate_row(
    kind: str, name: str, measured: tuple[float, float, int], wire: float, note: str = ""
) -> None:
    """One row of table 1: measured rate next to the wire limit, as a ratio."""
    rate, cpu, fails = measured
    print(
        f"   {kind:<8}{name:<20}{rate:9.0f}{wire:9.0f}{rate / wire:7.2f}"
        f"{cpu * 1e3:9.3f} ms{fails:6d}{note}"
    )


def timeout_cost(port: Any, n: int) -> tuple[float, float]:
    """Wall and CPU seconds per ping of an absent ID (the SDK's timeout path)."""
    ph = PacketHandler(2.0)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        ph.ping(port, 99)
    return (time.perf_counter() - t0) / n, (time.process_time() - c0) / n


SERVOS_PER_BUS = 7


def multibus_section(args: argparse.Namespace, tmp: Path) -> None:
    """Section 4: four buses over four ptys vs one bus of the same servos, same run.

    The cycle-time ratio is the median over ``--trials`` rounds, each round one bus then
    four buses back to back (so both see the same load); every row carries the load.
    """
    four = multibus_config(len(ALOHA_BUSES), SERVOS_PER_BUS)
    if args.switch_interval_ms:
        import sys

        # the bus threads hand the interpreter lock to each other at every poll(); a short
        # switch interval also bounds how long a thread whose reply arrived waits for it
        sys.setswitchinterval(args.switch_interval_ms * 1e-3)
    with contextlib.ExitStack() as stack:
        servers, paths = multibus_servers(stack, four, tmp, one_process=args.servers == "one")
        how = "one pty server process for all" if args.servers == "one" else "one pty server each"
        print(
            f"\n4. several buses: {len(ALOHA_BUSES)} buses x {SERVOS_PER_BUS} XM430-W350, {how}, "
            f"MultiBus (one client thread) vs one bus, same run, {load()}"
        )

        def make(n_buses: int, clock: Any) -> MultiBus:
            config = multibus_config(n_buses, SERVOS_PER_BUS)
            buses = {
                name: DynamixelBus(
                    config.for_bus(name), port=p, clock=clock, latency_ms=args.latency_ms
                )
                for name, p in zip(config.bus_names, paths, strict=False)
            }
            return MultiBus(buses, config.limits)

        def trial(n_buses: int) -> Any:
            with make(n_buses, MonotonicClock()) as bus:
                cycle = write_read_cycle(bus, n_buses * SERVOS_PER_BUS)
                used = servers[:n_buses] if len(servers) > 1 else servers
                cpu0, t0 = servers_cpu(used), time.perf_counter()
                best = median_trial(lambda: timed_cycles(cycle, args.rate_seconds), args.repeat)
                busy = (servers_cpu(used) - cpu0) / (time.perf_counter() - t0)
                return (*best, busy)

        print(
            f"   {'round':<7}{'1 bus ms':>9}{'CPU/cyc':>9}{'servers':>8}{'4 buses ms':>11}"
            f"{'CPU/cyc':>9}{'servers':>8}{'ratio':>7}{'fails':>7}  load"
        )
        print("   (CPU/cyc: the client's CPU per cycle; servers: their CPU, cores busy)")
        ratios = []
        for k in range(args.trials):
            one = attempt(f"round {k + 1}, one bus", lambda: trial(1))
            many = attempt(f"round {k + 1}, four buses", lambda: trial(4))
            if one is None or many is None:
                continue
            ratios.append(one[0] / many[0])
            print(
                f"   {k + 1:<7}{1e3 / one[0]:9.3f}{one[1] * 1e3:9.3f}{one[3]:8.2f}"
                f"{1e3 / many[0]:11.3f}{many[1] * 1e3:9.3f}{many[3]:8.2f}{ratios[-1]:7.2f}"
                f"{one[2] + many[2]:7d}  {load()}"
            )
        if ratios:
            verdict = "meets" if statistics.median(ratios) <= 1.3 else "MISSES"
            print(
                f"   four buses / one bus cycle time, median (range) of {len(ratios)} rounds: "
                f"{spread(ratios)} ({verdict} the <= 1.3 target)"
            )
        virtual = {n: virtual_cycle(n) for n in (1, 4)}
        print(
            f"   simulated wire time (in-process chains, virtual clocks): one bus "
            f"{virtual[1] * 1e3:.3f} ms, four buses {virtual[4] * 1e3:.3f} ms per cycle "
            f"(ratio {virtual[4] / virtual[1]:.2f})"
        )
        print(stream_header("Hz/buses"))
        seconds = min(args.duration or 5.0, 10.0)
        for rate in (50.0, 200.0):
            for n_buses in (1, 4):
                traj = long_move_n(multibus_config(n_buses, SERVOS_PER_BUS), seconds)

                def run(n_buses: int = n_buses, rate: float = rate, traj: Any = traj) -> Any:
                    clock = MonotonicClock()
                    with make(n_buses, clock) as bus:
                        return stream(bus, clock, traj, rate, args.failure_window)

                r = attempt(f"{rate:g} Hz, {n_buses} buses", run)
                if r is not None:
                    print(stream_row(f"{rate:g}/{n_buses}", r))


def multibus_servers(
    stack: contextlib.ExitStack[Any], config: Any, tmp: Path, *, one_process: bool
) -> tuple[list[Any], list[str]]:
    """The ``hermite sim serve`` processes of ``config``'s buses and the pty path of each
    bus in [[buses]] order: one process serving every bus (``one_process``; it prints one
    line per bus), or one process per bus."""
    if one_process:
        path = tmp / "buses.toml"
        path.write_text(config_to_toml(config))
        server = stack.enter_context(served(path, "--return-delay", "0"))
        out = server.process.stdout
        rest = [out.readline().split()[-1] for _ in config.bus_names[1:]] if out else []
        return [server], [server.path, *rest]
    servers = []
    for name in config.bus_names:
        path = tmp / f"{name}.toml"
        path.write_text(config_to_toml(config.for_bus(name)))
        servers.append(stack.enter_context(served(path, "--return-delay", "0")))
    return servers, [s.path for s in servers]


def servers_cpu(servers: list[Any]) -> float:
    """CPU seconds (user + system) the server processes used so far (Linux ``/proc``)."""
    total = 0.0
    for server in servers:
        try:
            fields = Path(f"/proc/{server.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            return float("nan")
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def virtual_cycle(n_buses: int, cycles: int = 50) -> float:
    """Seconds of simulated time per write + read cycle, each bus its own chain and clock."""
    from sim.arm import SimulatedArm

    arm = SimulatedArm(multibus_config(n_buses, SERVOS_PER_BUS))
    with arm.bus() as bus:
        t0 = arm.clock.now()
        for _ in range(cycles):
            bus.write_positions(bus.read_state().position)
        return (arm.clock.now() - t0) / cycles


def rate_section(args: argparse.Namespace, path: str, config: Any) -> None:
    """Section 1: the highest sustained cycle rate, raw port and DynamixelBus, ours and stock."""
    print("\n1. highest sustained cycle rate, 6 servos (sync write goal + read present position)")
    print(
        f"   {'handler':<8}{'read':<20}{'rate Hz':>9}{'wire Hz':>9}{'ratio':>7}"
        f"{'CPU/cycle':>11}{'fails':>6}"
    )
    for kind in ("ours", "stock"):
        port = open_port(kind, path, args.latency_ms)
        try:
            for fast in (True, False):

                def raw(fast: bool = fast, port: Any = port) -> tuple[float, float, int]:
                    return raw_cycle_rate(port, fast=fast, seconds=args.rate_seconds)

                best = median_trial(raw, args.repeat)
                print_rate_row(kind, READ_NAMES[fast], best, wire_limit_hz(6, 4, fast=fast))
        finally:
            port.closePort()
    print("   (wire limits from reference §5: 833 Hz fast sync read, 649 Hz sync read)")
    for kind in ("ours", "stock"):
        port = open_port(kind, path, args.latency_ms)
        for fast in (True, False):

            def bus_rate(fast: bool = fast, port: Any = port) -> Any:
                with DynamixelBus(config, port=port, fast_read=fast) as bus:
                    cycle = write_read_cycle(bus, config.n_joints)
                    return median_trial(lambda: timed_cycles(cycle, args.rate_seconds), args.repeat)

            on_bus = attempt(f"{kind} bus {READ_NAMES[fast]}", bus_rate)
            if on_bus is not None:
                wire = wire_limit_hz(6, 10, fast=fast)
                note = "   (DynamixelBus, 10-byte state block)"
                print_rate_row(kind, "bus " + READ_NAMES[fast], on_bus, wire, note)
        port.closePort()


def stream_section(args: argparse.Namespace, path: str, config: Any, duration: float) -> None:
    """Section 2: the Streamer at ``args.rate`` for ``duration`` s, stock PortHandler vs ours."""
    print(
        f"\n2. Streamer at {args.rate:g} Hz for {duration:g} s (fast sync read), "
        "stock PortHandler vs ours, same server"
    )
    traj = long_move_n(config, duration, seed=2024)
    print(f"   trajectory: {traj.n_segments} segments, {traj.duration:.1f} s")
    print("   period error |actual - nominal| p50/p99/max; 'late99' = wake after the deadline")
    print(stream_header("handler"))
    cpu_per: dict[str, float] = {}
    for kind in ("stock", "ours"):

        def streamed(kind: str = kind) -> Any:
            return stream_on(lambda: open_port(kind, path, args.latency_ms), config, traj, args)

        r = attempt(kind, streamed)
        if r is not None:
            cpu_per[kind] = r.cpu_time / max(r.cycles, 1)
            print(stream_row(kind, r))
    if len(cpu_per) == 2:
        print(
            f"   CPU per cycle ours / stock = {cpu_per['ours'] / cpu_per['stock']:.2f}; "
            "target p99 period error <= 0.3 ms"
        )


def timeout_section(args: argparse.Namespace, path: str) -> None:
    """Section 3: the cost of one timeout (a servo that does not answer)."""
    print("\n3. a servo that does not answer (ping ID 99, 10 times): cost of one timeout")
    for kind in ("stock", "ours"):
        port = open_port(kind, path, args.latency_ms)
        wall, cpu = timeout_cost(port, 10)
        port.closePort()
        print(
            f"   {kind:<8}{wall * 1e3:7.2f} ms wall, {cpu * 1e3:6.2f} ms CPU per timeout "
            f"(CPU/wall {cpu / wall:.2f})"
        )


def main() -> int:
    ap = stream_parser(__doc__, "SerialPortHandler")
    ap.add_argument(
        "--only-multibus", action="store_true", help="run section 4 (several buses) only"
    )
    ap.add_argument(
        "--switch-interval-ms",
        type=float,
        default=0.0,
        help="section 4: sys.setswitchinterval in ms for the bus threads (0: keep Python's 5 ms)",
    )
    ap.add_argument("--trials", type=int, default=5, help="section 4: rounds of 1 vs 4 buses")
    ap.add_argument(
        "--servers",
        choices=("one", "per-bus"),
        default="per-bus",
        help="section 4: one 'hermite sim serve' per bus (default, as adapters) or one for all",
    )
    args = ap.parse_args()
    if args.only_multibus:
        with tempfile.TemporaryDirectory() as tmp:
            multibus_section(args, Path(tmp))
        return 0
    duration = stream_seconds(args)
    config = load_config(CONFIG_PATH)
    with served(CONFIG_PATH, "--return-delay", "0") as server:
        path = server.path
        print(
            f"pty server: {path} (6 x XM430-W350, {BAUD} bps, return delay 0, wire time "
            f"emulated), {load()}"
        )
        rate_section(args, path, config)
        stream_section(args, path, config, duration)
        timeout_section(args, path)
        with tempfile.TemporaryDirectory() as tmp:
            multibus_section(args, Path(tmp))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
