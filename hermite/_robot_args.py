"""The robot options ``-c CONFIG``, ``--urdf FILE`` and ``--joint-limits FILE`` (not a
subcommand): where a command's limits come from, merged by
:func:`trajectory.config_sources.load_robot`."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hermite._common import add_config_argument

if TYPE_CHECKING:
    from trajectory.config import RobotConfig
    from trajectory.hermite import CubicHermite

__all__ = [
    "add_robot_arguments",
    "has_robot",
    "load_robot_and_trajectory",
    "load_robot_args",
    "load_trajectory_for_robot",
    "robot_label",
]


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """``-c CONFIG`` plus ``--urdf FILE`` and ``--joint-limits FILE`` (any of them)."""
    add_config_argument(parser, required=False)
    group = parser.add_argument_group("limits from ROS (beside or instead of -c)")
    group.add_argument(
        "--urdf",
        metavar="FILE",
        help="robot URDF: position and velocity limits of its movable joints (a TOML given "
        "with -c adds servos and overrides limits)",
    )
    group.add_argument(
        "--joint-limits",
        metavar="FILE",
        help="MoveIt joint_limits.yaml: velocity, acceleration and jerk limits over the URDF "
        "(needs PyYAML: pip install 'hermite-motion[ros]')",
    )


def robot_label(args: argparse.Namespace) -> str:
    """The robot's files as the user named them, for messages (``arm.toml``, ``a.urdf``)."""
    names = [str(v) for v in (args.config, args.urdf, args.joint_limits) if v is not None]
    return " + ".join(names) or "the config"


def has_robot(args: argparse.Namespace) -> bool:
    """Whether any of ``-c``/``--urdf``/``--joint-limits`` was given."""
    return not (args.config is None and args.urdf is None and args.joint_limits is None)


def load_robot_args(args: argparse.Namespace) -> tuple[RobotConfig, tuple[str, ...]]:
    """The merged robot config of ``-c``/``--urdf``/``--joint-limits`` and its notes."""
    from trajectory.config_sources import load_robot

    if not has_robot(args):
        # A usage error, as argparse reports a missing required option (exit status 2).
        args._parser.error(
            "the following arguments are required: -c/--config "
            "(or --urdf FILE [--joint-limits FILE])"
        )
    from drivers.family import check_models

    robot, notes = load_robot(args.config, urdf=args.urdf, joint_limits=args.joint_limits)
    check_models(robot)
    return robot, notes


def load_robot_and_trajectory(
    args: argparse.Namespace,
) -> tuple[RobotConfig, CubicHermite, tuple[str, ...]]:
    """The robot (as :func:`load_robot_args`) and ``args.trajectory`` in its joint order."""
    from trajectory.trajectory_json import read_trajectory, reorder_joints

    robot, notes = load_robot_args(args)
    traj = reorder_joints(
        read_trajectory(args.trajectory),
        robot.joint_names,
        what=str(args.trajectory),
        against=robot_label(args),
    )
    return robot, traj, notes


def load_trajectory_for_robot(
    args: argparse.Namespace,
) -> tuple[RobotConfig | None, CubicHermite]:
    """``args.trajectory`` alone (robot None) without robot options, else as
    :func:`load_robot_and_trajectory`, in the robot's joint order."""
    if not has_robot(args):
        from trajectory.trajectory_json import read_trajectory

        return None, read_trajectory(args.trajectory)
    robot, traj, _ = load_robot_and_trajectory(args)
    return robot, traj
