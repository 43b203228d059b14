"""``hermite replay``: play a trajectory (or a recorded run) on the simulated arm, report."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hermite._common import (
    add_config_argument,
    add_faults_arguments,
    add_output_argument,
    add_subcommand,
)

if TYPE_CHECKING:
    from drivers import StreamResult
    from drivers.run_log import RunTrace, TraceComparison
    from drivers.run_log.compare import PlotRows
    from drivers.run_log.window import LogReference, LogScan
    from trajectory.config import RobotConfig
    from trajectory.hermite import CubicHermite

__all__ = [
    "format_comparison",
    "register",
    "run",
    "write_report",
]

_DESCRIPTION = """\
Replay on the simulated arm of CONFIG, through the real driver and dynamixel-sdk, on
virtual time (seconds of motion take milliseconds), and report the tracking.

  TRAJ.json  a trajectory ('hermite plan -o'): streamed exactly as 'hermite stream' would,
             the simulated joints starting at its first point.
  RUN.csv    a recorded run ('hermite stream --log'): its reference is re-played on the
             simulator and the simulator's measured trace is compared with the recorded one
             (per joint RMS and max difference) — is the real arm behaving like the model?
             The re-play samples as far ahead as the recorded commands did (a run streamed
             with --lookahead); --lookahead overrides that.

With -o REPORT_DIR the report is written there: summary.txt, the simulator's log
(replay.csv) and a plot (tracking.png: reference vs measured per joint and the tracking
error with the path-tolerance band; needs the plot extra). Fault windows in --faults are in
simulator time, which starts when the arm is built (a few ms before the first cycle).
"""

_EPILOG = """\
examples:
  hermite plan configs/moves/pick_and_place.csv -c configs/arm6.toml -o pnp.json
  hermite replay pnp.json -c configs/arm6.toml -o report/
  hermite replay pnp.json -c configs/arm6.toml --faults overload=2@1.5      # exit 1
  hermite stream pnp.json -c configs/arm6.toml --log run.csv
  hermite replay run.csv -c configs/arm6.toml -o report/

exit status: 0 the replay completed within tolerances and kept its rate, 1 it stopped
early (the reason is printed), it missed more deadlines than 1% of its cycles on the
simulator's clock (LATE: the simulated bus is slower than the rate), or the trajectory
exceeds the config's limits (the report is printed, nothing is replayed), 2 bad input
(nothing is written).
"""


_HELP = "replay a trajectory or a recorded run on the simulated arm and report"


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``replay`` subcommand to ``subparsers``."""
    parser = add_subcommand(subparsers, "replay", _HELP, _DESCRIPTION, _EPILOG, run)
    parser.add_argument(
        "source",
        type=Path,
        metavar="TRAJ.json|RUN.csv",
        help="trajectory file, or a run log written by 'hermite stream --log'",
    )
    add_config_argument(parser)
    add_faults_arguments(parser)
    parser.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="streaming rate (default: the config's [robot] rate, else 100 Hz; for RUN.csv "
        "the recorded run's rate)",
    )
    parser.add_argument(
        "--lookahead",
        type=float,
        default=None,
        metavar="S",
        help="sample this much further ahead to cancel the servos' lag, as 'hermite stream "
        "--lookahead' (e.g. 0.03; default 0: one period; for RUN.csv the recorded run's, "
        "read from its commands)",
    )
    parser.add_argument(
        "--path-tolerance",
        type=float,
        metavar="RAD",
        help="path tolerance for every joint without one in the config (default: none)",
    )
    add_output_argument(parser, metavar="REPORT_DIR", help="write the report here")


def format_comparison(comparison: TraceComparison) -> str:
    """The comparison of a replay with the recorded run as a table (rad per joint)."""
    lines = [
        f"measured: replay (sim) vs recorded, {comparison.cycles} cycles",
        f"{'joint':<14}{'rms diff':>10}{'max diff':>10}  (rad)",
    ]
    for k, name in enumerate(comparison.joint_names):
        rms, mx = comparison.rms[k], comparison.max[k]
        if math.isnan(rms):
            lines.append(f"{name:<14}{'-':>10}{'-':>10}")
        else:
            lines.append(f"{name:<14}{rms:10.4f}{mx:10.4f}")
    return "\n".join(lines)


def write_report(
    directory: Path,
    summary: str,
    trace: RunTrace | PlotRows,
    *,
    tolerance: Any = None,
    compare: dict[str, Any] | None = None,
    title: str,
    label: str = "measured",
) -> list[Path]:
    """Write ``summary.txt`` and ``tracking.png`` (if matplotlib is there) to ``directory``.

    Parameters
    ----------
    directory : Path
        An existing directory.
    summary : str
        Text of ``summary.txt``.
    trace : RunTrace or PlotRows
        The run plotted as the measured trace (or its plotted cycles).
    tolerance : float or array_like (J,), optional
        Path-tolerance band to draw, rad.
    compare : dict of str to RunTrace or ndarray, optional
        Further measured traces to overlay, by label (an array: already at the plotted
        cycles, see :func:`drivers.run_log.plot_run`).
    title, label : str
        Figure title; legend label of ``trace``.

    Returns
    -------
    list of Path
        The files written (each whole or not at all).
    """
    from trajectory._atomic import atomic_write_text

    written = [directory / "summary.txt"]
    atomic_write_text(written[0], summary + "\n")
    try:
        from drivers.run_log import plot_run
        from trajectory.plot import save_figure

        fig = plot_run(trace, tolerance=tolerance, compare=compare, title=title, label=label)
        written.append(save_figure(fig, directory / "tracking.png"))
    except ImportError as exc:  # PlotUnavailable: the plot extra is not installed
        print(f"plot skipped: {exc}")
    return written


def run(args: argparse.Namespace) -> int:
    """Replay, print the summary, write the report; 0 completed, 1 stopped early or refused.

    Every input (config, rate, fault spec, the trajectory or run log, the trajectory's limit
    check) is read and checked before ``REPORT_DIR`` is created, so bad input leaves nothing
    behind; a failure after that removes the directories this run created if they are empty.
    """
    from drivers import tolerances_from_config
    from drivers.streamer import check_rate
    from hermite._common import load_robot_config, resolve_rate
    from sim import Faults
    from trajectory._atomic import check_directory

    config = load_robot_config(args.config)
    if args.source.suffix.lower() != ".csv":  # a run log replays at its recorded rate
        resolve_rate(args, config)  # as hermite stream: an error about it names the key
    if args.rate is not None:
        check_rate(args.rate)  # the streamer's own check, before REPORT_DIR is made
    faults = None if args.faults is None else Faults.parse(args.faults)
    tolerances = tolerances_from_config(config, path_tolerance=args.path_tolerance)
    tolerance = tolerances.get("path_tolerance")

    out: Path | None = None if args.output is None else check_directory(args.output)
    recorded: _Recorded | None = None
    if args.source.suffix.lower() == ".csv":
        recorded = _read_run_log(args, config)
    else:
        traj = _read_trajectory(args, config)
        refusal = _limit_refusal(traj, config, args)
        if refusal:
            print(refusal)
            return 1

    log = None if out is None else out / "replay.csv"
    options: dict[str, Any] = {
        "faults": faults,
        "seed": args.seed,
        "log": log,
        "lookahead": args.lookahead or 0.0,
        **tolerances,
    }
    created = _make_directory(out)
    trace: RunTrace | PlotRows | None
    try:
        if recorded is not None:
            result, summary, trace, compare, title = _replay_run_log(
                args, config, recorded, options
            )
            label = "recorded"
        else:
            from sim.arm import replay

            result = replay(traj, config, rate=args.rate, **options)
            summary = result.summary()
            trace, compare, label = result.trace, None, "measured (sim)"
            title = f"replay of {args.source.name} on the simulated {config.name}"
        print(summary)
        if out is not None:
            assert trace is not None  # sim.replay records every cycle
            written = write_report(
                out, summary, trace, tolerance=tolerance, compare=compare, title=title, label=label
            )
            print("report: " + ", ".join(str(p) for p in [*written, log]))
    except BaseException:
        _remove_if_empty(created)
        raise
    if result.succeeded:  # the same rule as hermite stream and demo
        return 0
    print(f"{'LATE' if result.ok else 'STOPPED'}: {result.verdict()}")
    return 1


def _read_trajectory(args: argparse.Namespace, config: RobotConfig) -> CubicHermite:
    from trajectory.trajectory_json import read_trajectory, reorder_joints

    return reorder_joints(
        read_trajectory(args.source),
        config.joint_names,
        what=str(args.source),
        against=str(args.config),
    )


def _limit_refusal(traj: CubicHermite, config: RobotConfig, args: argparse.Namespace) -> str:
    """The report and a one-line verdict when ``traj`` exceeds the config's limits, else ``""``
    (:func:`hermite._common.limit_refusal`, shared with ``hermite stream``)."""
    from hermite._common import limit_refusal

    return limit_refusal(traj, config, source=args.source, config_path=args.config, verb="replayed")


@dataclass(frozen=True)
class _Recorded:
    """A recorded run ready to replay, read in chunks (never held whole): its scan (config
    joint order), its reference, cycle rate (Hz), and the lookahead to replay with (s) and
    where it came from."""

    scan: LogScan
    reference: LogReference
    rate: float
    lookahead: float
    note: str


def _read_run_log(args: argparse.Namespace, config: RobotConfig) -> _Recorded:
    """Read (every row, checked), and prepare the recorded run of ``args.source``."""
    from drivers.run_log.compare import logged_lookahead
    from drivers.run_log.window import LogReference, scan_run_log
    from trajectory.errors import InvalidInput

    try:
        scan = scan_run_log(args.source, config.joint_names)
    except ValueError as exc:
        if _is_waypoint_file(args.source):
            raise InvalidInput(
                f"{args.source} is a waypoint file, not a run log ('hermite stream --log'): "
                f"plan it first (hermite plan {args.source} -c {args.config} -o traj.json) "
                f"and replay traj.json"
            ) from exc
        raise
    if scan.truncated:
        print(f"note: the last line of {args.source} was cut off mid-row; it is left out")
    rate = args.rate
    if rate is None:
        rate = float(1.0 / scan.step)
    if args.lookahead is None:
        # sample as far ahead as the recorded run did, or the traces differ by its lead
        lookahead = logged_lookahead(scan, 1.0 / rate)
        note = f"lookahead {lookahead:.3f} s (from the recorded commands; --lookahead overrides)"
    else:
        lookahead = args.lookahead
        note = f"lookahead {lookahead:.3f} s (--lookahead)"
    return _Recorded(scan, LogReference(scan), rate, lookahead, note)


def _is_waypoint_file(path: Path) -> bool:
    from trajectory.waypoints import read_waypoints

    try:
        read_waypoints(path)
    except (ValueError, OSError):
        return False
    return True


def _make_directory(out: Path | None) -> list[Path]:
    """Create ``out`` (and missing parents); the directories created, deepest first."""
    if out is None:
        return []
    missing = [d for d in (out, *out.parents) if not d.exists()]
    out.mkdir(parents=True, exist_ok=True)
    return missing


def _remove_if_empty(directories: list[Path]) -> None:
    for directory in directories:  # deepest first
        try:
            directory.rmdir()
        except OSError:  # not empty (a log of the aborted run is kept), or already gone
            return


def _replay_run_log(
    args: argparse.Namespace, config: RobotConfig, recorded: _Recorded, options: dict[str, Any]
) -> tuple[StreamResult, str, PlotRows, dict[str, Any], str]:
    from drivers.run_log import ReplayComparer
    from sim.arm import replay

    # The recorded reference passed the limit check when it was streamed; the spline
    # re-fitted through its samples is not bit-identical, so it is not re-checked (the
    # streamer's per-cycle clamp to the position and velocity limits still applies). The
    # replay is compared as it runs (no trace of it is kept: an hour is 720 000 cycles),
    # the recorded log read alongside it, a chunk at a time.
    scan = recorded.scan
    comparer = ReplayComparer(scan)
    result = replay(
        recorded.reference,
        config,
        rate=recorded.rate,
        precheck=False,
        record=False,
        sinks=[comparer],
        **{**options, "lookahead": recorded.lookahead},
    )
    comparer.close()
    comparison = comparer.comparison()
    summary = "\n".join(
        [
            f"recorded run {args.source.name}: {scan.n_cycles} cycles, stop "
            f"{scan.stop_reason or 'unknown (log cut short)'}",
            recorded.note,
            "replay on the simulator: " + result.summary(),
            format_comparison(comparison),
        ]
    )
    title = f"{args.source.name}: recorded vs replayed on the simulated {config.name}"
    plotted = comparer.recorded_plot()
    return result, summary, plotted, {"replay (sim)": comparer.resampled()}, title
