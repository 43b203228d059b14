"""``hermite demo``: the whole tool in one command, on the simulated arm, in real time."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hermite._common import (
    add_config_argument,
    add_output_argument,
    add_rate_argument,
    add_subcommand,
    interruptible,
)

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from drivers import StreamResult
    from trajectory.config import RobotConfig
    from trajectory.hermite import CubicHermite
    from trajectory.waypoints import Waypoints

    FloatArray = NDArray[Any]

__all__ = [
    "DEFAULT_CONFIG",
    "DEFAULT_MOVE",
    "find_file",
    "largest_acceleration_step",
    "register",
    "run",
]

DEFAULT_CONFIG = "configs/arm6.toml"
DEFAULT_MOVE = "configs/moves/wave.csv"
#: Per family, how far ahead of the period the streamer samples (s: cancels the servos'
#: position-loop lag, see ``drivers.Streamer(lookahead=...)``) and the path tolerance of
#: the demo run (rad) for joints without one in the config, so that the plot has a band to
#: stay inside. Feetech STS servos follow their own profile (acceleration and speed
#: registers written from the joint limits, as the bus does since STS has no watchdog),
#: which brakes toward each goal, so they trail a time-optimal move by up to about 0.15 rad.
#: A family not named here gets the Dynamixel values.
DEMO_TUNING: dict[str, tuple[float, float]] = {
    "dynamixel": (0.03, 0.01),
    "feetech": (0.05, 0.25),
}

_DESCRIPTION = f"""\
Run the whole pipeline once, on the simulated arm, in about twenty seconds:

  1. plan    the wave waypoints of {DEFAULT_MOVE} on {DEFAULT_CONFIG}
             (c2 tangents: continuous acceleration; times chosen within every limit,
             checked exactly);
  2. scale   to the time-optimal speed along that path with casadi, jerk-limited: the
             motion starts and ends at zero acceleration and its jerk stays within the
             config's max_jerk (refitted as a dense cubic Hermite spline, whose largest
             acceleration step at a knot is printed);
  3. stream  it in real time through the real Dynamixel driver and dynamixel-sdk to a
             simulated chain of six XM430-W350 servos, with a progress bar;
  4. report  the tracking summary, and write the trajectory, the run log and two plots
             (trajectory vs limits, reference vs measured) to OUTPUT_DIR.

No hardware and no arguments needed; run it from the repository root. With --move, any
waypoint file works (a path with a jerk limit needs c2 tangents, which the demo uses).
"""

_EPILOG = """\
examples:
  hermite demo                         # files in ./hermite-demo
  hermite demo -o /tmp/demo --move configs/moves/pick_and_place.csv
  hermite demo -c configs/aloha.toml   # its own move, configs/moves/aloha.csv
  hermite stream hermite-demo/trajectory.json -c configs/arm6.toml --sim   # again

The stream runs at the config's [robot] rate (ALOHA: 50 Hz), else 100 Hz; --rate overrides.

exit status: 0 the run completed within tolerances and kept its rate; 1 it stopped early,
or it missed more deadlines than 1% of its cycles (LATE: this machine could not keep
the rate); 2 bad input.
"""


_HELP = "plan, time-scale and stream a move to the simulated arm, plot it (no arguments)"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``demo`` subcommand to ``subparsers``."""
    parser = add_subcommand(subparsers, "demo", _HELP, _DESCRIPTION, _EPILOG, run)
    add_output_argument(
        parser,
        default=Path("hermite-demo"),
        metavar="OUTPUT_DIR",
        help="where the files go (default: ./hermite-demo)",
    )
    parser.add_argument(
        "--move",
        default=None,
        metavar="WAYPOINTS",
        help=f"default {DEFAULT_MOVE}, or the config's own move: configs/moves/<config name>.csv",
    )
    add_config_argument(parser, default=DEFAULT_CONFIG)
    add_rate_argument(parser)
    # For tests: the simulator's virtual clock instead of real time (same run, no waiting).
    parser.add_argument("--virtual", action="store_true", help=argparse.SUPPRESS)


def find_file(name: str) -> Path:
    """``name`` relative to the working directory, else to the source checkout.

    Raises
    ------
    FileNotFoundError
        Naming both places it looked.
    """
    here = Path(name)
    if here.is_file():
        return here
    checkout = Path(__file__).resolve().parents[1] / name
    if checkout.is_file():
        return checkout
    raise FileNotFoundError(
        f"{name} not found here ({Path.cwd()}) nor in the source checkout; run "
        "'hermite demo' from the hermite-motion repository root or pass the file explicitly"
    )


def _plan(
    config: RobotConfig, waypoints: Waypoints
) -> tuple[CubicHermite, CubicHermite, float, FloatArray]:
    """(planned, time-scaled, solve seconds, waypoint times (K,) s of the time-scaled one)
    for the demo move (joints in config order).

    The planned spline has c2 tangents; the time scaling is :func:`trajectory.retime` in
    mode ``"path"`` (with ``jerk=True`` when the config limits jerk), refitted as a
    :class:`~trajectory.CubicHermite` that passes :func:`~trajectory.check` exactly.
    """
    import numpy as np

    import trajectory as tj

    planned = tj.plan(
        waypoints.positions, config.limits, joint_names=config.joint_names, tangents="c2"
    )
    started = time.perf_counter()
    with interruptible():
        scaled = tj.retime(planned, config.limits, mode="path", jerk=config.limits.jerk is not None)
    solve = time.perf_counter() - started
    motion = scaled.trajectory
    if not isinstance(motion, tj.PathMotion):  # mode "path" gives one; keep the type honest
        raise TypeError(f"retime returned {type(motion).__name__}, expected PathMotion")
    traj = motion.to_hermite(config.limits)  # knots at the grid times (maybe stretched)
    # Every input knot is a grid point; the grid is in the input's time.
    at_knot = np.searchsorted(motion.grid, planned.times).clip(0, traj.times.size - 1)
    return planned, traj, solve, traj.times[at_knot]


def largest_acceleration_step(traj: CubicHermite) -> tuple[float, str, float]:
    """The largest jump of acceleration at a knot, from rest before the start to rest after
    the end: ``(step rad/s², joint, time s)``.

    Inside a segment a cubic's jerk is constant (and checked against the limit); a jump of
    acceleration at a knot is what a jerk limit cannot see, so this is the figure that
    says how jerk-limited a cubic Hermite spline really is (0 for an exact C2 spline that
    starts and ends at zero acceleration).

    Examples
    --------
    >>> from trajectory import CubicHermite
    >>> traj = CubicHermite([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]], joint_names=["a"])
    >>> largest_acceleration_step(traj)  # starts at 6 rad/s² from rest
    (6.0, 'a', 0.0)
    """
    import numpy as np

    coef = traj.coefficients()  # (S, 4, J), local time in s
    h = np.diff(traj.times)[:, None]
    start = 2.0 * coef[:, 2]  # acceleration at each segment's start (S, J)
    end = start + 6.0 * coef[:, 3] * h  # ... and at its end
    zero = np.zeros((1, traj.n_joints))
    steps = np.abs(np.vstack([start, zero]) - np.vstack([zero, end]))  # (K, J) at the knots
    k, j = np.unravel_index(int(np.argmax(steps)), steps.shape)
    return float(steps[k, j]), traj.joint_names[j], float(traj.times[k])


def _move_of(args: argparse.Namespace) -> str:
    """``--move``, else the config's own move ``configs/moves/<config stem>.csv``, else the
    default wave (the default config's move)."""
    if args.move is not None:
        return str(args.move)
    own = f"configs/moves/{Path(args.config).stem}.csv"
    if Path(args.config).as_posix() != DEFAULT_CONFIG:
        try:
            find_file(own)
        except FileNotFoundError:
            return DEFAULT_MOVE
        return own
    return DEFAULT_MOVE


def run(args: argparse.Namespace) -> int:
    """Plan, scale, stream, report; 0 when the run completed within tolerances, on time."""
    import trajectory as tj
    from drivers import tolerances_from_config
    from drivers.family import driver_family
    from drivers.streamer import check_rate
    from hermite._common import load_robot_config, resolve_rate
    from sim.arm import SimulatedArm
    from trajectory._atomic import check_directory
    from trajectory.trajectory_json import read_trajectory, write_trajectory
    from trajectory.waypoints import read_waypoints

    out: Path = check_directory(args.output)  # fail now, not after planning and scaling
    config_path, move_path = find_file(args.config), find_file(_move_of(args))
    config = load_robot_config(config_path)
    rate = check_rate(resolve_rate(args, config))  # as hermite stream: errors name the key
    waypoints = read_waypoints(move_path).reorder(config.joint_names, against=str(config_path))
    planned, traj, solve, waypoint_times = _plan(config, waypoints)
    report = tj.check(traj, config.limits)
    worst = report.worst()
    print(f"robot   {config.name}: {config.n_joints} joints ({', '.join(config.joint_names)})")
    step, step_joint, step_time = largest_acceleration_step(traj)
    print(
        f"plan    {move_path}: {waypoints.positions.shape[0]} waypoints, c2 tangents "
        f"(continuous acceleration), {planned.duration:.2f} s within every limit"
    )
    jerk = "jerk-limited" if config.limits.jerk is not None else "no jerk limit in the config"
    print(
        f"scale   time-optimal along the path with casadi ({jerk}): {planned.duration:.2f} s "
        f"-> {traj.duration:.2f} s, solved in {solve:.2f} s"
    )
    print(
        f"check   {'ok' if report.ok else 'VIOLATED'}; worst {worst.joint} "
        f"{worst.quantity.value} at {worst.ratio:.0%} of its limit; largest acceleration "
        f"step at a knot {step:.2f} rad/s² ({step_joint} at {step_time:.2f} s)"
    )

    out.mkdir(parents=True, exist_ok=True)
    traj_path, log_path = out / "trajectory.json", out / "run.csv"
    write_trajectory(traj_path, traj)
    traj = read_trajectory(traj_path)  # stream what the file says, as 'hermite stream' would

    pace = "virtual time" if args.virtual else "real time"
    lookahead, band = DEMO_TUNING.get(config.bus.family, DEMO_TUNING["dynamixel"])
    print(
        f"stream  {traj.duration:.2f} s to the simulated {config.name} through the "
        f"{driver_family(config.bus.family).label} "
        f"at {rate:g} Hz, sampling {lookahead * 1e3:.0f} ms ahead ({pace}) ..."
    )
    arm = SimulatedArm(config, initial_positions=traj.position(traj.start_time))
    # the config's tolerances where it has them, the demo's band elsewhere
    tolerances = tolerances_from_config(config, path_tolerance=band)
    options: dict[str, Any] = {
        **tolerances,
        "lookahead": lookahead,
        "progress": False if args.virtual else None,
    }
    result = arm.replay(traj, rate=rate, log=log_path, realtime=not args.virtual, **options)
    print(result.summary())

    written = [traj_path, log_path]
    written += _plots(out, traj, config, planned, waypoint_times, result, move_path.stem)
    print("wrote   " + "\n        ".join(str(p) for p in written))
    if result.succeeded:
        if len(written) > 2:
            print(f"look at {written[-1]} (tracking) and {written[-2]} (trajectory vs limits)")
        return 0
    print(f"{'LATE' if result.ok else 'STOPPED'}: {result.verdict()}")
    return 1


def _plots(
    out: Path,
    traj: CubicHermite,
    config: RobotConfig,
    planned: CubicHermite,
    waypoint_times: Any,
    result: StreamResult,
    name: str,
) -> list[Path]:
    """Write trajectory.png and tracking.png to ``out``; the files written (none without
    matplotlib: then it says so)."""
    from drivers.run_log import plot_run

    written: list[Path] = []
    try:
        from trajectory.plot import plot_trajectory, save_figure

        fig = plot_trajectory(
            traj,
            config.limits,
            waypoints=planned.positions,
            waypoint_times=waypoint_times,
            title=f"demo: {name}",
        )
        written.append(save_figure(fig, out / "trajectory.png"))
        trace = result.trace
        assert trace is not None  # sim.replay records every cycle
        fig = plot_run(
            trace,
            tolerance=result.path_tolerance,
            title=f"demo: {name} on the simulated {config.name}",
            label="measured (sim)",
        )
        written.append(save_figure(fig, out / "tracking.png"))
    except ImportError as exc:  # PlotUnavailable: the plot extra is not installed
        print(f"plots skipped: {exc}")
    return written
