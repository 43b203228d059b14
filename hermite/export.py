"""``hermite export``: a trajectory file in a form another system takes as it is."""

from __future__ import annotations

import argparse
import sys

from hermite._common import add_output_argument, add_subcommand, add_trajectory_argument
from hermite._robot_args import add_robot_arguments, load_trajectory_for_robot

__all__ = ["register", "run"]

_DESCRIPTION = """\
Export the trajectory in TRAJ.json (as 'hermite plan -o' writes it).

--ros-goal writes a control_msgs/action/FollowJointTrajectory goal as YAML, the text
'ros2 action send_goal' takes as it is: the trajectory's points with positions, velocities
and time_from_start as {sec, nanosec} (strictly increasing; no accelerations, so the
joint_trajectory_controller interpolates the same cubic segments that 'hermite check'
proved), and the path/goal tolerances of the config's joints (path_tolerance,
goal_tolerance in the TOML). With a robot (-c or --urdf), the trajectory is checked against
its limits first and its joints are put in the robot's order.
"""

_EPILOG = """\
examples:
  hermite export wave.json --ros-goal -c configs/arm6.toml -o wave_goal.yaml
  ros2 action send_goal /arm_controller/follow_joint_trajectory \\
      control_msgs/action/FollowJointTrajectory "$(cat wave_goal.yaml)"

exit status: 0 written, 1 the trajectory exceeds the robot's limits (nothing written),
2 bad input.
"""


_HELP = "export a trajectory (ROS 2 FollowJointTrajectory goal YAML)"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``export`` subcommand to *subparsers*."""
    parser = add_subcommand(subparsers, "export", _HELP, _DESCRIPTION, _EPILOG, run)
    add_trajectory_argument(parser)
    parser.add_argument(
        "--ros-goal",
        action="store_true",
        help="write a control_msgs/action/FollowJointTrajectory goal (YAML)",
    )
    add_robot_arguments(parser)
    parser.add_argument(
        "--goal-time-tolerance",
        type=float,
        default=0.0,
        metavar="S",
        help="how late the goal may be reached, s (default 0: the controller's default)",
    )
    add_output_argument(
        parser, metavar="FILE", help="write here (atomically); default: print to stdout"
    )


def run(args: argparse.Namespace) -> int:
    """Write (or print) the export; 1 when the trajectory exceeds the robot's limits."""
    from trajectory._atomic import atomic_write_text, check_writable
    from trajectory.errors import InvalidInput
    from trajectory.limits import check
    from trajectory.ros import follow_joint_trajectory_goal, goal_to_yaml

    if not args.ros_goal:
        raise InvalidInput("choose what to export: --ros-goal (a FollowJointTrajectory goal)")
    if args.output is not None:
        check_writable(args.output)
    config, traj = load_trajectory_for_robot(args)
    if config is not None:
        report = check(traj, config.limits)
        if not report.ok:
            print(report.table())
            print(f"not exported: {args.trajectory} exceeds the robot's limits (above)")
            return 1
    goal = follow_joint_trajectory_goal(traj, config, goal_time_tolerance=args.goal_time_tolerance)
    text = goal_to_yaml(goal)
    if args.output is None:
        sys.stdout.write(text)
        return 0
    atomic_write_text(args.output, text)
    points = len(goal["trajectory"]["points"])
    print(f"wrote {args.output} (FollowJointTrajectory goal, {points} points)")
    return 0
