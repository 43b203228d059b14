"""``hermite plot``: draw a trajectory against the robot's joint limits."""

from __future__ import annotations

import argparse

from hermite._common import add_output_argument, add_subcommand, add_trajectory_argument
from hermite._robot_args import add_robot_arguments, load_trajectory_for_robot

__all__ = ["register", "run"]

_DESCRIPTION = """\
Plot a trajectory: one row per joint (in the config's order), with position, velocity,
acceleration (and jerk when the config limits it) against time. Dashed lines are the
config's limits, open circles are the waypoints, and each panel states its worst ratio to
the limit (exact, as `hermite check` computes it; the worst of all is in the title).
Needs matplotlib: pip install 'hermite-motion[plot]'.
"""

_EPILOG = """\
example:
  hermite plan configs/moves/wave.csv --config configs/arm6.toml -o wave.json
  hermite plot wave.json --config configs/arm6.toml -o wave.png
"""


_HELP = "plot a trajectory against the joint limits (PNG)"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``plot`` subcommand to ``subparsers``."""
    parser = add_subcommand(subparsers, "plot", _HELP, _DESCRIPTION, _EPILOG, run)
    add_trajectory_argument(parser)
    add_robot_arguments(parser)
    add_output_argument(
        parser, metavar="PNG", help="image to write (default: the trajectory's name with .png)"
    )
    parser.add_argument("--title", help="figure title (default: file name and duration)")
    parser.add_argument(
        "--dpi", type=int, default=100, help="resolution in dots per inch (default 100)"
    )


def run(args: argparse.Namespace) -> int:
    """Read the trajectory (and config), write the plot, print where it is."""
    from trajectory._atomic import check_writable
    from trajectory.plot import plot_trajectory, save_figure

    if args.output is not None:
        check_writable(args.output)
    config, traj = load_trajectory_for_robot(args)
    limits = None if config is None else config.limits
    output = args.output if args.output is not None else args.trajectory.with_suffix(".png")
    title = args.title or f"{args.trajectory.name}: {traj.duration:.3f} s"
    fig = plot_trajectory(traj, limits, title=title)
    save_figure(fig, output, dpi=args.dpi)
    print(f"wrote {output}")
    return 0
