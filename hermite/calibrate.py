"""``hermite calibrate``: move each joint by hand through its range; write the calibrated config."""

from __future__ import annotations

import argparse
import os
import select
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hermite import add_config_argument
from hermite._common import add_port_argument, add_subcommand

if TYPE_CHECKING:
    from drivers.calibration import RangeTracker
    from trajectory.config import RobotConfig

__all__ = ["register", "run"]

_DESCRIPTION = """\
Calibrate a robot: the servos' torque goes off, you move every joint by hand from one end of
its range to the other while a live table shows the positions, then press Enter (or wait
for --duration). A new config is written (atomically, never over --config) with each
joint's offset (its zero at the middle of the range, as in LeRobot's calibration) and its
position limits; everything else in it is kept (direction, velocity/acceleration limits,
shadow servos, operating modes, current and torque limits, tolerances, the buses, the rate).

A robot on several buses ([[buses]], e.g. ALOHA's four arms) is calibrated one bus at a
time: --bus NAME with that bus's --port; the other buses' joints are written unchanged.

Feetech STS servos also get a homing offset (at most ±2047 steps, saved in EEPROM through
the Lock register), chosen so that no range crosses the encoder's 0/4095 wrap. Without a
homing offset (Dynamixel) a range across the wrap is refused: turn the horn and retry.
"""

_HELP = "move the joints by hand; write a config with offsets and limits"

_EPILOG = """\
examples:
  hermite calibrate -c configs/so101.toml --port /dev/ttyACM0 -o my_so101.toml
  hermite calibrate -c configs/so101.toml --port /dev/pts/5 -o cal.toml --duration 20
  hermite calibrate -c configs/aloha.toml --bus left_leader --port /dev/ttyDXL_leader_left \
      -o aloha_cal.toml

exit status: 0 config written, 2 bad input, a joint not moved, or the bus failed.
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``calibrate`` subcommand to *subparsers*."""
    parser = add_subcommand(subparsers, "calibrate", _HELP, _DESCRIPTION, _EPILOG, run)
    add_config_argument(parser)
    add_port_argument(parser, help="serial device (default: the config's [bus] port)")
    parser.add_argument(
        "--bus",
        metavar="NAME",
        help="of a config with [[buses]]: calibrate this bus's joints (the rest are kept)",
    )
    parser.add_argument("--output", "-o", required=True, metavar="NEW.toml", help="config to write")
    parser.add_argument(
        "--duration", type=float, default=None, metavar="S", help="stop after S s (default: Enter)"
    )
    parser.add_argument(
        "--margin", type=float, default=0.0, metavar="RAD", help="pull the limits in by RAD"
    )
    parser.add_argument(
        "--latency-ms", type=float, default=None, metavar="MS", help="adapter latency allowance"
    )


def _enter_pressed() -> bool:
    if not sys.stdin.isatty():
        return False
    ready, _, _ = select.select([sys.stdin], [], [], 0.0)
    if ready:
        sys.stdin.readline()
        return True
    return False


def _table(tracker: RangeTracker, names: tuple[str, ...]) -> str:
    rows = [f"{'joint':<16}{'now':>8}{'low':>8}{'high':>8}  (steps)"]
    for k, name in enumerate(names):
        rows.append(
            f"{name:<16}{tracker.position[k]:>8.0f}{tracker.low[k]:>8.0f}{tracker.high[k]:>8.0f}"
        )
    return "\n".join(rows)


def _bus_part(config: RobotConfig, name: str | None) -> RobotConfig:
    """The part of ``config`` to calibrate: the joints of bus ``name`` (``--bus``)."""
    from trajectory.errors import InvalidInput, NotFound

    if not config.buses:
        if name is not None:
            raise InvalidInput(
                f"{config.source}: has one bus (no [[buses]] tables); drop --bus", argument="bus"
            )
        return config
    if name is None:
        if len(config.buses) > 1:
            raise InvalidInput(
                f"{config.source}: {len(config.buses)} buses ({', '.join(config.bus_names)}), "
                "one adapter each: calibrate one bus at a time with --bus NAME and that bus's "
                "--port; the whole config is written, with only that bus's joints calibrated"
            )
        name = config.bus_names[0]
    try:
        return config.for_bus(name)
    except NotFound:
        raise InvalidInput(
            f"no bus {name!r} in {config.source} (buses: {', '.join(config.bus_names)})",
            argument="bus",
        ) from None


def run(args: argparse.Namespace) -> int:
    """Sweep, then write the calibrated config; 0 when written."""
    from drivers.calibration import calibrate_bus, calibrated_config
    from drivers.clock import MonotonicClock
    from drivers.family import make_bus
    from hermite._common import load_robot_config
    from trajectory.config import write_config
    from trajectory.errors import InvalidInput

    config = load_robot_config(args.config)
    out = Path(args.output)
    if out.exists() and os.path.samefile(out, args.config):
        raise InvalidInput(f"--output {out} is the input config; write a new file")
    if args.duration is not None and not args.duration > 0:
        raise InvalidInput(f"--duration must be > 0 s, got {args.duration}")
    part = _bus_part(config, args.bus)
    clock = MonotonicClock()
    bus: Any = make_bus(
        part, port=args.port or part.bus.port, clock=clock, latency_ms=args.latency_ms
    )
    bus.open(configure=False)
    try:
        print("torque off: move every joint through its whole range, then press Enter")
        start = clock.now()

        def done(_: RangeTracker) -> bool:
            if args.duration is not None:
                return clock.now() - start >= args.duration
            return _enter_pressed()

        def show(tracker: RangeTracker) -> None:
            if sys.stdout.isatty():
                print("\x1b[H\x1b[J" + _table(tracker, part.joint_names), flush=True)

        tracker, cals = calibrate_bus(
            bus, clock, part.joints, until=done, margin=args.margin, on_sample=show
        )
    finally:
        bus.close()
    write_config(out, calibrated_config(config, cals))
    print(_table(tracker, part.joint_names))
    for c in cals:
        j = c.joint
        extra = f", homing offset {c.homing_offset}" if c.homing_offset is not None else ""
        print(f"{j.name}: [{j.min:.4f}, {j.max:.4f}] rad, offset {j.offset:.4f} rad{extra}")
    print(f"wrote {out}")
    return 0
