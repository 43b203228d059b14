"""Calibration from a hand-guided sweep: each joint's offset and limits, from raw encoder steps.

The user moves every joint (torque off) through its whole range; :class:`RangeTracker`
follows the raw positions (4096 steps per turn, reading 0..4095) and unwraps them, so a range
that crosses the encoder's 0/4095 wrap is seen as one interval. :func:`calibrate_joint` then
puts the joint's zero at the middle of its range (the convention of LeRobot's and the
SO-101 URDF's "new calibration") and turns the range into joint limits:

* A family with a homing offset on the servo (Feetech STS: ``present = actual − homing``,
  at most ±2047 steps) gets the homing offset that moves the middle of the range to step
  2048, so the range never crosses the wrap; the config's ``offset`` keeps the step that
  the ±2047 cap leaves over.
* A family without one (Dynamixel, whose offset lives in software here) must not cross the
  wrap: a range that does raises :class:`~trajectory.errors.InvalidInput` naming the joint
  and what to do (turn the horn by a spline, or use a Feetech-style homing offset).
* A reversed joint (``direction = -1``) keeps its direction; its limits are mirrored.

Examples
--------
>>> import numpy as np
>>> t = RangeTracker(1)
>>> for raw in (4000, 4090, 10, 150, 3950):   # across the wrap and back
...     t.update(np.array([raw]))
>>> t.low.tolist(), t.high.tolist()            # unwrapped: 3950 .. 4096 + 150
([3950.0], [4246.0])
>>> homing, offset_steps = homing_for(t.low[0], t.high[0])
>>> homing, offset_steps       # middle 4098: present = 4098 + 2046 ≡ 2048 (mod 4096)
(-2046, 0)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.errors import BusTimeout, CorruptPacket, UnexpectedStatus
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from drivers.clock import Clock
    from trajectory.config import JointConfig, RobotConfig

__all__ = [
    "JointCalibration",
    "RangeTracker",
    "RawReader",
    "calibrate_bus",
    "calibrate_joint",
    "calibrated_config",
    "calibrated_joints",
    "homing_for",
    "sweep",
]

STEPS = 4096
CENTER = 2048
_STEP = 2.0 * math.pi / STEPS
#: Largest homing offset magnitude an STS servo stores (sign-magnitude, bit 11).
HOMING_MAX = 2047


class RangeTracker:
    """Unwrapped min/max of raw positions per joint, sample by sample.

    Consecutive samples of one joint are taken to differ by less than half a turn (the
    hand moves far less than 2048 steps between two reads).

    Parameters
    ----------
    n_joints : int
    """

    def __init__(self, n_joints: int) -> None:
        self.n_joints = int(n_joints)
        self._last: NDArray[np.float64] | None = None
        self.low = np.full(self.n_joints, np.inf)
        self.high = np.full(self.n_joints, -np.inf)
        self.samples = 0

    @property
    def position(self) -> NDArray[np.float64]:
        """The last unwrapped position per joint, steps."""
        if self._last is None:
            return np.full(self.n_joints, np.nan)
        return self._last.copy()

    def update(self, raw: ArrayLike) -> None:
        """Add one reading of every joint (raw steps, ``(J,)``, 0..4095)."""
        x = np.asarray(raw, dtype=float)
        if x.shape != (self.n_joints,):
            raise InvalidInput(
                f"raw positions must have shape ({self.n_joints},), got {x.shape}",
                argument="raw",
            )
        if self._last is None:
            now = x.copy()
        else:
            step = (x - self._last + STEPS / 2) % STEPS - STEPS / 2  # shortest way round
            now = self._last + step
        self._last = now
        self.low = np.minimum(self.low, now)
        self.high = np.maximum(self.high, now)
        self.samples += 1

    @property
    def span(self) -> NDArray[np.float64]:
        """Range covered per joint, steps."""
        return self.high - self.low


def homing_for(low: float, high: float) -> tuple[int, int]:
    """Homing offset (±2047) and leftover offset (steps) that centre ``[low, high]`` on 2048.

    ``present = actual − homing`` (STS); the leftover is what the config's ``offset`` keeps
    when the cap of ±2047 steps cuts the ideal homing offset.
    """
    mid = round((low + high) / 2.0)
    ideal = (mid - CENTER + STEPS // 2) % STEPS - STEPS // 2  # in [−2048, 2047]
    homing = max(-HOMING_MAX, min(HOMING_MAX, ideal))
    leftover = (mid - homing - CENTER + STEPS // 2) % STEPS - STEPS // 2
    return int(homing), int(leftover)


@dataclass(frozen=True)
class JointCalibration:
    """The result for one joint.

    Attributes
    ----------
    joint : JointConfig
        The joint with its new ``offset``, ``min`` and ``max`` (rad).
    homing_offset : int or None
        Steps to write to the servo's homing offset (None for a family without one).
    low, high : float
        The range covered, in present-position steps after the homing offset.
    """

    joint: JointConfig
    homing_offset: int | None
    low: float
    high: float


def calibrate_joint(
    joint: JointConfig,
    low: float,
    high: float,
    *,
    homing: bool,
    margin: float = 0.0,
    min_span: float = 0.05,
) -> JointCalibration:
    """The calibrated joint for an unwrapped raw range ``[low, high]`` (steps, actual).

    Parameters
    ----------
    joint : JointConfig
        The joint as configured (name, direction, velocity limits are kept).
    low, high : float
        Unwrapped raw range seen while the user moved the joint, steps.
    homing : bool
        The family stores a homing offset on the servo (Feetech STS).
    margin : float
        Pulled in from each end of the range, rad (keeps the stops out of reach).
    min_span : float
        Smallest range accepted, rad (a joint nobody moved is an error).

    Raises
    ------
    InvalidInput
        The joint was not moved, moved more than one turn, or (without a homing offset)
        its range crosses the encoder's 0/4095 wrap.
    """
    span = (high - low) * _STEP
    where = f"joint {joint.name!r} (ID {joint.id})"
    if not (math.isfinite(span) and span >= min_span + 2 * margin):
        raise InvalidInput(
            f"{where}: moved through {max(span, 0.0):.3f} rad only; move it from one end of "
            "its range to the other while the table runs",
            argument="range",
        )
    if high - low >= STEPS - 1:
        raise InvalidInput(
            f"{where}: moved through more than one turn; a joint must stay within one turn",
            argument="range",
        )
    if homing:
        h, leftover = homing_for(low, high)
        shift = h
    else:
        h, shift = None, STEPS * math.floor(low / STEPS)
        if high - shift > STEPS - 1:
            raise InvalidInput(
                f"{where}: its range crosses the encoder's 0/4095 wrap (steps "
                f"{low % STEPS:.0f} .. {high % STEPS:.0f}); turn the horn a spline or two "
                "so that the range lies inside one turn, then calibrate again",
                argument="range",
            )
        leftover = round((low + high) / 2.0) - shift - CENTER
    lo_present = low - shift
    hi_present = high - shift
    if homing:  # present positions after the homing offset, in 0..4095 around 2048
        k = math.floor((lo_present + hi_present) / 2.0 / STEPS)
        lo_present -= k * STEPS
        hi_present -= k * STEPS
    offset = leftover * _STEP
    s_lo = (lo_present - CENTER) * _STEP + margin
    s_hi = (hi_present - CENTER) * _STEP - margin
    if joint.direction == 1:
        q_lo, q_hi = s_lo - offset, s_hi - offset
    else:
        q_lo, q_hi = -(s_hi - offset), -(s_lo - offset)
    new = replace(joint, offset=offset, min=q_lo, max=q_hi)
    return JointCalibration(new, h, lo_present, hi_present)


def sweep(
    read: Callable[[], ArrayLike],
    clock: Clock,
    n_joints: int,
    *,
    until: Callable[[RangeTracker], bool],
    period: float = 0.05,
    on_sample: Callable[[RangeTracker], object] | None = None,
    patience: float = 1.0,
) -> RangeTracker:
    """Read raw positions every ``period`` s until ``until(tracker)`` says stop.

    A read the servos do not answer in time, or answer corrupted (a
    :class:`~drivers.errors.BusTimeout`, :class:`~drivers.errors.CorruptPacket` or
    :class:`~drivers.errors.UnexpectedStatus`, common while a hand moves the cables), is
    skipped; only when no read has succeeded for ``patience`` s is the last such error
    raised. A lost port (:class:`~drivers.errors.PortError`) ends the sweep at once.

    Parameters
    ----------
    read : callable
        Returns one raw reading of every joint (steps, ``(J,)``), e.g.
        :meth:`drivers.feetech.bus.FeetechBus.actual_steps`.
    clock : Clock
        Paces the reads (a virtual clock in tests).
    n_joints : int
    until : callable
        Called after each sample; True ends the sweep (Enter pressed, time up).
    period : float
        s between reads.
    on_sample : callable, optional
        Called after each sample (the live table).
    patience : float
        s without a successful read before the sweep gives up.

    Raises
    ------
    BusTimeout, CorruptPacket, UnexpectedStatus
        No read succeeded for ``patience`` s (the last error).
    PortError
        The port was lost.
    """
    if not period > 0.0:
        raise InvalidInput(f"period must be > 0 s, got {period!r}", argument="period")
    if not 0.0 <= patience < math.inf:
        raise InvalidInput(
            f"patience must be a finite number of s >= 0, got {patience!r}", argument="patience"
        )
    tracker = RangeTracker(n_joints)
    deadline = last_read = clock.now()
    while True:
        try:
            raw = read()
        except (BusTimeout, CorruptPacket, UnexpectedStatus):
            if clock.now() - last_read >= patience:
                raise
        else:
            last_read = clock.now()
            tracker.update(raw)
            if on_sample is not None:
                on_sample(tracker)
        if until(tracker):
            return tracker
        deadline += period
        clock.sleep_until(deadline)


def calibrated_joints(
    joints: Sequence[JointConfig], tracker: RangeTracker, *, homing: bool, margin: float = 0.0
) -> list[JointCalibration]:
    """:func:`calibrate_joint` for every joint; one error naming every joint that failed."""
    out: list[JointCalibration] = []
    problems: list[str] = []
    for k, joint in enumerate(joints):
        try:
            out.append(
                calibrate_joint(
                    joint, tracker.low[k], tracker.high[k], homing=homing, margin=margin
                )
            )
        except InvalidInput as exc:
            problems.append(str(exc))
    if problems:
        raise InvalidInput("; ".join(problems), argument="range")
    return out


class RawReader:
    """Raw encoder steps (0..4095) of every joint of an opened bus, and what it can store.

    A bus with ``actual_steps()`` (Feetech: present position plus the servo's homing
    offset) is read with it, and ``homing`` is True when it can ``write_homing_offsets``;
    any other :class:`~drivers.bus.ServoBus` with ``units`` (Dynamixel) is read through
    its state and its unit conversion (the exact inverse of its decoding), in the frame the
    servo reports, without a homing offset of ours.
    """

    def __init__(self, bus: object) -> None:
        self.bus = bus
        self.homing = callable(getattr(bus, "write_homing_offsets", None))

    def __call__(self) -> NDArray[np.int64]:
        """One reading, steps, ``(J,)``."""
        actual = getattr(self.bus, "actual_steps", None)
        if callable(actual):
            return np.asarray(actual(), dtype=np.int64)
        state = self.bus.read_state()  # type: ignore[attr-defined]
        ticks = self.bus.units.ticks(state.position)  # type: ignore[attr-defined]
        return np.asarray(ticks, dtype=np.int64) % STEPS


def calibrate_bus(
    bus: object,
    clock: Clock,
    joints: Sequence[JointConfig],
    *,
    until: Callable[[RangeTracker], bool],
    margin: float = 0.0,
    period: float = 0.05,
    on_sample: Callable[[RangeTracker], object] | None = None,
) -> tuple[RangeTracker, list[JointCalibration]]:
    """Switch an opened bus's torque off, :func:`sweep` it, calibrate its ``joints``.

    A bus that stores homing offsets (Feetech) gets them written once every joint is
    calibrated; nothing is written when one fails.

    Parameters
    ----------
    bus : ServoBus
        Opened (``configure=False`` is enough), its joints in the order of ``joints``.
    clock : Clock
    joints : sequence of JointConfig
        The bus's joints, as configured.
    until, period, on_sample
        As for :func:`sweep`.
    margin : float
        As for :func:`calibrate_joint`, rad.

    Returns
    -------
    tracker : RangeTracker
        The ranges swept, steps.
    calibrations : list of JointCalibration
        One per joint, in joint order.

    Raises
    ------
    InvalidInput
        Naming every joint whose range is refused (see :func:`calibrate_joint`).
    """
    bus.set_torque(False)  # type: ignore[attr-defined]
    read = RawReader(bus)
    tracker = sweep(read, clock, len(joints), until=until, period=period, on_sample=on_sample)
    cals = calibrated_joints(joints, tracker, homing=read.homing, margin=margin)
    if read.homing:
        bus.write_homing_offsets([c.homing_offset or 0 for c in cals])  # type: ignore[attr-defined]
    return tracker, cals


def calibrated_config(config: RobotConfig, cals: Sequence[JointCalibration]) -> RobotConfig:
    """``config`` with each calibrated joint's ``offset``, ``min`` and ``max``; all else kept.

    The robot's name, rate, buses and every other key of every joint (its bus, shadow IDs,
    operating mode, current and torque limits, tolerances) stay as they are, so one bus of a
    several-bus robot (``config.for_bus(name)``) is calibrated into the whole config.

    Parameters
    ----------
    config : RobotConfig
        The whole robot.
    cals : sequence of JointCalibration
        Joints named as in ``config`` (all of them or some).

    Raises
    ------
    InvalidInput
        When a calibration names a joint ``config`` does not have.
    """
    new = {c.joint.name: c.joint for c in cals}
    unknown = sorted(set(new) - set(config.joint_names))
    if unknown:
        raise InvalidInput(
            f"calibrated joints {unknown} are not joints of robot {config.name!r}",
            argument="cals",
        )
    joints = tuple(
        replace(j, offset=new[j.name].offset, min=new[j.name].min, max=new[j.name].max)
        if j.name in new
        else j
        for j in config.joints
    )
    return replace(config, joints=joints)
