"""Joint limits and the exact limit check of cubic Hermite trajectories.

:func:`check` is exact, not sampled: on each segment a cubic's position extrema are at the
ends or at the real roots of its (quadratic) velocity, the velocity extrema at the ends or at
the root of its (linear) acceleration, the acceleration extrema at the ends, and the jerk is
constant. Everything is vectorized over segments and joints.

Ratios
------
- velocity, acceleration, jerk: ``|value| / limit``.
- position: ``|p - centre| / half_range`` with ``centre = (min + max) / 2`` and
  ``half_range = (max - min) / 2``: 1 means on a bound, > 1 outside the allowed range. The
  ratio measures from the centre of the range, not from 0 rad: on an asymmetric range
  (a gripper with ``min = -0.4``, ``max = 1.2``) 0 rad is at ratio 0.5. The reports therefore
  also give :attr:`LimitEntry.margin`, the distance to the nearer bound (rad), which reads
  the same on any range.

A ratio ``<= 1 + tol`` (``tol = 1e-9`` by default) is within the limit.

Jerk is the constant third derivative inside each segment; the acceleration jump at a knot of
a C1 (non-"c2") trajectory is not counted as jerk. Acceleration is checked on both sides of
every knot.

Examples
--------
>>> import numpy as np
>>> from trajectory.hermite import CubicHermite
>>> limits = JointLimits([[-1.0, 1.0]], velocity=2.0, acceleration=10.0)
>>> traj = CubicHermite([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]])
>>> report = check(traj, limits)
>>> report.ok
True
>>> entry = report.worst(Quantity.VELOCITY)
>>> entry.value, entry.ratio, entry.time
(1.5, 0.75, 0.5)
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._validate import float_array, joint_names_or_default, positive_vector, readonly
from trajectory.errors import InvalidInput
from trajectory.hermite import CubicHermite

__all__ = [
    "DEFAULT_TOL",
    "JointLimits",
    "LimitEntry",
    "LimitReport",
    "Quantity",
    "SegmentExtrema",
    "check",
    "segment_extrema",
]

FloatArray = NDArray[np.float64]

DEFAULT_TOL = 1e-9
"""Relative tolerance of :func:`check`: a ratio up to ``1 + DEFAULT_TOL`` is within limits."""


class Quantity(str, enum.Enum):
    """The limited quantities (a ``str``: ``Quantity.VELOCITY == "velocity"``)."""

    POSITION = "position"
    VELOCITY = "velocity"
    ACCELERATION = "acceleration"
    JERK = "jerk"

    def __str__(self) -> str:
        return self.value

    @property
    def unit(self) -> str:
        """SI unit of the quantity."""
        return _UNITS[self]


_UNITS: Mapping[Quantity, str] = MappingProxyType(
    {
        Quantity.POSITION: "rad",
        Quantity.VELOCITY: "rad/s",
        Quantity.ACCELERATION: "rad/s²",
        Quantity.JERK: "rad/s³",
    }
)


@dataclass(frozen=True, eq=False, init=False)
class JointLimits:
    """Per-joint limits, validated on construction.

    Parameters
    ----------
    position : array_like, shape (J, 2)
        ``[min, max]`` per joint, rad; ``min < max``, finite.
    velocity : float or array_like, shape (J,)
        Maximum ``|velocity|``, rad/s, > 0 (a scalar applies to every joint).
    acceleration : float or array_like, shape (J,)
        Maximum ``|acceleration|``, rad/s², > 0.
    jerk : float or array_like, shape (J,), optional
        Maximum ``|jerk|``, rad/s³, > 0; None (default) leaves jerk unlimited.
    joint_names : sequence of str, optional
        ``J`` unique names; None matches trajectories by joint order only.

    Raises
    ------
    InvalidInput
        NaN/inf, wrong shapes, non-positive limits, ``min >= max``.

    Examples
    --------
    >>> lim = JointLimits([[-1, 1], [0, 2]], velocity=[1, 2], acceleration=5.0)
    >>> lim.n_joints, lim.lower, lim.upper, lim.acceleration
    (2, array([-1.,  0.]), array([1., 2.]), array([5., 5.]))
    >>> JointLimits([[1, 0]], 1, 1)
    Traceback (most recent call last):
    ...
    trajectory.errors.InvalidInput: position[0] (joint 'j0'): min = 1.0 must be < max = 0.0
    """

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray | None
    joint_names: tuple[str, ...] | None

    def __init__(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        acceleration: ArrayLike,
        jerk: ArrayLike | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> None:
        pos = float_array(position, "position", ndim=2)
        if pos.shape[1] != 2 or pos.shape[0] < 1:
            raise InvalidInput(
                f"position must have shape (J, 2) with rows [min, max], got {pos.shape}"
            )
        n_j = pos.shape[0]
        names = None
        if joint_names is not None:
            names = joint_names_or_default(joint_names, n_j)
        label_names = names if names is not None else joint_names_or_default(None, n_j)
        bad = np.flatnonzero(~(pos[:, 0] < pos[:, 1]))
        if bad.size:
            j = int(bad[0])
            raise InvalidInput(
                f"position[{j}] (joint {label_names[j]!r}): min = {float(pos[j, 0])} must be "
                f"< max = {float(pos[j, 1])}"
            )
        vel = positive_vector(velocity, "velocity", n_j, label_names)
        acc = positive_vector(acceleration, "acceleration", n_j, label_names)
        jerk_array = None
        if jerk is not None:
            jerk_array = readonly(positive_vector(jerk, "jerk", n_j, label_names))
        object.__setattr__(self, "position", readonly(pos))
        object.__setattr__(self, "velocity", readonly(vel))
        object.__setattr__(self, "acceleration", readonly(acc))
        object.__setattr__(self, "jerk", jerk_array)
        object.__setattr__(self, "joint_names", names)

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return int(self.position.shape[0])

    def __reduce__(self) -> tuple[object, ...]:
        return (
            JointLimits,
            (self.position, self.velocity, self.acceleration, self.jerk, self.joint_names),
        )

    @property
    def lower(self) -> FloatArray:
        """Position minimum per joint ``(J,)``, rad."""
        return self.position[:, 0]

    @property
    def upper(self) -> FloatArray:
        """Position maximum per joint ``(J,)``, rad."""
        return self.position[:, 1]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, JointLimits):
            return NotImplemented
        return (
            np.array_equal(self.position, other.position)
            and np.array_equal(self.velocity, other.velocity)
            and np.array_equal(self.acceleration, other.acceleration)
            and _same_optional(self.jerk, other.jerk)
            and self.joint_names == other.joint_names
        )

    def __hash__(self) -> int:
        jerk = None if self.jerk is None else self.jerk.tobytes()
        return hash(
            (
                self.position.tobytes(),
                self.velocity.tobytes(),
                self.acceleration.tobytes(),
                jerk,
                self.joint_names,
            )
        )


def first_outside(positions: FloatArray, limits: JointLimits) -> tuple[int, int] | None:
    """``(waypoint, joint)`` of the first position outside its joint's position limits.

    ``positions`` has shape ``(K, J)``; "first" is in row order (waypoint, then joint).
    None when every position is within ``[lower, upper]``.
    """
    outside = (positions < limits.lower) | (positions > limits.upper)
    if not outside.any():
        return None
    k, j = (int(x) for x in np.argwhere(outside)[0])
    return k, j


def _same_optional(a: FloatArray | None, b: FloatArray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a, b))


@dataclass(frozen=True)
class LimitEntry:
    """The worst value of one quantity on one joint.

    Attributes
    ----------
    joint : str
        Joint name.
    quantity : Quantity
        Which quantity.
    ratio : float
        Worst ratio to the limit (see the module notes; > 1 is a violation).
    time : float
        Time of the worst value, s.
    value : float
        The worst value itself (signed), in the quantity's unit.
    limit : float
        The limit it is compared with (for position, the nearer bound).

    Examples
    --------
    >>> e = LimitEntry("gripper", Quantity.POSITION, ratio=0.625, time=1.0, value=0.9, limit=1.2)
    >>> round(e.margin, 6), e.describe()
    (0.3, '+0.9 rad, 0.3 rad inside max 1.2')
    >>> LimitEntry("elbow", Quantity.VELOCITY, 1.2, 0.5, -3.0, 2.5).describe()
    '-3 rad/s vs limit 2.5, 0.5 over'
    """

    joint: str
    quantity: Quantity
    ratio: float
    time: float
    value: float
    limit: float

    @property
    def margin(self) -> float:
        """How far the worst value stays inside its limit, in the quantity's unit.

        ``limit - |value|`` for velocity, acceleration and jerk; for position the distance
        from the value to the nearer bound. Negative when the limit is exceeded.
        """
        if self.quantity is Quantity.POSITION:
            distance = abs(self.value - self.limit)
            return distance if self.ratio <= 1.0 else -distance
        return self.limit - abs(self.value)

    def describe(self) -> str:
        """The worst value against its limit in words, e.g. ``+0.9 rad, 0.3 rad inside max
        1.2`` (position) or ``+2.45 rad/s vs limit 3`` (others; ``, 0.5 over`` when
        exceeded beyond :data:`DEFAULT_TOL`)."""
        unit = self.quantity.unit
        exceeded = self.ratio > 1.0 + DEFAULT_TOL
        margin = self.margin if exceeded else max(self.margin, 0.0)
        if self.quantity is Quantity.POSITION:
            # Inside the range the value is below the upper bound and above the lower one;
            # beyond it (even within tol) the other way round.
            upper = (self.value <= self.limit) != (self.ratio > 1.0)
            where = "beyond" if exceeded else "inside"
            bound = "max" if upper else "min"
            return (
                f"{self.value:+.4g} {unit}, {abs(margin):.4g} {unit} {where} {bound} "
                f"{self.limit:.4g}"
            )
        over = f", {-margin:.4g} over" if exceeded else ""
        return f"{self.value:+.4g} {unit} vs limit {self.limit:.4g}{over}"


@dataclass(frozen=True)
class LimitReport:
    """Result of :func:`check`: per joint and quantity the worst ratio to its limit.

    Attributes
    ----------
    entries : tuple of LimitEntry
        Joint-major, quantities in :class:`Quantity` order (jerk only if limited).
    tol : float
        Relative tolerance: a ratio ``<= 1 + tol`` is within the limit.
    """

    entries: tuple[LimitEntry, ...]
    tol: float = DEFAULT_TOL

    @property
    def violations(self) -> tuple[LimitEntry, ...]:
        """Entries with ``ratio > 1 + tol``, worst first."""
        bad = [e for e in self.entries if e.ratio > 1.0 + self.tol]
        return tuple(sorted(bad, key=lambda e: -e.ratio))

    @property
    def ok(self) -> bool:
        """True when no entry exceeds its limit (beyond ``tol``)."""
        return not self.violations

    def worst(self, quantity: Quantity | str | None = None) -> LimitEntry:
        """The entry with the largest ratio, over all quantities or the given one.

        Raises
        ------
        InvalidInput
            ``quantity`` is unknown or has no entries (jerk without a jerk limit).
        """
        entries = self.entries
        if quantity is not None:
            try:
                q = Quantity(quantity)
            except ValueError:
                raise InvalidInput(
                    f"quantity must be one of {[x.value for x in Quantity]}, got {quantity!r}"
                ) from None
            entries = tuple(e for e in entries if e.quantity is q)
            if not entries:
                raise InvalidInput(f"the report has no {q.value} entries (no {q.value} limit)")
        return max(entries, key=lambda e: e.ratio)

    def table(self) -> str:
        """A fixed-width table: one row per joint, one column per quantity (ratio @ time).

        Violations are marked with ``!``.
        """
        quantities = list(dict.fromkeys(e.quantity for e in self.entries))
        joints = list(dict.fromkeys(e.joint for e in self.entries))
        cell = {(e.joint, e.quantity): e for e in self.entries}
        width = max([5, *(len(j) for j in joints)])
        header = f"{'joint':<{width}}" + "".join(f"  {q.value:>23}" for q in quantities)
        lines = [header, "-" * len(header)]
        for joint in joints:
            row = f"{joint:<{width}}"
            for q in quantities:
                e = cell[(joint, q)]
                mark = "!" if e.ratio > 1.0 + self.tol else " "
                row += f"  {e.ratio:>9.4f}{mark} @ {e.time:>8.3f} s"
            lines.append(row)
        status = "ok" if self.ok else f"{len(self.violations)} limit(s) exceeded"
        w = self.worst() if self.entries else None
        if w is not None:
            status += (
                f"; worst {w.joint} {w.quantity.value} ratio {w.ratio:.4f} at t={w.time:.3f} s"
                f" ({w.describe()})"
            )
        lines.append(status)
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


@dataclass(frozen=True, eq=False)
class SegmentExtrema:
    """Per-segment, per-joint worst ratios of a trajectory (the raw material of :func:`check`).

    Arrays are ``(S, J)`` over the ``S = K - 1`` segments (zero-length ones have ratio from
    their single state). ``*_tau`` give the local time (s from the segment start) of the worst
    value, ``*_value`` the value there. ``jerk`` arrays are None without a jerk limit.
    """

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray | None
    position_tau: FloatArray
    velocity_tau: FloatArray
    acceleration_tau: FloatArray
    position_value: FloatArray
    velocity_value: FloatArray
    acceleration_value: FloatArray
    jerk_value: FloatArray

    def needed_stretch(self) -> FloatArray:
        """Per segment ``max over joints of max(r_v, sqrt(r_a), cbrt(r_j))``, shape ``(S,)``.

        A time scaling by ``s`` divides velocity by ``s``, acceleration by ``s²`` and jerk by
        ``s³``, so this is the factor a segment's duration needs (> 1: must stretch; < 1:
        has slack) if its coefficients scaled that way. Position is not included.
        """
        need = np.maximum(self.velocity, np.sqrt(self.acceleration))
        if self.jerk is not None:
            need = np.maximum(need, np.cbrt(self.jerk))
        return need.max(axis=1)


def _quadratic_roots(a: FloatArray, b: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Real roots of ``a x² + b x + c`` (numerically stable); nan/inf where absent."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = np.maximum(b * b - 4.0 * a * c, 0.0)
        q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
        return q / a, c / q


def _ratio(value: FloatArray, limit: FloatArray) -> FloatArray:
    """``|value| / limit``; inf where it overflows (a value that many times its limit is over
    it: no warning, the verdict stands)."""
    with np.errstate(over="ignore"):
        return np.asarray(np.abs(value) / limit)


def _candidates(roots: FloatArray, h: FloatArray) -> FloatArray:
    """Roots made usable as sample points: non-finite -> 0, clipped to [0, h]."""
    return np.clip(np.nan_to_num(roots, nan=0.0, posinf=0.0, neginf=0.0), 0.0, h)


def segment_extrema(traj: CubicHermite, limits: JointLimits) -> SegmentExtrema:
    """Exact per-segment worst ratios of ``traj`` against ``limits`` (vectorized).

    Parameters
    ----------
    traj : CubicHermite
        The trajectory.
    limits : JointLimits
        Limits with ``limits.n_joints == traj.n_joints`` (names must agree when both given).

    Returns
    -------
    SegmentExtrema

    Examples
    --------
    >>> from trajectory.hermite import CubicHermite
    >>> traj = CubicHermite([0, 1, 3], [[0.0], [1.0], [0.0]], [[0.0], [0.0], [0.0]])
    >>> ext = segment_extrema(traj, JointLimits([[-2, 2]], 1.0, 4.0))
    >>> ext.velocity[:, 0], ext.acceleration[:, 0]
    (array([1.5 , 0.75]), array([1.5  , 0.375]))
    >>> ext.needed_stretch()
    array([1.5 , 0.75])
    """
    _match_joints(traj, limits)
    coef = traj.coefficients()  # (S, 4, J)
    h = np.diff(traj.times)[:, None]  # (S, 1)
    c0, c1, c2, c3 = coef[:, 0], coef[:, 1], coef[:, 2], coef[:, 3]
    hh = np.broadcast_to(h, c0.shape)
    zeros = np.zeros_like(c0)

    # Position: ends and the roots of v = c1 + 2 c2 tau + 3 c3 tau².
    r1, r2 = _quadratic_roots(3.0 * c3, 2.0 * c2, c1)
    taus = np.stack([zeros, hh, _candidates(r1, hh), _candidates(r2, hh)], axis=-1)
    pos = c0[..., None] + taus * (c1[..., None] + taus * (c2[..., None] + taus * c3[..., None]))
    centre = 0.5 * limits.lower + 0.5 * limits.upper  # halves first: no overflow at ±1e308
    with np.errstate(over="ignore"):  # the span overflows at ±1e308, its halves underflow
        span = limits.upper - limits.lower  # at ±5e-324: each where the other cannot
    half = np.where(np.isfinite(span), 0.5 * span, 0.5 * limits.upper - 0.5 * limits.lower)
    pos_ratio_all = _ratio(pos - centre[None, :, None], half[None, :, None])
    ip = np.argmax(pos_ratio_all, axis=-1)[..., None]
    pos_ratio = np.take_along_axis(pos_ratio_all, ip, -1)[..., 0]
    pos_tau = np.take_along_axis(taus, ip, -1)[..., 0]
    pos_value = np.take_along_axis(pos, ip, -1)[..., 0]

    # Velocity: ends and the vertex tau = -c2 / (3 c3).
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        vertex = -c2 / (3.0 * c3)
    vtaus = np.stack([zeros, hh, _candidates(vertex, hh)], axis=-1)
    vel = c1[..., None] + vtaus * (2.0 * c2[..., None] + vtaus * 3.0 * c3[..., None])
    vel_ratio_all = _ratio(vel, limits.velocity[None, :, None])
    iv = np.argmax(vel_ratio_all, axis=-1)[..., None]
    vel_ratio = np.take_along_axis(vel_ratio_all, iv, -1)[..., 0]
    vel_tau = np.take_along_axis(vtaus, iv, -1)[..., 0]
    vel_value = np.take_along_axis(vel, iv, -1)[..., 0]

    # Acceleration: linear, ends only.
    a0 = 2.0 * c2
    a1 = 2.0 * c2 + 6.0 * c3 * hh
    use_end = np.abs(a1) > np.abs(a0)
    acc_value = np.where(use_end, a1, a0)
    acc_tau = np.where(use_end, hh, 0.0)
    acc_ratio = _ratio(acc_value, limits.acceleration[None, :])

    jerk_value = 6.0 * c3
    jerk_ratio = None
    if limits.jerk is not None:
        jerk_ratio = _ratio(jerk_value, limits.jerk[None, :])
    return SegmentExtrema(
        position=pos_ratio,
        velocity=vel_ratio,
        acceleration=acc_ratio,
        jerk=jerk_ratio,
        position_tau=pos_tau,
        velocity_tau=vel_tau,
        acceleration_tau=acc_tau,
        position_value=pos_value,
        velocity_value=vel_value,
        acceleration_value=acc_value,
        jerk_value=jerk_value,
    )


def _match_joints(traj: CubicHermite, limits: JointLimits) -> None:
    if not (callable(getattr(traj, "coefficients", None)) and hasattr(traj, "times")):
        hint = (
            "; refit it with traj.to_hermite(limits), which passes check() exactly"
            if callable(getattr(traj, "to_hermite", None))
            else ""
        )
        raise InvalidInput(
            f"traj must be a CubicHermite (times and coefficients() of cubic segments, "
            f"so the check can be exact), got {type(traj).__name__}{hint}"
        )
    if not isinstance(limits, JointLimits):
        raise InvalidInput(f"limits must be a JointLimits, got {type(limits).__name__}")
    if traj.n_joints != limits.n_joints:
        raise InvalidInput(
            f"the trajectory has {traj.n_joints} joints but limits has {limits.n_joints}"
        )
    if limits.joint_names is not None and tuple(limits.joint_names) != traj.joint_names:
        raise InvalidInput(
            f"joint names differ: trajectory {traj.joint_names} vs limits {limits.joint_names}"
        )


def check(traj: CubicHermite, limits: JointLimits, *, tol: float = DEFAULT_TOL) -> LimitReport:
    """Exact limit check of a cubic Hermite trajectory.

    Parameters
    ----------
    traj : CubicHermite
        The trajectory (anything exposing ``times`` and ``coefficients()`` like it).
    limits : JointLimits
        Joint limits; joint counts (and names, when the limits carry names) must agree.
    tol : float
        Relative tolerance for :attr:`LimitReport.ok` (default 1e-9).

    Returns
    -------
    LimitReport
        Per joint and quantity (jerk only if limited) the worst ratio, its time and value.

    Raises
    ------
    InvalidInput
        Joint count or names mismatch, ``tol`` negative or not finite, or ``traj`` not a
        piecewise cubic (a ``PathMotion`` from ``retime(mode="path")``: check
        ``motion.to_hermite(limits)``).

    Examples
    --------
    >>> from trajectory.hermite import CubicHermite
    >>> traj = CubicHermite([0, 1], [[0.0, 0.0], [1.0, -3.0]], [[0, 0], [0, 0]],
    ...                     joint_names=("a", "b"))
    >>> report = check(traj, JointLimits([[-1, 1], [-4, 4]], 2.0, 10.0))
    >>> report.ok, [(e.joint, e.quantity.value) for e in report.violations]
    (False, [('b', 'velocity'), ('b', 'acceleration')])
    >>> print(report)  # doctest: +NORMALIZE_WHITESPACE
    joint    position    velocity    acceleration
    ...
    """
    if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol >= 0):
        raise InvalidInput(f"tol must be a finite number >= 0, got {tol!r}")
    ext = segment_extrema(traj, limits)
    starts = traj.times[:-1]
    names = traj.joint_names
    entries: list[LimitEntry] = []
    lower, upper = limits.lower, limits.upper
    centre = 0.5 * (lower + upper)
    per_q: list[tuple[Quantity, FloatArray, FloatArray, FloatArray, FloatArray]] = [
        (Quantity.POSITION, ext.position, ext.position_tau, ext.position_value, upper),
        (Quantity.VELOCITY, ext.velocity, ext.velocity_tau, ext.velocity_value, limits.velocity),
        (
            Quantity.ACCELERATION,
            ext.acceleration,
            ext.acceleration_tau,
            ext.acceleration_value,
            limits.acceleration,
        ),
    ]
    if ext.jerk is not None and limits.jerk is not None:
        per_q.append(
            (Quantity.JERK, ext.jerk, np.zeros_like(ext.jerk), ext.jerk_value, limits.jerk)
        )
    worst = [(q, np.argmax(r, axis=0), r, tau, val, lim) for q, r, tau, val, lim in per_q]
    for j, name in enumerate(names):
        for q, arg, ratio, tau, value, lim in worst:
            k = int(arg[j])
            v = float(value[k, j])
            if q is Quantity.POSITION:
                limit = float(upper[j] if v >= centre[j] else lower[j])
            else:
                limit = float(lim[j])
            entries.append(
                LimitEntry(
                    joint=name,
                    quantity=q,
                    ratio=float(ratio[k, j]),
                    time=float(starts[k] + tau[k, j]),
                    value=v,
                    limit=limit,
                )
            )
    return LimitReport(tuple(entries), tol=float(tol))
