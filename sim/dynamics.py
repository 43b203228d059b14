"""Motor dynamics of a simulated servo: the profile generator and the closed-loop motor.

Profile generator (what the servo's firmware plans when a goal is written), in ticks:

* Velocity-based profile (Drive Mode bit 2 clear), from the e-Manual's table:
  Profile Velocity = 0 → **step** (the reference jumps to the goal); PV ≠ 0 and Profile
  Acceleration = 0 → **rectangle** (constant velocity PV); both ≠ 0 → **trapezoid**, or a
  **triangle** when the move is too short to reach PV. As the e-Manual describes, the
  plan starts from the present position and present velocity ("Velocity Override"), so a
  goal written mid-move blends without a jump in velocity (it brakes first if it must
  reverse). Profile Velocity is capped at the Velocity Limit.
* Time-based profile (Drive Mode bit 2 set): PV is the move time and PA the ramp time in
  ms (PA is clipped to PV/2, giving a triangle); PV = 0 → step. The plan starts from the
  present position at rest (the present velocity is not blended — a simplification; the
  e-Manual does not say how the firmware blends a time-based profile).
* Velocity mode: the velocity reference ramps to Goal Velocity at Profile Acceleration
  (0 = at once).

Closed loop (:class:`Motor`), in radians at the output shaft: a DC motor with the speed-torque
line ``τ = τ_stall · (u − ω/ω_0)`` where ``u`` is the PWM duty (±PWM Limit, scaled by
supply/nominal voltage) and ``ω_0`` the no-load speed. The position controller asks for
``J·(ω_n²·(p_ref − p) + 2ζω_n·(v_ref − v))`` plus friction compensation; the duty that
would give it is clipped, so large errors saturate at the motor's real torque and speed
(top speed = ``u_max · ω_0``). ``ω_n = 2π·bandwidth·sqrt(P gain / default P gain)``.
Friction is viscous plus Coulomb (stiction holds below the Coulomb torque). Present
Current is ``τ/k_t`` with ``k_t = τ_stall/I_stall`` — large while accelerating, small at
constant speed — and the winding heats by ``I²R`` through a first-order thermal model.

Default parameters per model (:meth:`MotorParams.for_model`, all overridable):

=============  ========  =========  ======  =========  ========  ========
model          ω_0       τ_stall    I_stall J (kg·m²)  bandwidth ζ
=============  ========  =========  ======  =========  ========  ========
XM430-W350     4.82 r/s  4.1 N·m    2.3 A   2.0e-3     8 Hz      0.9
XL430-W250     6.39 r/s  1.5 N·m    1.4 A   1.0e-3     7 Hz      0.9
XL330-M288     10.8 r/s  0.52 N·m   1.47 A  2.0e-4     10 Hz     0.9
XM540-W270     3.14 r/s  10.6 N·m   4.4 A   6.0e-3     6 Hz      0.9
XC430-W150     11.1 r/s  1.6 N·m    1.4 A   1.0e-3     7 Hz      0.9
XC330-M288     8.48 r/s  0.93 N·m   1.80 A  3.0e-4     10 Hz     0.9
XH430-W350     3.14 r/s  3.4 N·m    1.3 A   2.0e-3     8 Hz      0.9
XW540-T260     4.19 r/s  9.5 N·m    4.9 A   6.0e-3     6 Hz      0.9
=============  ========  =========  ======  =========  ========  ========

ω_0, τ_stall and I_stall are the e-Manual's figures at the recommended voltage (sources in
:mod:`drivers.dynamixel.models`); for every model the e-Manual gives only these, so ``J``,
the bandwidth and the damping of the new models are **estimates** scaled from the
XM430-W350's by size (the X540 case carries a heavier link, hence a larger ``J`` and a
lower bandwidth), not measurements.

``J`` is the output-side inertia of the gear train plus a light link (not datasheet
values; the datasheets give speed, torque and current only). The bandwidth and damping
are chosen so a default-gain step settles in roughly 0.2-0.3 s as X-series servos do;
they are estimates, not measurements. Integration is semi-implicit Euler with a fixed
1 ms step (``MotorParams.step``).

Examples
--------
>>> prof = velocity_based_profile(t0=0.0, p0=0.0, v0=0.0, goal=1000.0, vmax=500.0, amax=1000.0)
>>> prof.kind, round(prof.end_time, 3)   # trapezoid: 0.5 s ramps + 1.5 s cruise
(3, 2.5)
>>> [round(x, 3) for x in prof.state(2.5)]
[1000.0, 0.0, 0.0]
>>> velocity_based_profile(0.0, 0.0, 0.0, 100.0, math.inf, math.inf).kind   # step
0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

from drivers.dynamixel.control_table import ServoModel
from drivers.dynamixel.models import MODELS
from sim.errors import SimConfigError

__all__ = [
    "PROFILE_RECTANGLE",
    "PROFILE_STEP",
    "PROFILE_TRAPEZOID",
    "PROFILE_TRIANGLE",
    "Motor",
    "MotorParams",
    "Profile",
    "hold_profile",
    "time_based_profile",
    "velocity_based_profile",
    "velocity_profile",
]

#: Profile type codes as reported in Moving Status bits 4-5.
PROFILE_STEP = 0
PROFILE_RECTANGLE = 1
PROFILE_TRIANGLE = 2
PROFILE_TRAPEZOID = 3


class Profile:
    """A planned reference: piecewise-constant acceleration from ``(t0, p0, v_start)``.

    Immutable by contract (a servo replans by building a new one); a plain slotted class
    rather than a frozen dataclass because servos build one per goal write. Equal when
    all the parameters are.

    Parameters
    ----------
    t0 : float
        Start time, s.
    p0 : float
        Start position, ticks.
    v_start : float
        Velocity at ``t0`` (after any jump), ticks/s.
    phases : tuple of (duration, acceleration)
        Durations in s, accelerations in ticks/s².
    kind : int
        Profile type code (``PROFILE_*``).
    p_end, v_end : float
        State after the last phase; afterwards the reference moves at ``v_end``.

    Attributes
    ----------
    end_time : float
        ``t0`` plus the phases' durations, s.
    """

    __slots__ = ("end_time", "kind", "p0", "p_end", "phases", "t0", "v_end", "v_start")

    def __init__(
        self,
        t0: float,
        p0: float,
        v_start: float,
        phases: tuple[tuple[float, float], ...],
        kind: int,
        p_end: float,
        v_end: float,
    ) -> None:
        self.t0 = t0
        self.p0 = p0
        self.v_start = v_start
        self.phases = phases
        self.kind = kind
        self.p_end = p_end
        self.v_end = v_end
        self.end_time = t0 + sum([d for d, _ in phases])

    def _key(self) -> tuple[object, ...]:
        return (self.t0, self.p0, self.v_start, self.phases, self.kind, self.p_end, self.v_end)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Profile):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        t0, p0, v_start, phases, kind, p_end, v_end = self._key()
        return (
            f"Profile(t0={t0!r}, p0={p0!r}, v_start={v_start!r}, phases={phases!r}, "
            f"kind={kind!r}, p_end={p_end!r}, v_end={v_end!r})"
        )

    def done(self, t: float) -> bool:
        """Whether the profile has finished at time ``t``."""
        return t >= self.end_time

    def state(self, t: float) -> tuple[float, float, float]:
        """Reference ``(position, velocity, acceleration)`` at time ``t`` (ticks, /s, /s²)."""
        if t >= self.end_time:
            return self.p_end + self.v_end * (t - self.end_time), self.v_end, 0.0
        tau = t - self.t0
        if tau <= 0.0:
            return self.p0, self.v_start, 0.0
        p, v = self.p0, self.v_start
        for d, a in self.phases:
            if tau < d:
                return p + v * tau + 0.5 * a * tau * tau, v + a * tau, a
            p += v * d + 0.5 * a * d * d
            v += a * d
            tau -= d
        return self.p_end + self.v_end * tau, self.v_end, 0.0


def hold_profile(t0: float, p: float) -> Profile:
    """A reference that stays at ``p`` ticks (a step to where it already is)."""
    return Profile(t0, p, 0.0, (), PROFILE_STEP, p, 0.0)


def velocity_based_profile(
    t0: float, p0: float, v0: float, goal: float, vmax: float, amax: float
) -> Profile:
    """Plan a move to ``goal`` from ``(p0, v0)`` with ``|v| <= vmax`` and ``|a| <= amax``.

    ``vmax = inf`` gives a step, ``amax = inf`` a rectangle (the velocity jumps), both finite
    a time-optimal trapezoid or triangle. Units: ticks, ticks/s, ticks/s².
    """
    if not math.isfinite(vmax) or vmax <= 0.0:
        return Profile(t0, goal, 0.0, (), PROFILE_STEP, goal, 0.0)
    d = goal - p0
    if not math.isfinite(amax) or amax <= 0.0:
        if d == 0.0:
            return Profile(t0, goal, 0.0, (), PROFILE_RECTANGLE, goal, 0.0)
        s = 1.0 if d > 0 else -1.0
        return Profile(t0, p0, s * vmax, ((abs(d) / vmax, 0.0),), PROFILE_RECTANGLE, goal, 0.0)
    a = amax
    stop = v0 * abs(v0) / (2.0 * a)  # signed distance to brake to rest from v0
    if d == stop or (abs(d - stop) < 1e-12 and abs(v0) < 1e-9):
        if v0 == 0.0:
            return Profile(
                t0, goal, 0.0, (), PROFILE_STEP if d == 0 else PROFILE_TRIANGLE, goal, 0.0
            )
        return Profile(
            t0, p0, v0, ((abs(v0) / a, -math.copysign(a, v0)),), PROFILE_TRIANGLE, goal, 0.0
        )
    s = 1.0 if d > stop else -1.0
    vc = s * vmax
    t1 = abs(vc - v0) / a
    a1 = math.copysign(a, vc - v0) if vc != v0 else 0.0
    d1 = 0.5 * (v0 + vc) * t1
    t3 = vmax / a
    d3 = 0.5 * vc * t3
    dc = d - d1 - d3
    phases: tuple[tuple[float, float], ...]
    if s * dc >= 0.0:
        phases = ((t1, a1), (dc / vc, 0.0), (t3, -s * a))
        kind = PROFILE_TRAPEZOID
    else:
        vp = s * math.sqrt(max(0.0, a * s * d + 0.5 * v0 * v0))
        phases = ((abs(vp - v0) / a, s * a), (abs(vp) / a, -s * a))
        kind = PROFILE_TRIANGLE
    return Profile(t0, p0, v0, tuple(p for p in phases if p[0] > 0.0), kind, goal, 0.0)


def time_based_profile(t0: float, p0: float, goal: float, t_total: float, t_acc: float) -> Profile:
    """Plan a move to ``goal`` taking ``t_total`` s with ``t_acc`` s ramps (from rest)."""
    if t_total <= 0.0:
        return Profile(t0, goal, 0.0, (), PROFILE_STEP, goal, 0.0)
    d = goal - p0
    if t_acc <= 0.0:
        return Profile(t0, p0, d / t_total, ((t_total, 0.0),), PROFILE_RECTANGLE, goal, 0.0)
    kind = PROFILE_TRAPEZOID
    if t_acc >= 0.5 * t_total:
        t_acc = 0.5 * t_total
        kind = PROFILE_TRIANGLE
    vp = d / (t_total - t_acc)
    acc = vp / t_acc
    phases = ((t_acc, acc), (t_total - 2.0 * t_acc, 0.0), (t_acc, -acc))
    return Profile(t0, p0, 0.0, tuple(p for p in phases if p[0] > 0.0), kind, goal, 0.0)


def velocity_profile(t0: float, p0: float, v0: float, v_goal: float, amax: float) -> Profile:
    """Ramp the velocity reference from ``v0`` to ``v_goal`` (ticks/s) at ``amax``; then cruise."""
    if not math.isfinite(amax) or amax <= 0.0 or v0 == v_goal:
        return Profile(t0, p0, v_goal, (), PROFILE_STEP, p0, v_goal)
    t1 = abs(v_goal - v0) / amax
    a1 = math.copysign(amax, v_goal - v0)
    p_end = p0 + 0.5 * (v0 + v_goal) * t1
    return Profile(t0, p0, v0, ((t1, a1),), PROFILE_TRAPEZOID, p_end, v_goal)


@dataclass(frozen=True)
class MotorParams:
    """Physical parameters of one servo's motor and loop (SI units).

    Parameters
    ----------
    no_load_speed : float
        Output speed at full duty and nominal voltage with no load, rad/s.
    stall_torque : float
        Output torque at full duty, standing still, nominal voltage, N·m.
    stall_current : float
        Current at stall, A (sets the torque constant ``k_t = stall_torque/stall_current``).
    nominal_voltage : float
        Voltage the figures above refer to, V.
    supply_voltage : float
        Simulated supply voltage, V (scales the available duty).
    inertia : float
        Output-side inertia including a nominal load, kg·m².
    bandwidth : float
        Position-loop natural frequency at the default P gain, Hz.
    damping : float
        Position-loop damping ratio.
    velocity_bandwidth : float
        Velocity-loop bandwidth (velocity mode), Hz.
    viscous_friction : float
        N·m per rad/s.
    coulomb_friction : float
        N·m.
    thermal_resistance : float
        Winding-to-ambient thermal resistance, K/W.
    thermal_time_constant : float
        s.
    ambient_temperature : float
        °C.
    step : float
        Integration step, s.
    """

    no_load_speed: float
    stall_torque: float
    stall_current: float
    nominal_voltage: float
    supply_voltage: float
    inertia: float
    bandwidth: float = 8.0
    damping: float = 0.9
    velocity_bandwidth: float = 15.0
    viscous_friction: float = 0.02
    coulomb_friction: float = 0.05
    thermal_resistance: float = 5.0
    thermal_time_constant: float = 150.0
    ambient_temperature: float = 28.0
    step: float = 1e-3

    @classmethod
    def for_model(cls, model: ServoModel | str, **overrides: float) -> MotorParams:
        """Default parameters for ``model`` (see the module table); keywords override them.

        ``model`` is a :class:`~drivers.dynamixel.control_table.ServoModel` or its name.
        """
        if isinstance(model, str):
            if model not in MODELS:
                raise SimConfigError(f"unknown servo model {model!r}; known: {', '.join(MODELS)}")
            model = MODELS[model]
        table = {
            "XM430-W350": {"inertia": 2.0e-3, "bandwidth": 8.0},
            "XL430-W250": {"inertia": 1.0e-3, "bandwidth": 7.0},
            "XL330-M288": {"inertia": 2.0e-4, "bandwidth": 10.0},
            "XM540-W270": {"inertia": 6.0e-3, "bandwidth": 6.0},
            "XC430-W150": {"inertia": 1.0e-3, "bandwidth": 7.0},
            "XC330-M288": {"inertia": 3.0e-4, "bandwidth": 10.0},
            "XH430-W350": {"inertia": 2.0e-3, "bandwidth": 8.0},
            "XW540-T260": {"inertia": 6.0e-3, "bandwidth": 6.0},
        }.get(model.name, {"inertia": 1.0e-3, "bandwidth": 8.0})
        base = cls(
            no_load_speed=model.no_load_speed,
            stall_torque=model.stall_torque,
            stall_current=model.stall_current,
            nominal_voltage=model.nominal_voltage,
            supply_voltage=model.nominal_voltage,
            inertia=table["inertia"],
            bandwidth=table["bandwidth"],
            viscous_friction=0.01 * model.stall_torque / model.no_load_speed,
            coulomb_friction=0.001 * model.stall_torque,
        )
        return replace(base, **overrides) if overrides else base

    @cached_property
    def torque_constant(self) -> float:
        """N·m per A."""
        return self.stall_torque / self.stall_current

    @cached_property
    def winding_resistance(self) -> float:
        """Ω, from nominal voltage over stall current."""
        return self.nominal_voltage / self.stall_current


class Motor:
    """Mutable physical state of one servo's output shaft and winding.

    Attributes
    ----------
    position, velocity : float
        Output shaft angle (rad) and speed (rad/s), physical frame (no homing, no reverse).
    torque, current, duty : float
        Last motor torque (N·m), current (A) and duty (fraction of full).
    temperature : float
        Winding temperature, °C.
    blocked : bool
        The shaft is held by an external obstacle (a fault): it does not move.
    saturated : bool
        The last step asked for more duty than available.
    """

    __slots__ = (
        "blocked",
        "current",
        "duty",
        "params",
        "position",
        "saturated",
        "temperature",
        "torque",
        "velocity",
    )

    def __init__(self, params: MotorParams, position: float = 0.0) -> None:
        self.params = params
        self.position = float(position)
        self.velocity = 0.0
        self.torque = 0.0
        self.current = 0.0
        self.duty = 0.0
        self.temperature = params.ambient_temperature
        self.blocked = False
        self.saturated = False

    def step(
        self,
        dt: float,
        mode: int,
        target: float,
        target_velocity: float,
        wn: float,
        u_max: float,
        torque_limit: float,
    ) -> None:
        """Advance by ``dt`` seconds under one command.

        Parameters
        ----------
        dt : float
            Step, s.
        mode : int
            0 torque off (coast), 1 position loop, 2 velocity loop, 3 open-loop duty
            (``target`` is the duty), 4 torque command (``target`` is N·m).
        target, target_velocity : float
            Position reference (rad) and velocity reference (rad/s).
        wn : float
            Position-loop natural frequency, rad/s.
        u_max : float
            Largest duty magnitude available (PWM limit × supply/nominal voltage).
        torque_limit : float
            Largest torque magnitude allowed by a current limit, N·m (``inf`` for none).
        """
        p = self.params
        w = self.velocity
        w0 = p.no_load_speed
        ts = p.stall_torque
        fric = p.viscous_friction * w + (math.copysign(p.coulomb_friction, w) if w != 0.0 else 0.0)
        if mode == 0:
            tau = 0.0
            u = 0.0
            self.saturated = False
        else:
            if mode == 1:
                a_des = wn * wn * (target - self.position) + 2.0 * p.damping * wn * (
                    target_velocity - w
                )
                tau_des = p.inertia * a_des + fric
                u = tau_des / ts + w / w0
            elif mode == 2:
                kv = 2.0 * math.pi * p.velocity_bandwidth
                tau_des = p.inertia * kv * (target_velocity - w) + fric
                u = tau_des / ts + w / w0
            elif mode == 3:
                u = target
            else:
                u = target / ts + w / w0
            self.saturated = abs(u) > u_max
            if self.saturated:
                u = math.copysign(u_max, u)
            tau = ts * (u - w / w0)
            if abs(tau) > torque_limit:
                tau = math.copysign(torque_limit, tau)
                u = tau / ts + w / w0
        self.torque = tau
        self.duty = u
        self.current = tau / p.torque_constant
        if self.blocked:
            self.velocity = 0.0
        else:
            net = tau - fric
            if w == 0.0 and abs(tau) <= p.coulomb_friction:
                net = 0.0  # stiction
            w_new = w + net / p.inertia * dt
            if w != 0.0 and (w_new > 0.0) != (w > 0.0) and abs(tau) <= p.coulomb_friction:
                w_new = 0.0  # friction stops it, it does not reverse it
            self.velocity = w_new
            self.position += w_new * dt
        heat = self.current * self.current * p.winding_resistance
        t_eq = p.ambient_temperature + heat * p.thermal_resistance
        self.temperature += (t_eq - self.temperature) * min(1.0, dt / p.thermal_time_constant)
