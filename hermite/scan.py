"""``hermite scan``: find the servos on a bus (ID, model, firmware, baud rate)."""

from __future__ import annotations

import argparse
from typing import Any

from hermite._common import add_config_argument, add_port_argument, add_subcommand

__all__ = ["register", "run"]

_DESCRIPTION = """\
Broadcast-ping a Dynamixel Protocol 2.0 bus (or, with --family feetech or a Feetech
--config, an STS bus) at each baud rate in turn and print every servo that answers: ID,
model, firmware version and the baud rate it answered at.

The port comes from --port, else from the [bus] table of --config. With --sim the
simulated chain described by --config is scanned instead (no hardware needed). A config
with several [[buses]] is scanned bus by bus, each on its own port (or simulated chain),
or only the bus --bus NAME names (then --port may give that bus's adapter).
"""

_EPILOG = """\
examples:
  hermite scan --port /dev/ttyUSB0                       # 1 Mbps and 57600 (factory default)
  hermite scan --port /dev/ttyUSB0 --baud 57600 1000000 2000000 4000000
  hermite scan --port /dev/ttyUSB0 --baud all            # every X-series rate
  hermite scan --sim --config configs/arm6.toml
  hermite scan --port /dev/ttyACM0 --config configs/so101.toml   # Feetech STS3215
  hermite scan --sim --config configs/aloha.toml         # four buses, one table each
  hermite scan --config configs/aloha.toml --bus left_leader --port /dev/ttyUSB0

exit status: 0 servos found (on every bus scanned), 1 none answered (on some bus), 2 bad
input or a port cannot be opened.
"""

_DEFAULT_BAUDS = (1_000_000, 57_600)


_HELP = "find servos on a bus: ID, model, firmware, baud rate"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``scan`` subcommand to *subparsers*."""
    from trajectory.config_model import FAMILIES

    parser = add_subcommand(subparsers, "scan", _HELP, _DESCRIPTION, _EPILOG, run)
    add_port_argument(parser, help="serial device, e.g. /dev/ttyUSB0")
    parser.add_argument(
        "--baud",
        "-b",
        nargs="+",
        metavar="B",
        help="baud rates to try (bit/s), or 'all' (default: 1000000 57600, or the config's)",
    )
    parser.add_argument(
        "--protocol", type=int, default=2, choices=(2,), help="Dynamixel protocol (2 only)"
    )
    parser.add_argument(
        "--family",
        choices=FAMILIES,
        default=None,
        help="servo family (default: the config's, else dynamixel)",
    )
    add_config_argument(parser, required=False)
    parser.add_argument(
        "--sim", action="store_true", help="scan the simulated chain of --config instead"
    )
    parser.add_argument(
        "--bus",
        metavar="NAME",
        default=None,
        help="with a [[buses]] config: scan only this bus (default: every bus, in turn)",
    )
    parser.add_argument(
        "--latency-ms",
        type=float,
        default=None,
        metavar="MS",
        help="adapter latency allowance (default: the adapter's latency_timer, else 1 ms)",
    )


def _bauds(args: argparse.Namespace, config: Any, family: str) -> list[int]:
    from drivers.family import driver_family
    from trajectory.errors import InvalidInput

    rates_table = driver_family(family).load("baud_rates")

    if not args.baud:
        if config is not None:
            rates = [int(config.bus.baudrate)]
            rates += [b for b in _DEFAULT_BAUDS if b not in rates]
            return rates
        return list(_DEFAULT_BAUDS)
    if [b.lower() for b in args.baud] == ["all"]:
        return sorted(rates_table.values())
    out = []
    for text in args.baud:
        try:
            rate = int(text)
        except ValueError:
            raise InvalidInput(f"--baud: {text!r} is not a baud rate (bit/s) or 'all'") from None
        if rate <= 0:
            raise InvalidInput(f"--baud: {rate} must be positive")
        out.append(rate)
    return out


def run(args: argparse.Namespace) -> int:
    """Print the table of servos found on each bus; 0 when servos answered on every bus
    scanned, else 1."""
    config = None
    if args.config:
        from hermite._common import load_robot_config

        config = load_robot_config(args.config)
    targets = _targets(args, config)
    codes = [_scan_one(args, *target) for target in targets]
    return max(codes)


def _targets(args: argparse.Namespace, config: Any) -> list[tuple[str, str, Any, list[int]]]:
    """What to scan: (label, family, port, baud rates) per bus, in ``[[buses]]`` order.

    A ``[[buses]]`` config is scanned bus by bus (each on its own port, or its simulated
    chain with ``--sim``), or only the bus ``--bus`` names.
    """
    from trajectory.errors import InvalidInput

    if args.sim and config is None:
        raise InvalidInput("--sim needs --config CONFIG (the chain to simulate)")
    if args.sim and args.port:
        raise InvalidInput("give either --port or --sim, not both")
    if args.bus is not None and (config is None or not config.buses):
        raise InvalidInput(
            "--bus needs a --config with [[buses]] tables (a robot on several buses)"
        )
    if config is None or not config.buses:
        return [_target(args, config, None)]
    names = config.bus_names if args.bus is None else (args.bus,)
    if args.bus is not None and args.bus not in config.bus_names:
        raise InvalidInput(
            f"--bus {args.bus!r}: {args.config} has no such bus; its buses: "
            f"{', '.join(config.bus_names)}"
        )
    if args.port and len(names) > 1:
        raise InvalidInput(
            f"--port names one adapter, but {args.config} has {len(names)} buses "
            f"({', '.join(names)}): add --bus NAME to scan that bus on {args.port}, or drop "
            "--port to scan every bus on its own port"
        )
    return [_target(args, config.for_bus(name), name) for name in names]


def _target(
    args: argparse.Namespace, config: Any, bus_name: str | None
) -> tuple[str, str, Any, list[int]]:
    """(label, family, port, baud rates) of one bus: ``config`` is that bus's robot."""
    from trajectory.errors import InvalidInput

    family = args.family or (config.bus.family if config is not None else "dynamixel")
    bauds = _bauds(args, config, family)
    of_bus = "" if bus_name is None else f" (bus {bus_name})"
    if args.sim:
        from sim.arm import SimulatedArm

        return f"simulated chain of {args.config}{of_bus}", family, SimulatedArm(config).port, bauds
    port = args.port or (config.bus.port if config is not None else None)
    if not port:
        where = (
            "a [bus] port" if bus_name is None else f"a port in its [[buses]] table {bus_name!r}"
        )
        raise InvalidInput(
            f"no port: pass --port /dev/ttyUSB0 (or --config with {where}, or --sim)"
        )
    return f"{port}{of_bus}", family, port, bauds


def _scan_one(
    args: argparse.Namespace, label: str, family: str, port: Any, bauds: list[int]
) -> int:
    """Scan one bus and print its table; 0 when a servo answered, else 1."""
    from drivers.family import scan

    skipped: dict[int, str] = {}
    found = scan(
        family,
        port,
        bauds,
        latency_ms=args.latency_ms,
        on_skip=lambda b, why: skipped.setdefault(b, why),
    )
    tried = ", ".join(str(b) for b in bauds if b not in skipped)
    for rate, reason in skipped.items():  # a rate the adapter cannot do does not end the scan
        print(f"{rate} baud skipped: {reason}")
    if not found:
        print(f"no servo answered on {label} at {tried} baud")
        print("check power, cabling, the protocol (2.0) and try --baud all")
        return 1
    print(f"{len(found)} servo(s) on {label} (tried {tried} baud):")
    print(f"{'ID':>4}  {'model':<18}{'number':>7}{'firmware':>10}{'baud':>10}")
    for info in found:
        fw = "-" if info.firmware is None else str(info.firmware)
        print(f"{info.id:>4}  {info.model:<18}{info.model_number:>7}{fw:>10}{info.baudrate:>10}")
    return 0
