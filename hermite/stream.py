"""``hermite stream``: play a trajectory file on the servos (or on the simulated chain)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hermite._common import (
    add_config_argument,
    add_faults_arguments,
    add_port_argument,
    add_rate_argument,
    add_subcommand,
    add_trajectory_argument,
    limit_refusal,
    load_config_and_trajectory,
)

if TYPE_CHECKING:
    from drivers import DynamixelBus, Streamer, StreamResult
    from trajectory.config import RobotConfig
    from trajectory.hermite import CubicHermite

__all__ = ["register", "run"]

_DESCRIPTION = """\
Stream the trajectory in TRAJ.json (as 'hermite plan' writes it) to the servos of CONFIG
at a fixed rate: each cycle the goal one period ahead is clamped to the position limits and
to the step the velocity limit allows, sync-written, and the state is read back. The
trajectory is checked against CONFIG's limits first and refused if it violates them; its
first point must match the measured position (or pass --approach to move there first).

Where it goes: --port P (a USB adapter, or the pty of 'hermite sim serve'), else the
config's [bus] port, else the simulated chain of CONFIG in real time (also with --sim;
the simulated arm starts at the trajectory's first point). A robot on several [[buses]]
(ALOHA) is driven on all of them at once, one timeline and one controlled stop for all:
each bus on the port of its [[buses]] table (every bus needs one; --port, which names one
adapter, is refused), or, with no ports or --sim, on one simulated chain per bus.

A run aborts with a controlled stop (decelerate within the acceleration limits, then hold)
on: tracking error above the path tolerance, reads failing for longer than the failure
window, a servo hardware error (its torque goes off), a log that cannot be written, Ctrl-C,
SIGTERM, SIGHUP or SIGQUIT (systemd, docker stop, timeout, a closed terminal or SSH
session). After the stop the servos get the documented torque state (off, or on and
holding with --hold), their Bus Watchdog is restored, the summary is printed and the log's
last row names the reason. The same signal again during the stop makes the servos hold
where they are (torque stays on: never off on a moving joint) and ends at once. A signal
while the bus opens or closes is acted on once that is done. After missed deadlines the
command starts again from rest within the acceleration limits. Tolerances per joint come
from the config (path_tolerance, goal_tolerance) or the options below.
"""

_EPILOG = """\
examples:
  hermite plan configs/moves/wave.csv --config configs/arm6.toml -o wave.json
  hermite stream wave.json --config configs/arm6.toml                 # simulated, real time
  hermite stream wave.json -c configs/arm6.toml --port /dev/ttyUSB0 --rate 200 --log run.csv
  hermite stream wave.json -c configs/arm6.toml --sim --faults drop=0.02 --log run.csv

exit status: 0 completed within tolerances, on time; 1 aborted with a controlled stop (the
reason is printed: a fault, a signal, log_failed...), completed but late (more than 1% of
its cycles in missed deadlines: LATE is printed), or the trajectory exceeds the config's limits
(the report is printed, nothing is streamed); 2 bad input (file, config, start too far,
port cannot be opened; nothing moved); 128+N only when signal N came again before the
controlled stop was over (the servos hold where they were, torque on), 130 when the
process was interrupted outright (a third signal).
"""


_HELP = "play a trajectory on the servos or the simulated chain"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``stream`` subcommand to *subparsers*."""
    parser = add_subcommand(
        subparsers, "stream", _HELP, _DESCRIPTION, _EPILOG, run, arguments=_ARGUMENTS
    )
    add_trajectory_argument(parser)
    add_config_argument(parser)
    where = parser.add_mutually_exclusive_group()
    add_port_argument(where, help="serial device or pty")
    where.add_argument("--sim", action="store_true", help="stream to the simulated chain of CONFIG")
    add_rate_argument(parser)
    parser.add_argument("--log", type=Path, metavar="RUN.csv", help="per-cycle CSV log")
    parser.add_argument(
        "--plot",
        type=Path,
        metavar="PNG",
        help="plot reference vs measured and the tracking error (needs matplotlib)",
    )
    parser.add_argument("--baud", type=int, metavar="B", help="override the config's baud rate")
    parser.add_argument(
        "--lookahead",
        type=float,
        default=0.0,
        metavar="S",
        help="sample this much further ahead to cancel the servos' lag, e.g. 0.03 "
        "(default %(default)g: one period, as ROS)",
    )
    _add_run_options(parser)


#: The options of the run itself, in --help order: ``(option, metavar, default, help)``;
#: a metavar of None makes a switch (``store_true``), else the value is a float.
_RUN_OPTIONS: tuple[tuple[str, str | None, float | None, str], ...] = (
    ("--approach", None, None, "if the arm is not at the first point, plan a move there first"),
    ("--start-tolerance", "RAD", 0.05, "largest start mismatch (default %(default)g)"),
    (
        "--path-tolerance",
        "RAD",
        None,
        "path tolerance for joints without one in the config (default: off)",
    ),
    (
        "--goal-tolerance",
        "RAD",
        0.05,
        "goal tolerance for joints without one in the config (default %(default)g)",
    ),
    ("--goal-time", "S", 1.0, "goal-time tolerance (default %(default)g)"),
    (
        "--failure-window",
        "S",
        0.05,
        "reads failing this long trigger a controlled stop (default %(default)g)",
    ),
    ("--watchdog", "S", 0.1, "servo Bus Watchdog period (default %(default)g); 0 leaves it off"),
    ("--keep-return-delay", None, None, "do not set the servos' Return Delay Time to 0"),
    ("--hold", None, None, "keep torque on at the end (default: torque off)"),
    ("--latency-ms", "MS", None, "adapter latency allowance (ms)"),
)
#: The simulator's options after ``--faults``, as :data:`_RUN_OPTIONS`.
_SIM_OPTIONS: tuple[tuple[str, str | None, float | None, str], ...] = (
    (
        "--virtual",
        None,
        None,
        "simulator only: run on its virtual clock as fast as possible (no real time)",
    ),
    ("--no-progress", None, None, "no progress bar even on a terminal"),
)


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    """The options of the run itself: start, tolerances, bus settings, simulator."""
    _add_options(parser, _RUN_OPTIONS)
    add_faults_arguments(parser, help="simulator only: inject faults, e.g. drop=0.02", seed=False)
    _add_options(parser, _SIM_OPTIONS)


def _add_options(
    parser: argparse.ArgumentParser, rows: tuple[tuple[str, str | None, float | None, str], ...]
) -> None:
    for option, metavar, default, text in rows:
        if metavar is None:
            parser.add_argument(option, action="store_true", help=text)
        else:
            parser.add_argument(option, type=float, default=default, metavar=metavar, help=text)


#: Library parameter names (``InvalidInput.argument``) whose option has another ``dest``;
#: the others (``rate``, ``lookahead``, ``start_tolerance``...) are named like their option.
_ARGUMENTS = {"goal_time_tolerance": "goal_time", "baudrate": "baud"}


def run(args: argparse.Namespace) -> int:
    """Stream; 0 completed, 1 aborted, 128+N forced by signal N (see the epilog)."""
    from drivers._signals import SignalRequests
    from drivers.streamer import STOP_SIGNALS
    from hermite._common import resolve_rate

    config, traj = load_config_and_trajectory(args.config, args.trajectory)
    resolve_rate(args, config)  # every use below sees args.rate, the rate it runs at
    refusal = limit_refusal(
        traj, config, source=args.trajectory, config_path=args.config, verb="streamed"
    )
    if refusal:  # before the bus is opened: nothing is configured, nothing moves
        print(refusal)
        return 1
    _check_outputs(args)  # before anything moves: a bad --log/--plot fails a finished run
    bus, streamer, where = _build(args, config, traj)  # every number checked, no I/O yet
    print(
        f"streaming {args.trajectory} ({traj.duration:.2f} s, {traj.n_joints} joints) to "
        f"{where} at {args.rate:g} Hz"
    )
    outside = _Deferred()  # signals while the bus opens or closes wait until it is done
    with SignalRequests(STOP_SIGNALS, outside.on_signal):
        result = _stream(bus, streamer, traj, outside)
    for problem in bus.close_errors:
        print(f"hermite stream: warning: while making the servos safe: {problem}", file=sys.stderr)
    if result is None:
        print(f"ABORTED: interrupted ({outside.name()}) before the first cycle; nothing moved")
        return 1
    return _report(args, result)


class _Deferred:
    """Stop signals outside the run: noted (the bus opens or closes undisturbed), acted on
    after; a third one escalates (:class:`KeyboardInterrupt`)."""

    def __init__(self) -> None:
        self.signals: list[int] = []

    def on_signal(self, signum: int) -> bool:
        self.signals.append(int(signum))
        return len(self.signals) >= 3

    def name(self) -> str:
        import signal

        return signal.Signals(self.signals[0]).name if self.signals else ""


def _stream(
    bus: DynamixelBus, streamer: Streamer, traj: CubicHermite, outside: _Deferred
) -> StreamResult | None:
    """Open the bus, play ``traj`` (None when a signal came while the bus opened), close."""
    from drivers import StartMismatch

    with bus:
        read_method = bus.read_method
        print(f"read method: {read_method}", flush=True)  # known once connected
        if outside.signals:
            return None
        try:
            result = streamer.run(traj)
        except StartMismatch as exc:  # say the option, not the Streamer's argument
            raise StartMismatch(
                exc.joint,
                exc.deviation,
                exc.tolerance,
                remedy="move the arm there first or pass --approach (plans a move to it)",
            ) from None
        except KeyboardInterrupt:  # forced out mid-run: the servos were told to hold
            bus.on_close = "hold"
            raise
        if result.forced:  # a repeated signal: never torque off on a joint that may move
            bus.on_close = "hold"
        if bus.read_method != read_method:  # fast sync read fell back during the run
            print(f"read method: fell back to {bus.read_method}")
    return result


def _report(args: argparse.Namespace, result: StreamResult) -> int:
    """Print the summary, the log and the plot; the exit status."""
    print(result.summary())
    if args.log:
        print(f"log: {args.log} ({result.cycles} rows)")
    if args.plot and result.trace is not None:
        from drivers.run_log import plot_run
        from trajectory.plot import save_figure

        fig = plot_run(result.trace, tolerance=result.path_tolerance, title=str(args.trajectory))
        print(f"plot: {save_figure(fig, args.plot)}")
    if result.succeeded:
        return 0
    if result.ok:  # completed, but late
        print(f"LATE: {result.verdict()}")
        return 1
    print(f"ABORTED: {result.verdict()}")
    if result.forced and result.signal is not None:
        print("torque left ON: the servos hold where they were when the signal came again")
        return 128 + result.signal
    return 1


def _build(
    args: argparse.Namespace, config: RobotConfig, traj: CubicHermite
) -> tuple[DynamixelBus, Streamer, str]:
    """The bus (not opened yet), the streamer and where it streams to, from the options.

    Every number is checked here by the object that uses it (the bus: ``--baud``,
    ``--latency-ms``; the streamer; :func:`drivers.tolerances_from_config`), before anything
    is opened or moved; their :class:`~trajectory.errors.InvalidInput` names the option.
    """
    from drivers import Streamer, tolerances_from_config
    from drivers.clock import MonotonicClock, PacedClock
    from drivers.family import make_bus
    from trajectory.errors import InvalidInput

    ports = _ports(args, config)
    if (args.faults or args.virtual) and ports is not None:
        raise InvalidInput("--faults and --virtual apply to the simulated chain only (drop --port)")
    bus_kwargs: dict[str, Any] = {
        "return_delay_zero": not args.keep_return_delay,
        "watchdog": None if args.watchdog == 0 else args.watchdog,
        "on_close": "hold" if args.hold else "torque_off",
        "latency_ms": args.latency_ms,
    }
    if ports is None:
        from sim.arm import SimulatedArm

        # the simulated arm starts at the trajectory's first point (a real one is wherever
        # it is: there --approach plans the way to the start)
        arm = SimulatedArm(
            config, faults=args.faults or None, initial_positions=traj.position(traj.start_time)
        )
        bus: Any = arm.bus(**bus_kwargs)  # a MultiBus of one bus per chain for [[buses]]
        stream_clock: Any = arm.clock if args.virtual else PacedClock(arm.clock)
        pace = "virtual time" if args.virtual else "real time"
        chains = f" ({len(config.buses)} buses)" if config.buses else ""
        where = f"the simulated chain{'s' if chains else ''} of {args.config}{chains} ({pace})"
    else:
        from drivers.multibus import MultiBus

        stream_clock = MonotonicClock()
        if args.baud is not None:
            bus_kwargs["baudrate"] = args.baud
        each = {
            name: make_bus(sub, port=ports[name], clock=stream_clock, **bus_kwargs)
            for name, sub in _bus_configs(config)
        }
        bus = each[""] if "" in each else MultiBus(each, config.limits)
        where = ", ".join(str(p) if n == "" else f"{n}={p}" for n, p in ports.items())
    tolerances = tolerances_from_config(
        config, path_tolerance=args.path_tolerance, goal_tolerance=args.goal_tolerance
    )
    streamer = Streamer(
        bus,
        stream_clock,
        rate=args.rate,
        path_tolerance=tolerances.get("path_tolerance"),  # absent: off
        goal_tolerance=tolerances["goal_tolerance"],  # --goal-tolerance always sets it
        goal_time_tolerance=args.goal_time,
        start_tolerance=args.start_tolerance,
        approach=args.approach,
        failure_window=args.failure_window,
        lookahead=args.lookahead,
        log=args.log,
        record=args.plot is not None,  # the plot is drawn from the run's trace
        progress=False if args.no_progress else None,
    )
    _check_wire_time(args, config)
    return bus, streamer, where


def _bus_configs(config: RobotConfig) -> list[tuple[str, RobotConfig]]:
    """(bus name, that bus's robot) per bus: ``("", config)`` for a single-bus robot."""
    if not config.buses:
        return [("", config)]
    return [(name, config.for_bus(name)) for name in config.bus_names]


def _ports(args: argparse.Namespace, config: RobotConfig) -> dict[str, str] | None:
    """Each bus's port by bus name (``""`` for a single bus), or None for the simulator.

    ``--port`` names one adapter: a robot on several buses takes its ports from its
    ``[[buses]]`` tables (all of them, or none for the simulated chains).
    """
    from trajectory.errors import InvalidInput

    if args.sim:
        return None
    if not config.buses:
        port = args.port or config.bus.port
        return None if port is None else {"": port}
    names = config.bus_names
    if args.port:
        raise InvalidInput(
            f"--port names one adapter, but {args.config} has {len(names)} buses "
            f"({', '.join(names)}): set each bus's port in its [[buses]] table (port = ...), "
            "or pass --sim for the simulated chains"
        )
    given = {name: bus.port for name, bus in config.buses if bus.port is not None}
    if not given:
        return None  # no adapter named anywhere: the simulated chains
    missing = [name for name in names if name not in given]
    if missing:
        raise InvalidInput(
            f"{args.config}: buses {', '.join(missing)} have no port while "
            f"{', '.join(given)} do: set a port in every [[buses]] table, or none (simulated)"
        )
    return {name: str(given[name]) for name in names}


def _check_wire_time(args: argparse.Namespace, config: RobotConfig) -> None:
    """Raise InvalidInput when one cycle needs more wire time than the period at this rate.

    The buses of a ``[[buses]]`` robot work in parallel: the slowest one counts. ``--baud``
    is checked as a bus checks it (the simulated chain runs at the config's rate).
    """
    from drivers._bus_common import check_port_settings
    from drivers.family import wire_cycle_time
    from trajectory.errors import InvalidInput

    given, _ = check_port_settings(args.baud)
    delay = 0.0 if not args.keep_return_delay else 500e-6
    for name, sub in _bus_configs(config):
        baud = given if given is not None else sub.bus.baudrate
        wire = wire_cycle_time(sub, baud, return_delay=delay)
        if args.rate * wire > 1.0:
            on = "" if name == "" else f" on bus {name}"
            raise InvalidInput(
                f"more than the bus allows: one cycle needs {wire * 1e3:.2f} ms on the wire "
                f"for {sub.n_joints} servos{on} at {baud} baud (at most {1.0 / wire:.0f} Hz "
                "before any host latency)",
                argument="rate",
            )


def _check_outputs(args: argparse.Namespace) -> None:
    """Raise the error writing ``--log`` or ``--plot`` would meet at the end of the run.

    Their directories must exist and be writable, and the ``--plot`` suffix must be an
    image format matplotlib writes (:func:`trajectory.plot.check_image_path`, as
    :func:`trajectory.plot.save_figure` applies it).

    Raises
    ------
    OSError
        A missing, non-directory or unwritable directory, or the path is a directory.
    InvalidInput
        An image suffix matplotlib cannot write; a ``--log`` that would overwrite the
        trajectory, the config or any file that is not a run log (waypoints, say).
    PlotUnavailable
        ``--plot`` without matplotlib installed.
    """
    from trajectory._atomic import check_writable

    if args.log is not None:
        check_writable(args.log)
        _check_log_target(args)
    if args.plot is None:
        return
    check_writable(args.plot)
    from trajectory.plot import check_image_path

    check_image_path(args.plot)


def _check_log_target(args: argparse.Namespace) -> None:
    """Refuse a ``--log`` that names an input or an existing file that is not a run log."""
    from drivers.run_log import is_run_log
    from trajectory.errors import InvalidInput

    log = Path(args.log)
    if not log.exists():
        return
    for what, path in (("trajectory", args.trajectory), ("config", args.config)):
        if path is not None and Path(path).exists() and log.samefile(path):
            raise InvalidInput(
                f"that is the {what} file: the run log would overwrite it; name another file",
                argument="log",
            )
    if log.stat().st_size > 0 and not is_run_log(log):
        raise InvalidInput(
            "that file exists and is not a run log (waypoints, a trajectory, a config?): "
            "the run log would overwrite it; name another file or remove it first",
            argument="log",
        )
