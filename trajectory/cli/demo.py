"""``hermite demo``: the whole tool in one command, on the simulated arm, in real time."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from trajectory.cli import HelpFormatter

if TYPE_CHECKING:
    from trajectory.config import RobotConfig
    from trajectory.hermite import CubicHermite
    from trajectory.waypoints import Waypoints

__all__ = ["DEFAULT_CONFIG", "DEFAULT_MOVE", "find_file", "register", "run"]

DEFAULT_CONFIG = "configs/arm6.toml"
DEFAULT_MOVE = "configs/moves/pick_and_place.csv"
#: Path tolerance of the demo run (rad), so that the plot has a band to stay inside.
DEMO_PATH_TOLERANCE = 0.15

_DESCRIPTION = f"""\
Run the whole pipeline once, on the simulated arm, in about ten seconds:

  1. plan    the pick-and-place waypoints of {DEFAULT_MOVE} on {DEFAULT_CONFIG}
             (monotone tangents: never overshoots a waypoint; times chosen within every
             limit, checked exactly);
  2. scale   to minimum time with casadi (knot times, velocity/acceleration/jerk limits);
  3. stream  it in real time through the real Dynamixel driver and dynamixel-sdk to a
             simulated chain of six XM430-W350 servos, with a progress bar;
  4. report  the tracking summary, and write the trajectory, the run log and two plots
             (trajectory vs limits, reference vs measured) to OUTPUT_DIR.

No hardware and no arguments needed; run it from the repository root.
"""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``demo`` subcommand to ``subparsers``."""
    parser = subparsers.add_parser(
        "demo",
        help="plan, time-scale and stream a move to the simulated arm, plot it (no arguments)",
        description=_DESCRIPTION,
        formatter_class=HelpFormatter,
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("hermite-demo"),
        metavar="OUTPUT_DIR",
        help="where the files go (default: ./hermite-demo)",
    )
    parser.add_argument(
        "--move", default=DEFAULT_MOVE, metavar="WAYPOINTS", help=f"default {DEFAULT_MOVE}"
    )
    parser.add_argument(
        "--config", "-c", default=DEFAULT_CONFIG, metavar="CONFIG", help=f"default {DEFAULT_CONFIG}"
    )
    # For tests: the simulator's virtual clock instead of real time (same run, no waiting).
    parser.add_argument("--virtual", action="store_true", help=argparse.SUPPRESS)
    parser.set_defaults(func=run)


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
    checkout = Path(__file__).resolve().parents[2] / name
    if checkout.is_file():
        return checkout
    raise FileNotFoundError(
        f"{name} not found here ({Path.cwd()}) nor in the source checkout; run "
        "'hermite demo' from the hermite-motion repository root or pass the file explicitly"
    )


def _plan(config: RobotConfig, waypoints: Waypoints) -> tuple[CubicHermite, CubicHermite, float]:
    """(planned, time-scaled, solve seconds) for the demo move (joints in config order)."""
    import trajectory as tj

    planned = tj.plan(
        waypoints.positions, config.limits, joint_names=config.joint_names, tangents="monotone"
    )
    started = time.perf_counter()
    scaled = tj.retime(planned, config.limits, mode="knots", jerk=True)
    solve = time.perf_counter() - started
    traj = scaled.trajectory
    if not isinstance(traj, tj.CubicHermite):  # mode "knots" gives one; keep the type honest
        raise TypeError(f"retime returned {type(traj).__name__}, expected CubicHermite")
    return planned, traj, solve


def run(args: argparse.Namespace) -> int:
    """Plan, scale, stream, report; 0 when the run completed within tolerances."""
    import trajectory as tj
    from drivers.report import plot_run
    from sim.replay import SimulatedArm
    from trajectory.config import load_config
    from trajectory.trajectory_json import read_trajectory, write_trajectory
    from trajectory.waypoints import read_waypoints

    config_path, move_path = find_file(args.config), find_file(args.move)
    config = load_config(config_path)
    waypoints = read_waypoints(move_path).reorder(config.joint_names, against=str(config_path))
    planned, traj, solve = _plan(config, waypoints)
    report = tj.check(traj, config.limits)
    worst = report.worst()
    print(f"robot   {config.name}: {config.n_joints} joints ({', '.join(config.joint_names)})")
    print(
        f"plan    {move_path}: {waypoints.positions.shape[0]} waypoints, monotone tangents "
        "(no overshoot), "
        f"{planned.duration:.2f} s within every limit"
    )
    print(
        f"scale   minimum time with casadi (knot times, jerk-limited): {planned.duration:.2f} s "
        f"-> {traj.duration:.2f} s, solved in {solve:.2f} s"
    )
    print(
        f"check   {'ok' if report.ok else 'VIOLATED'}; worst {worst.joint} "
        f"{worst.quantity.value} at {worst.ratio:.0%} of its limit"
    )

    out: Path = args.output
    out.mkdir(parents=True, exist_ok=True)
    traj_path, log_path = out / "trajectory.json", out / "run.csv"
    write_trajectory(traj_path, traj)
    traj = read_trajectory(traj_path)  # stream what the file says, as 'hermite stream' would

    pace = "virtual time" if args.virtual else "real time"
    print(
        f"stream  {traj.duration:.2f} s to the simulated {config.name} through dynamixel-sdk "
        f"at 100 Hz ({pace}) ..."
    )
    arm = SimulatedArm(config, initial_positions=traj.position(traj.start_time))
    options: dict[str, Any] = {"path_tolerance": DEMO_PATH_TOLERANCE, "progress": None}
    if args.virtual:
        options["progress"] = False
    result = arm.replay(traj, log=log_path, realtime=not args.virtual, **options)
    print(result.summary())

    written = [traj_path, log_path]
    try:
        from trajectory.plot import plot_trajectory, save_figure

        fig = plot_trajectory(traj, config.limits, title=f"demo: {move_path.stem}")
        written.append(save_figure(fig, out / "trajectory.png"))
        trace = result.trace  # type: ignore[attr-defined]
        fig = plot_run(
            trace,
            tolerance=DEMO_PATH_TOLERANCE,
            title=f"demo: {move_path.stem} on the simulated {config.name}",
            label="measured (sim)",
        )
        written.append(save_figure(fig, out / "tracking.png"))
    except ImportError as exc:  # PlotUnavailable: the plot extra is not installed
        print(f"plots skipped: {exc}")
    print("wrote   " + "\n        ".join(str(p) for p in written))
    if result.ok:
        if len(written) > 2:
            print(f"look at {written[-1]} (tracking) and {written[-2]} (trajectory vs limits)")
        return 0
    print(f"STOPPED: {result.reason.value}: {result.message}")
    return 1
