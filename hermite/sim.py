"""``hermite sim serve``: a simulated servo chain on a pseudo-terminal, in real time."""

from __future__ import annotations

import argparse
import gc
import signal
import sys
from typing import Any

from hermite._common import add_config_argument, add_faults_arguments, add_subcommand

__all__ = ["register", "run"]

_DESCRIPTION = """\
Serve the servo chain described by --config on a new pseudo-terminal, in real time: a
byte-exact Dynamixel Protocol 2.0 device (X-series control tables, wire time, return
delay, motor dynamics). Any program using dynamixel-sdk can open the printed path as if it
were a USB adapter. The first line printed is 'serving N servos on /dev/pts/K'. A config
with [[buses]] gets one pty per bus, all served at once, one line each in [[buses]] order:
'serving N servos on bus NAME: /dev/pts/K'. Runs until interrupted (Ctrl-C or SIGTERM),
then closes the ptys and exits with status 0.
"""

_EPILOG = """\
fault spec (--faults), comma-separated, times in seconds since start:
  drop=P  corrupt=P  latency=S  jitter=S     optional ':IDS' and '@START[-END]'
  silent=IDS@A-B  overload=IDS@A  overheat=IDS@A[-B]  voltage=IDS@A[-B]  stall=IDS@A[-B]
  IDS is 3, 3+4 or *
  BUS:ITEM (a config with [[buses]]): that bus only, e.g. left_follower:silent=3@2-3;
  an item without BUS: applies to every bus

examples:
  hermite sim serve --config configs/arm6.toml
  hermite sim serve --config configs/arm6.toml --baud 57600 --return-delay 0
  hermite sim serve --config configs/arm6.toml --faults "drop=0.01,silent=3@5-6" --seed 7
  hermite sim serve --config configs/aloha.toml --faults "right_leader:overload=4@10"
"""


_HELP = "simulated servo chain: 'hermite sim serve' serves it on a pty"
_SERVE_HELP = "serve the chain of --config on a pseudo-terminal in real time"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``sim`` subcommand (with its ``serve`` action) to *subparsers*."""
    parser = add_subcommand(subparsers, "sim", _HELP, "Simulated Dynamixel servo chain.")
    actions = parser.add_subparsers(dest="sim_command", metavar="{serve}", title="actions")
    actions.required = True
    serve = add_subcommand(
        actions,
        "serve",
        _SERVE_HELP,
        _DESCRIPTION,
        _EPILOG,
        run,
        arguments={"baudrate": "baud", "return_delay_time": "return_delay"},
    )
    add_config_argument(serve)
    serve.add_argument(
        "--baud",
        type=int,
        default=None,
        metavar="B",
        help="bus speed in bit/s for every servo (default: [bus] baudrate of the config)",
    )
    add_faults_arguments(serve, help="faults to inject (see below)", default="")
    serve.add_argument(
        "--hand",
        default="",
        metavar="SPEC",
        help="scripted hand moving shafts, e.g. '5:3300-4996@0-4' (steps, s; see sim.hand)",
    )
    serve.add_argument(
        "--return-delay",
        type=int,
        default=None,
        metavar="RAW",
        help="Return Delay Time register of every servo, 2 µs units (default: factory 250)",
    )


def _serve_all(chains: list[Any], servers: list[Any], serve_pty: Any, buses: list[str]) -> Any:
    """Serve every chain on its pty at once (the last in this thread, the others in their
    own threads) until the servers stop; the statistics summed over the servers.

    One line per pty, in ``buses`` order: ``serving N servos on PATH``, or for a named bus
    ``serving N servos on bus NAME: PATH`` (the path stays the last word).
    """
    import threading

    def line(chain: Any, bus: str, path: str) -> str:
        on = f"bus {bus}: " if bus else ""
        return f"serving {len(chain.servos)} servos on {on}{path}"

    if len(servers) > 1:
        # every server thread waits on its pty and must answer within the client's packet
        # timeout (a few ms): hand the interpreter lock over every 0.5 ms, not every 5 ms
        sys.setswitchinterval(5e-4)
    for chain, server, bus in zip(chains[:-1], servers[:-1], buses[:-1], strict=True):
        print(line(chain, bus, server.path), flush=True)
    results: list[Any] = []
    threads = [
        threading.Thread(target=lambda srv=srv: results.append(srv.serve_forever()), daemon=True)
        for srv in servers[:-1]
    ]
    for thread in threads:
        thread.start()
    last = chains[-1]
    stats = serve_pty(
        last,
        on_ready=lambda path: print(line(last, buses[-1], path), flush=True),
        server=servers[-1],
    )
    for server in servers:
        server.stop()
    for thread in threads:
        thread.join()
    for other in results:
        for name in ("reads", "writes", "bytes_in", "bytes_out", "bytes_dropped", "cpu_time"):
            setattr(stats, name, getattr(stats, name) + getattr(other, name))
        stats.handover_late.extend(other.handover_late)
    return stats


def run(args: Any) -> int:
    """Serve until SIGINT/SIGTERM; return 0."""
    from drivers.clock import MonotonicClock
    from hermite._common import load_robot_config
    from sim import Faults, SimulatedChain
    from sim.multi import faults_by_bus
    from sim.pty import PtyServer, serve_pty

    config = load_robot_config(args.config)
    faults = faults_by_bus(config, Faults.parse(args.faults))  # each bus's own
    parts = {name: config.for_bus(name) for name in config.bus_names} or {"": config}
    chains = []
    for k, (name, part) in enumerate(parts.items()):
        chain = SimulatedChain.from_config(
            part,
            faults=faults[name],
            seed=args.seed + k,
            clock=MonotonicClock(),
            return_delay_time=args.return_delay,
        )
        if args.hand:  # IDs a bus does not have are left alone
            from sim.hand import Hand

            chain.hand = Hand.parse(args.hand)
        if args.baud is not None:  # the servos check it (an InvalidInput naming "baudrate")
            for servo in chain.servos:
                servo.set_baudrate(args.baud)
            chain.set_host_baudrate(args.baud)
        chains.append(chain)
    servers = [PtyServer(chain) for chain in chains]

    def _stop(signum: int, frame: object) -> None:
        for server in servers:
            server.stop()

    previous = {sig: signal.signal(sig, _stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    # what start-up built (modules, tables, chains) lives until exit: keep it out of the
    # collector, so a full collection while serving scans only what serving allocates
    gc.collect()
    gc.freeze()
    try:
        stats = _serve_all(chains, servers, serve_pty, list(parts))
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    dropped = (
        f", {stats.bytes_dropped} status bytes dropped (the client left them unread)"
        if stats.bytes_dropped
        else ""
    )
    late = (
        f", handed over {stats.handover_percentile(50) * 1e3:.3f}/"
        f"{stats.handover_percentile(99) * 1e3:.3f} ms (p50/p99) after the wire time"
        if stats.handover_late
        else ""
    )
    print(
        f"stopped: {stats.reads} instruction chunks in, {stats.writes} status writes out, "
        f"{stats.cpu_time:.3f} s CPU in {stats.wall_time:.1f} s{late}{dropped}",
        file=sys.stderr,
    )
    return 0
