"""What every subcommand shares: its parser, the shared options, the error line.

Rules:

- A subcommand's parser comes from :func:`add_subcommand` (the help formatter, ``func=run``,
  ``--traceback``, and the map from the library's argument names to its options).
- An option that more than one subcommand has (the robot config, a trajectory file, an
  output path, ``--traceback``) is declared here once, by an ``add_*`` function.
- The command line does not re-check numbers the library checks: the library raises
  :class:`~trajectory.errors.InvalidInput` with ``argument`` naming its parameter, and
  :func:`error_line` names the option that gave it (``--baud 12345: ...``).
- Cheap to import: no numpy, drivers or sim at module level.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from trajectory.errors import HermiteError, InvalidInput

if TYPE_CHECKING:
    from trajectory.config import RobotConfig
    from trajectory.hermite import CubicHermite

__all__ = [
    "HelpFormatter",
    "add_config_argument",
    "add_faults_arguments",
    "add_output_argument",
    "add_port_argument",
    "add_rate_argument",
    "add_subcommand",
    "add_traceback_argument",
    "add_trajectory_argument",
    "count",
    "error_line",
    "interruptible",
    "is_reported_error",
    "limit_refusal",
    "load_config_and_trajectory",
    "load_robot_config",
    "option_for",
    "resolve_rate",
    "stream_rate",
]


Subparsers = argparse._SubParsersAction  # the type ``add_subparsers`` returns


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help formatter for all subcommands: keeps the line breaks of descriptions/epilogs."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32)


def add_subcommand(
    subparsers: Subparsers[argparse.ArgumentParser],
    name: str,
    help: str,
    description: str,
    epilog: str | None = None,
    run: Callable[[argparse.Namespace], int] | None = None,
    *,
    arguments: Mapping[str, str] | None = None,
) -> argparse.ArgumentParser:
    """Add the parser of subcommand *name*, with the options every subcommand has.

    Parameters
    ----------
    subparsers : argparse subparsers action
        Where to add it (``parser.add_subparsers()``).
    name, help, description, epilog : str
        As for ``add_parser``; the help formatter keeps their line breaks.
    run : callable, optional
        ``run(args) -> int``, the exit status; omitted for a parser of sub-actions.
    arguments : mapping of str to str, optional
        Library parameter name -> this parser's ``dest``, where they differ (e.g.
        ``{"baudrate": "baud"}``): an :class:`~trajectory.errors.InvalidInput` naming the
        parameter is reported under the option. A parameter named like a ``dest`` needs no
        entry.

    Returns
    -------
    argparse.ArgumentParser
        The new parser, for its own options.
    """
    parser = subparsers.add_parser(
        name, help=help, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    add_traceback_argument(parser, default=argparse.SUPPRESS)
    parser.set_defaults(_parser=parser, _arguments=dict(arguments or {}))
    if run is not None:
        parser.set_defaults(func=run)
    return parser


def add_traceback_argument(parser: argparse.ArgumentParser, *, default: Any = False) -> None:
    """The shared ``--traceback`` flag (before or after the subcommand's name).

    The top-level parser defaults it to ``False``; a subcommand's parser passes
    ``argparse.SUPPRESS`` so that it sets the flag only when given there.
    """
    parser.add_argument(
        "--traceback",
        action="store_true",
        default=default,
        help="on error, show the full Python traceback (for bug reports)",
    )


def add_config_argument(
    parser: argparse.ArgumentParser, *, required: bool = True, default: str | None = None
) -> None:
    """Add the shared ``--config CONFIG`` option (a robot config TOML) to *parser*.

    With a *default*, the option is optional whatever *required* says.
    """
    example = f"default {default}" if default is not None else "e.g. configs/arm6.toml"
    parser.add_argument(
        "-c",
        "--config",
        metavar="CONFIG",
        required=required and default is None,
        default=default,
        help=f"robot config (TOML): bus, joints, servo IDs and limits, {example}",
    )


def add_trajectory_argument(parser: argparse.ArgumentParser) -> None:
    """Add the positional ``TRAJ.json`` (a trajectory file, as ``hermite plan`` writes it)."""
    parser.add_argument("trajectory", type=Path, metavar="TRAJ.json", help="trajectory file")


def add_output_argument(
    parser: argparse.ArgumentParser, *, metavar: str, help: str, default: Path | None = None
) -> None:
    """Add the shared ``-o/--output PATH`` option (a file or folder the command writes)."""
    parser.add_argument("-o", "--output", type=Path, default=default, metavar=metavar, help=help)


def add_port_argument(container: Any, *, help: str) -> None:
    """Add the shared ``-p/--port PORT`` option (a serial device) to a parser or group."""
    container.add_argument("--port", "-p", metavar="PORT", help=help)


def add_rate_argument(parser: argparse.ArgumentParser) -> None:
    """Add the shared ``--rate HZ`` option (default: the config's rate, see :func:`stream_rate`)."""
    from trajectory.config_model import DEFAULT_RATE

    parser.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help=f"cycle rate (default: the config's [robot] rate, else {DEFAULT_RATE:g})",
    )


def stream_rate(option: float | None, config: RobotConfig) -> float:
    """The rate to stream at, Hz: ``--rate``, else the config's ``[robot] rate``, else
    :data:`trajectory.config_model.DEFAULT_RATE`."""
    return config.stream_rate(option)


def resolve_rate(args: argparse.Namespace, config: RobotConfig) -> float:
    """Set ``args.rate`` to the rate the command runs at (:func:`stream_rate`) and return it.

    When it is the config's ``[robot] rate``, an error about the ``rate`` argument names
    that key and file (``[robot] rate = 2000 in arm.toml: ...``), not a ``--rate`` the user
    did not give (:func:`option_for`).
    """
    if args.rate is None and config.rate is not None:
        where = f" in {args.config}" if getattr(args, "config", None) else ""
        args._from_config = {"rate": f"[robot] rate = {config.rate:g}{where}"}
    args.rate = stream_rate(args.rate, config)
    return float(args.rate)


#: What ``--faults`` says of the ``BUS:`` prefix (``sim.Faults`` grammar), on every command.
FAULTS_BUS_HELP = "; with [[buses]], BUS:ITEM for one bus only, e.g. left:silent=3@1-2"


def add_faults_arguments(
    parser: argparse.ArgumentParser,
    *,
    help: str = "inject faults, e.g. drop=0.02,overload=2@1.5",
    default: str | None = None,
    seed: bool = True,
) -> None:
    """Add the shared ``--faults SPEC`` option (``sim.Faults`` grammar, its ``BUS:`` prefix
    told in the help) and ``--seed N``."""
    parser.add_argument("--faults", default=default, metavar="SPEC", help=help + FAULTS_BUS_HELP)
    if seed:
        parser.add_argument(
            "--seed", type=int, default=0, help="seed of the fault random streams (default 0)"
        )


def load_robot_config(config: str | os.PathLike[str]) -> RobotConfig:
    """The robot config TOML ``config``, its servo models checked against their families.

    Every command that reads a config reads it here (or through
    :func:`hermite._robot_args.load_robot_args`), so ``check`` and ``plan`` refuse a model
    that ``stream`` would refuse.

    Raises
    ------
    InvalidInput
        A malformed file or an unknown servo model (naming the joint and the known models).
    """
    from drivers.family import check_models
    from trajectory.config import load_config

    robot = load_config(config)
    check_models(robot)
    return robot


def load_config_and_trajectory(
    config: str | os.PathLike[str], trajectory: str | os.PathLike[str]
) -> tuple[RobotConfig, CubicHermite]:
    """Read the robot config and a trajectory file, the trajectory's joints in config order.

    The inputs of ``hermite check``, ``plot``, ``stream`` and ``replay``.

    Parameters
    ----------
    config : path
        Robot config TOML (``--config``).
    trajectory : path
        Trajectory JSON (ROS JointTrajectory shape).

    Returns
    -------
    (RobotConfig, CubicHermite)

    Raises
    ------
    InvalidInput
        A malformed file, or joints that do not match (the message names both files).
    OSError
        A file that cannot be read.
    """
    from trajectory.trajectory_json import read_trajectory, reorder_joints

    robot = load_robot_config(config)
    traj = reorder_joints(
        read_trajectory(trajectory), robot.joint_names, what=str(trajectory), against=str(config)
    )
    return robot, traj


def is_reported_error(exc: BaseException) -> bool:
    """Whether *exc* is an expected failure that ``hermite`` reports on one line.

    Those are the project's own errors (:class:`~trajectory.errors.HermiteError`: trajectory,
    drivers and sim), ``OSError`` (a file or port) and ``ValueError`` (bad input a standard
    parser refused). Anything else is a bug and keeps its traceback.
    """
    return isinstance(exc, (HermiteError, OSError, ValueError))


def option_for(args: argparse.Namespace, argument: str) -> str | None:
    """The option of this command that gave the library parameter *argument*, with its value.

    Returns
    -------
    str or None
        ``"--baud 12345"`` (the longest option string and the parsed value); the config key
        when the command filled the value from the config (:func:`resolve_rate`); ``None``
        when no option of the command gives that parameter or it was not given.
    """
    parser: argparse.ArgumentParser | None = getattr(args, "_parser", None)
    if parser is None:
        return None
    dest = getattr(args, "_arguments", {}).get(argument, argument)
    from_config = getattr(args, "_from_config", {}).get(dest)
    if from_config is not None:  # filled from the config, not given on the command line
        return str(from_config)
    for action in parser._actions:
        if action.dest == dest and action.option_strings:
            value = getattr(args, dest, None)
            if value is None:
                return None
            name = max(action.option_strings, key=len)
            return f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}"
    return None


def error_line(exc: BaseException, args: argparse.Namespace | None = None) -> str:
    """The error on one line, prefixed with the option at fault when the library names one.

    A plain ``OSError`` reads ``path: what went wrong``.
    """
    if isinstance(exc, OSError) and exc.strerror and type(exc).__str__ is OSError.__str__:
        # "[Errno 2] No such file or directory: 'x.csv'" -> "x.csv: no such file or directory"
        reason = exc.strerror[:1].lower() + exc.strerror[1:]
        names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
        return f"{' -> '.join(names)}: {reason}" if names else reason
    text = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    text = text or type(exc).__name__
    if isinstance(exc, InvalidInput) and exc.argument and args is not None:
        option = option_for(args, exc.argument)
        if option is not None:
            return f"{option}: {text}"
    return text


def count(n: int, noun: str) -> str:
    """``n`` and ``noun``, plural unless ``n`` is 1: ``count(1, "segment")`` is ``'1 segment'``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def limit_refusal(
    traj: CubicHermite,
    config: RobotConfig,
    *,
    source: str | os.PathLike[str],
    config_path: str | os.PathLike[str],
    verb: str,
) -> str:
    """The report and a one-line verdict when ``traj`` exceeds the config's limits, else ``""``.

    The streamer would refuse it with the same exact check; saying so before anything runs
    keeps the report readable (a table on stdout, not one long error line) and lets the
    command exit 1 like ``hermite check``.

    Parameters
    ----------
    traj : CubicHermite
        The trajectory, joints in config order.
    config : RobotConfig
        The robot config whose limits apply.
    source, config_path : path-like
        The trajectory file and the config file, as the user named them.
    verb : str
        What did not happen, e.g. ``"streamed"``: ``REFUSED: nothing streamed; ...``.

    Returns
    -------
    str
        ``""`` when within the limits, else the table and the ``REFUSED:`` line.
    """
    from trajectory import check

    report = check(traj, config.limits)
    if report.ok:
        return ""
    return (
        f"{report.table()}\n"
        f"REFUSED: nothing {verb}; {source} exceeds the limits of {config_path} (the "
        f"report above); plan it within them with 'hermite plan WAYPOINTS -c {config_path}'"
    )


@contextlib.contextmanager
def interruptible() -> Iterator[None]:
    """A Ctrl-C during a solve stays a Ctrl-C (:class:`KeyboardInterrupt`, exit 130).

    casadi catches the ``KeyboardInterrupt`` inside IPOPT and reports a failed solve
    (``NonIpopt_Exception_Thrown``), which :func:`trajectory.retime` raises as
    :class:`~trajectory.errors.Infeasible` ("did not converge ... try fewer gridpoints").
    The SIGINT handler here notes the signal (and raises as the default one does), so such
    a failure is known for what it is.
    """
    from drivers._signals import SignalRequests
    from trajectory.errors import Infeasible

    seen: list[int] = []

    def note(signum: int) -> bool:
        seen.append(signum)
        return True  # raise KeyboardInterrupt, as the default handler does

    try:
        with SignalRequests((signal.SIGINT,), note):
            yield
    except Infeasible:
        if seen:
            raise KeyboardInterrupt from None
        raise
