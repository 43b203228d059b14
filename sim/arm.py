"""Replay a trajectory on the simulated arm: the real driver, the simulated chain, virtual time.

This is the testing façade of the simulator (the agreed layering exception: it composes
``sim`` with the real ``drivers`` and imports them lazily). :func:`replay` builds a
:class:`SimulatedArm` from a robot config — a :class:`~sim.SimulatedChain` on a
:class:`~sim.VirtualClock` behind an :class:`~sim.InProcessPort` — opens a real
:class:`drivers.DynamixelBus` on it (ping, configure, watchdog, torque on, all through
dynamixel-sdk) and plays the trajectory with the real :class:`drivers.Streamer`. Nothing
sleeps: seconds of motion replay in milliseconds of wall time, and the same seed gives the
same run.

The simulated joints start where the trajectory starts (``initial_positions`` overrides
that), so the streamer's start check passes. Fault windows (``faults="silent=3@1.0-2.0"``)
are in chain time, which starts at 0 when the arm is built; connecting and configuring the
bus takes a few virtual milliseconds before the first cycle.

Assertion helpers turn a :class:`drivers.StreamResult` into readable test failures:
:func:`assert_completed`, :func:`assert_stop_reason` and :func:`assert_tracking` (which
names the joint, the time and the amount by which it left its tolerance).

Examples
--------
>>> import trajectory as tj
>>> from trajectory.config import load_config
>>> config = load_config("configs/arm6.toml")
>>> start = [0.0] * 6
>>> goal = [0.5, -0.3, 0.4, 0.2, -0.5, 0.6]
>>> traj = tj.plan([start, goal], config.limits, joint_names=config.joint_names)
>>> result = replay(traj, config)
>>> result.reason.value, result.ok
('completed', True)
>>> assert_tracking(result, 0.05)   # every joint within 50 mrad of its reference
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from drivers import DynamixelBus, StreamResult
    from sim.chain import SimulatedChain
    from sim.clock import VirtualClock
    from sim.faults import Faults
    from sim.inprocess import InProcessPort
    from sim.multi import ParallelClock
    from trajectory import Motion
    from trajectory.config import RobotConfig


__all__ = [
    "SimulatedArm",
    "assert_completed",
    "assert_stop_reason",
    "assert_tracking",
    "replay",
]

FloatArray = NDArray[np.float64]


def _load(config: RobotConfig | str | os.PathLike[str]) -> RobotConfig:
    if isinstance(config, (str, os.PathLike)):
        from trajectory.config import load_config

        return load_config(config)
    return config


class SimulatedArm:
    """A simulated arm built from a robot config: chain, clock and in-process port.

    Parameters
    ----------
    config : RobotConfig or path
        The robot (servo IDs, models, offsets, directions, limits).
    faults : Faults or str, optional
        Faults to inject (``sim.Faults`` or its ``--faults`` string).
    seed : int
        Seed of the fault streams (same seed, same run).
    initial_positions : array_like, shape (J,), optional
        Joint angles (rad, config order) the joints start at; default 0.
    clock : VirtualClock, optional
        Shared clock; default a fresh one starting at 0 s.
    latency_ms : float
        Latency allowance of the in-process port (default 1 ms, a tuned FTDI adapter).

    A config with ``[[buses]]`` gets one chain per bus, each on its own clock
    (:mod:`sim.multi`): ``arms`` holds them by bus name, ``clock`` is their
    :class:`~sim.multi.ParallelClock`, :meth:`bus` a :class:`drivers.multibus.MultiBus`,
    and ``faults`` may map bus names to specs.

    Attributes
    ----------
    config : RobotConfig
    clock : VirtualClock or ParallelClock
    chain : SimulatedChain
    port : InProcessPort
        A real ``dynamixel_sdk.PortHandler`` whose bytes go into ``chain`` (with several
        buses: the first bus's).
    arms : dict of str to SimulatedArm
        The single-bus arms by bus name (empty for a single-bus config).
    """

    def __init__(
        self,
        config: RobotConfig | str | os.PathLike[str],
        *,
        faults: Faults | str | Mapping[str, Faults | str] | None = None,
        seed: int = 0,
        initial_positions: ArrayLike | None = None,
        clock: VirtualClock | None = None,
        latency_ms: float = 1.0,
    ) -> None:
        from sim.chain import SimulatedChain
        from sim.clock import VirtualClock
        from sim.inprocess import InProcessPort
        from sim.multi import ParallelClock, bus_arms, faults_by_bus

        self.config = _load(config)
        q0 = None
        if initial_positions is not None:
            q0 = [float(x) for x in np.asarray(initial_positions, dtype=np.float64).reshape(-1)]
        self.arms: dict[str, SimulatedArm] = {}
        self.chain: SimulatedChain
        self.port: InProcessPort
        self.clock: VirtualClock | ParallelClock
        if self.config.buses:
            self.arms = bus_arms(
                self.config, faults=faults, seed=seed, initial_positions=q0, latency_ms=latency_ms
            )
            first = next(iter(self.arms.values()))
            self.clock = ParallelClock([cast("VirtualClock", a.clock) for a in self.arms.values()])
            self.chain, self.port = first.chain, first.port
            return
        self.clock = clock if clock is not None else VirtualClock()
        self.chain = SimulatedChain.from_config(
            self.config,
            faults=faults_by_bus(self.config, faults)[""],
            seed=seed,
            clock=self.clock,
            initial_positions=q0,
        )
        self.port = InProcessPort(self.chain, latency_ms=latency_ms)

    def bus(self, **options: Any) -> DynamixelBus:
        """The config family's bus on this arm's port and clock (not yet opened).

        A :class:`drivers.DynamixelBus` (or, for ``family = "feetech"``, a
        :class:`drivers.feetech.FeetechBus`); ``options`` go to it (``watchdog=``,
        ``fast_read=``, ``retries=`` ...). Use it as a context manager: entering pings,
        configures and enables torque. With several buses it is a
        :class:`drivers.multibus.MultiBus` of one such bus per chain.
        """
        from drivers.family import make_bus

        if self.arms:
            from drivers.multibus import MultiBus

            buses = {name: arm.bus(**options) for name, arm in self.arms.items()}
            return cast("DynamixelBus", MultiBus(buses, self.config.limits))
        return make_bus(self.config, port=self.port, clock=self.clock, **options)  # type: ignore[return-value]

    def positions(self) -> FloatArray:
        """Present joint angles (rad, config order), read from the servos' memory directly.

        This bypasses the bus (no packets, no time passes): use it to check where the arm
        ended up after a run.
        """
        if self.arms:
            joined = np.zeros(self.config.n_joints)
            for arm in self.arms.values():
                joined[[self.config.index(n) for n in arm.config.joint_names]] = arm.positions()
            return joined
        self.chain.advance()
        ticks = [self.chain.servo(j.id).get("present_position") for j in self.config.joints]
        return self.bus().units.radians(ticks)  # the driver's own conversion (no I/O)

    def replay(
        self,
        traj: Motion,
        *,
        rate: float | None = None,
        log: str | os.PathLike[str] | None = None,
        bus_options: Mapping[str, Any] | None = None,
        realtime: bool = False,
        **streamer_options: Any,
    ) -> StreamResult:
        """Stream ``traj`` to this arm through the real bus and streamer; see :func:`replay`.

        With ``realtime=True`` the streamer paces the virtual clock at wall-clock speed
        (:class:`drivers.clock.PacedClock`): the run takes as long as the motion, as a
        real arm would (``hermite demo``). The default runs as fast as the CPU allows.
        """
        from drivers import Streamer, tolerances_from_config

        options: dict[str, Any] = {
            "progress": False,
            "handle_signals": False,
            "record": True,
            **tolerances_from_config(self.config),
            **streamer_options,
        }
        clock: Any = self.clock
        if realtime:
            from drivers.clock import PacedClock

            clock = PacedClock(self.clock)
        with self.bus(**dict(bus_options or {})) as bus:
            rate = self.config.stream_rate(rate)
            streamer = Streamer(bus, clock, rate=rate, log=log, **options)
            return streamer.run(traj)


def replay(
    traj: Motion | str | os.PathLike[str],
    config: RobotConfig | str | os.PathLike[str],
    *,
    faults: Faults | str | Mapping[str, Faults | str] | None = None,
    rate: float | None = None,
    seed: int = 0,
    log: str | os.PathLike[str] | None = None,
    initial_positions: ArrayLike | None = None,
    bus_options: Mapping[str, Any] | None = None,
    **streamer_options: Any,
) -> StreamResult:
    """Stream ``traj`` through the real driver into a simulated arm on virtual time.

    Parameters
    ----------
    traj : Motion or path
        The trajectory (joints in the config's order), or a trajectory file
        (``hermite plan -o``; its joints are put in the config's order).
    config : RobotConfig or path
        The robot config (or a path to its TOML file).
    faults : Faults or str, optional
        Faults to inject, e.g. ``"drop=0.02"`` or ``"overload=2@1.5"`` (chain time, s).
    rate : float, optional
        Streaming rate, Hz (default: the config's ``[robot] rate``, else 100).
    seed : int
        Seed of the fault streams.
    log : path, optional
        Also write the streamer's CSV log there.
    initial_positions : array_like, shape (J,), optional
        Where the joints start (rad); default the trajectory's first point.
    bus_options : mapping, optional
        Keyword arguments for the config family's bus (:class:`drivers.DynamixelBus`:
        ``watchdog=``, ``retries=`` ...; :class:`drivers.feetech.FeetechBus`).
    **streamer_options
        Keyword arguments for :class:`drivers.Streamer` (``path_tolerance=``,
        ``goal_tolerance=``, ``approach=`` ...). The config's tolerances are the defaults;
        the progress bar and the Ctrl-C handler are off; ``record=False`` keeps no trace
        (for a long run whose rows go to ``sinks=`` instead).

    Returns
    -------
    StreamResult
        A :class:`drivers.StreamResult` (stop reason, per-joint tracking errors and margins,
        timing) with its ``trace`` (every cycle, a :class:`drivers.run_log.RunTrace`) and
        ``path_tolerance`` (``(J,)`` rad the run was judged by, NaN: not checked; or None).

    Raises
    ------
    drivers.StreamRefused
        The trajectory violates the limits or does not match the config's joints.
    """
    if isinstance(traj, (str, os.PathLike)):
        from trajectory.trajectory_json import read_trajectory, reorder_joints

        config = _load(config)
        traj = reorder_joints(read_trajectory(traj), config.joint_names, what=os.fspath(traj))
    if initial_positions is None:
        config = _load(config)
        if traj.n_joints != config.n_joints:  # the streamer would say so, but after the arm
            from drivers import StreamRefused

            raise StreamRefused(
                f"trajectory joints {tuple(traj.joint_names)} do not match the config's "
                f"{tuple(config.joint_names)}"
            )
        initial_positions = np.asarray(traj.position(traj.start_time), dtype=np.float64)
    arm = SimulatedArm(config, faults=faults, seed=seed, initial_positions=initial_positions)
    return arm.replay(traj, rate=rate, log=log, bus_options=bus_options, **streamer_options)


# ----------------------------------------------------------------------------- assertions


def assert_completed(result: StreamResult) -> None:
    """Fail unless the run completed (every tolerance met, no fault).

    Raises
    ------
    AssertionError
        Naming the stop reason and the streamer's message (which names the joint or servo).
    """
    __tracebackhide__ = True  # pytest shows the caller's line, not this helper's
    if not result.ok:
        detail = f": {result.message}" if result.message else ""
        raise AssertionError(
            f"the run did not complete: it stopped with {result.reason.value!r}{detail} "
            f"after {result.cycles} cycles ({result.duration:.3f} s)"
        )


def assert_stop_reason(result: StreamResult, expected: object) -> None:
    """Fail unless the run stopped for ``expected`` (a ``StopReason`` or its value string).

    Parameters
    ----------
    result : drivers.StreamResult
        A run (from :func:`replay` or a real stream).
    expected : drivers.StopReason or str
        The reason, e.g. ``StopReason.HARDWARE_FAULT`` or ``"hardware_fault"``.

    Raises
    ------
    AssertionError
        Naming both reasons and the streamer's message.
    sim.errors.SimConfigError
        When ``expected`` is not a stop reason (the message lists them).
    """
    __tracebackhide__ = True  # pytest shows the caller's line, not this helper's
    from drivers import StopReason
    from sim.errors import SimConfigError

    want = getattr(expected, "value", expected)
    known = [r.value for r in StopReason]
    if want not in known:
        raise SimConfigError(f"{want!r} is not a stop reason; one of {', '.join(known)}")
    if result.reason.value != want:
        detail = f" ({result.message})" if result.message else ""
        raise AssertionError(
            f"expected the run to stop with {want!r}, but it stopped with "
            f"{result.reason.value!r}{detail} after {result.cycles} cycles"
        )


def _per_joint(
    value: float | ArrayLike | Mapping[str, float], names: Sequence[str], what: str
) -> FloatArray:
    """``value`` (one number, ``(J,)``, or joint name → number) as ``(J,)``; NaN: unchecked.

    Raises
    ------
    SimConfigError
        Unknown joint names, a value that is not a number, or the wrong number of values.
    """
    from sim.errors import SimConfigError

    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise SimConfigError(f"{what}: unknown joint(s) {unknown}; joints are {list(names)}")
        value = [value.get(n, math.nan) for n in names]
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (len(names),))
    except (TypeError, ValueError):
        raise SimConfigError(
            f"{what}: expected one number (rad), {len(names)} numbers (one per joint: "
            f"{', '.join(names)}) or a mapping joint name -> rad, got {value!r}"
        ) from None
    negative = np.flatnonzero(arr < 0.0)
    if negative.size:
        k = int(negative[0])
        raise SimConfigError(
            f"{what}: joint {names[k]!r} has {arr[k]:g} rad; a bound must be >= 0 "
            "(NaN: that joint is not checked)"
        )
    return np.array(arr, dtype=np.float64)


def assert_tracking(
    result: StreamResult,
    tolerance: float | ArrayLike | Mapping[str, float],
    *,
    rms: float | ArrayLike | Mapping[str, float] | None = None,
) -> None:
    """Fail unless every joint stayed within ``tolerance`` of its reference at every cycle.

    Parameters
    ----------
    result : drivers.StreamResult
        A run (from :func:`replay` or a real stream).
    tolerance : float, array_like (J,) or mapping joint name → rad
        Largest allowed ``|reference − measured|`` per joint, rad (a joint missing from a
        mapping, or NaN, is not checked).
    rms : float, array_like (J,) or mapping, optional
        Also bound the RMS tracking error per joint, rad.

    Raises
    ------
    AssertionError
        Listing, for each joint that broke its bound, when it first left the tolerance,
        the worst error, when that happened and by how much it exceeded the bound.
    sim.errors.SimConfigError
        A bound that is negative, not a number, for an unknown joint or of the wrong
        length, or bounds that check nothing (NaN or infinite for every joint).
    """
    __tracebackhide__ = True  # pytest shows the caller's line, not this helper's
    from sim.errors import SimConfigError

    names = tuple(result.joint_names)
    tol = _per_joint(tolerance, names, "tolerance")
    bound = None if rms is None else _per_joint(rms, names, "rms")
    if not np.isfinite(tol).any() and (bound is None or not np.isfinite(bound).any()):
        raise SimConfigError(
            "assert_tracking checks nothing: no joint has a finite tolerance or rms bound "
            f"(tolerance {tolerance!r}, rms {rms!r})"
        )
    trace = _trace_of(result)
    problems: list[str] = []
    if trace is not None:
        t, err = trace
        abs_err = np.abs(err)
        for k, name in enumerate(names):
            if not math.isfinite(tol[k]):
                continue
            col = abs_err[:, k]
            over = np.flatnonzero(np.nan_to_num(col, nan=0.0) > tol[k])
            if over.size == 0:
                continue
            worst = int(np.nanargmax(col))
            problems.append(
                f"joint {name!r} left its tolerance of {tol[k]:.4f} rad at t = "
                f"{t[over[0]]:.3f} s; worst |error| {col[worst]:.4f} rad at t = "
                f"{t[worst]:.3f} s, {col[worst] - tol[k]:.4f} rad over "
                f"({over.size} of {col.size} cycles outside)"
            )
    else:  # no per-cycle data: judge by the maximum error alone
        for k, name in enumerate(names):
            if math.isfinite(tol[k]) and result.max_error[k] > tol[k]:
                problems.append(
                    f"joint {name!r} exceeded its tolerance of {tol[k]:.4f} rad: max |error| "
                    f"{result.max_error[k]:.4f} rad, {result.max_error[k] - tol[k]:.4f} rad over"
                )
    if bound is not None:
        for k, name in enumerate(names):
            if math.isfinite(bound[k]) and result.rms_error[k] > bound[k]:
                problems.append(
                    f"joint {name!r} RMS error {result.rms_error[k]:.4f} rad exceeds "
                    f"{bound[k]:.4f} rad by {result.rms_error[k] - bound[k]:.4f} rad"
                )
    if problems:
        raise AssertionError("tracking out of tolerance:\n  " + "\n  ".join(problems))


def _trace_of(result: StreamResult) -> tuple[FloatArray, FloatArray] | None:
    """(time (M,), error (M, J)) of the cycles that were playing (not stopping), if known."""
    trace = result.trace
    if trace is None:
        return None
    playing = ~np.asarray(trace.stopping, dtype=bool)
    time = np.asarray(trace.time, dtype=np.float64)[playing]
    return time, np.asarray(trace.error, dtype=np.float64)[playing]
