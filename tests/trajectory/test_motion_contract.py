"""One contract for every :class:`~trajectory.Motion` the project hands out.

Every implementation (CubicHermite from ``plan``, the knots-mode and path-mode results of
``retime`` with and without a jerk limit, PathMotion's refit, the braking motion and the
splice blends of ``trajectory.blends``, and the streamer's ``TimelineMotion`` that plays
them) is checked against oracles that do not use its own derivative code:

- velocity, acceleration and jerk agree with central finite differences of the order below
  (at times away from the motion's breakpoints, where the derivatives are smooth);
- position agrees with the integral of velocity over the whole motion, breakpoints included
  (trapezoid rule on a fine grid);
- where a motion claims the limits (everything but the hand-made Hermite), velocity and
  acceleration from finite differences of dense positions stay within them;
- a scalar time gives ``(J,)`` and the same numbers as the same time inside an array,
  ``(M,)`` gives ``(M, J)``;
- outside ``[start_time, end_time]`` every order holds its end value;
- the per-tick sampler gives the motion's own values for non-decreasing times (and after a
  step back).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import trajectory as tj
from drivers._run import Timeline, TimelineMotion
from trajectory.blends import Braking, splice

LIMITS = tj.JointLimits(
    [[-2.0, 2.0], [-2.0, 2.0], [-2.0, 2.0]], [1.5, 2.0, 2.5], [4.0, 6.0, 8.0], jerk=[40, 60, 80]
)
WAYPOINTS = np.array(
    [[0.0, 0.0, 0.0], [1.0, -0.5, 0.3], [0.2, 0.8, -1.0], [1.2, 0.1, 0.5], [0.0, 0.0, 0.0]]
)
NO_JERK = tj.JointLimits(LIMITS.position, LIMITS.velocity, LIMITS.acceleration)


def _planned() -> tj.CubicHermite:
    return tj.plan(WAYPOINTS, LIMITS, tangents="c2")


def _moving_ends() -> tj.CubicHermite:
    """Non-zero end velocities and a zero-length segment (a repeated waypoint)."""
    times = [0.5, 1.0, 1.0, 2.2, 3.0]
    p = [[0.0, 1.0], [0.4, 0.2], [0.4, 0.2], [-0.3, 0.9], [0.1, -0.4]]
    v = [[0.7, -0.2], [0.1, 0.3], [0.1, 0.3], [-0.4, 0.0], [0.9, 0.5]]
    return tj.CubicHermite(times, p, v)


def _compact() -> tj.Motion:
    """The run-log reference form (knots only, evaluated per block) of the moving-ends motion."""
    from trajectory.hermite_compact import CompactHermite

    m = _moving_ends()
    return CompactHermite(m.times, m.positions, m.velocities)


def _braking() -> tj.CubicHermite:
    """Braking at t0 = 2 where joint 0 would overrun its limit (it brakes harder)."""
    braking = Braking.of(np.array([1.9, 0.0, -0.5]), np.array([1.2, -1.9, 0.4]), NO_JERK)
    motion = braking.motion(2.0)
    assert motion is not None
    assert motion.n_segments >= 2  # two braking times: two segments
    return motion


def _blend() -> tj.Motion:
    """The cubic blend :func:`splice` joins a moving state onto a new trajectory with."""
    segments, _ = splice(
        _planned(), 1.0, np.array([0.3, -0.2, 0.1]), np.array([0.4, 0.3, -0.2]), NO_JERK
    )
    assert len(segments) == 2
    return segments[0].motion


def _timeline(p: list[float], v: list[float]) -> TimelineMotion:
    """The streamer's timeline: a constant-velocity move into the state ``(p, v)`` at t = 1,
    spliced there onto the planned trajectory (as ``Streamer.replace`` does)."""
    pe, ve = np.array(p), np.array(v)
    first = tj.CubicHermite([0.0, 1.0], [pe - ve, pe], [ve, ve])
    timeline = Timeline()
    timeline.append(first, 0.0)
    segments, _ = splice(_planned(), 1.0, pe, ve, NO_JERK)
    timeline.splice(1.0)
    timeline.extend(segments)
    return TimelineMotion(timeline, 0.0, first.joint_names)


def _timeline_blend() -> TimelineMotion:
    motion = _timeline([0.3, -0.2, 0.1], [0.4, 0.3, -0.2])
    assert len(motion._timeline.pieces) == 3  # the first move, the blend, the new one
    return motion


def _timeline_brake_then_plan() -> TimelineMotion:
    """A state no cubic blend can join: braking, a planned move, then the new trajectory."""
    motion = _timeline([1.6, -1.6, 1.6], [1.5, -2.0, 2.5])
    assert len(motion._timeline.pieces) == 4  # the first move, braking, planned move, new one
    return motion


def _knots() -> tj.Motion:
    return tj.retime(_planned(), LIMITS, "knots").trajectory


def _path() -> tj.Motion:
    return tj.retime(_planned(), LIMITS, "path", jerk=False, gridpoints=80).trajectory


def _path_jerk() -> tj.Motion:
    return tj.retime(_planned(), LIMITS, "path", gridpoints=40).trajectory


def _path_moving_ends() -> tj.Motion:
    return tj.retime(
        _planned(), NO_JERK, "path", gridpoints=60, start_speed=0.3, end_speed=0.2
    ).trajectory


def _refit() -> tj.Motion:
    motion = tj.retime(_planned(), LIMITS, "path", jerk=False, gridpoints=80).trajectory
    assert isinstance(motion, tj.PathMotion)
    return motion.to_hermite(NO_JERK)


MOTIONS: dict[str, Callable[[], tj.Motion]] = {
    "plan": _planned,
    "hermite-moving-ends": _moving_ends,
    "compact-hermite": _compact,
    "braking": _braking,
    "splice-blend": _blend,
    "timeline-blend": _timeline_blend,
    "timeline-brake-then-plan": _timeline_brake_then_plan,
    "retime-knots": _knots,
    "retime-path": _path,
    "retime-path-jerk": _path_jerk,
    "retime-path-moving-ends": _path_moving_ends,
    "path-refit": _refit,
}


def breakpoints(m: object) -> np.ndarray:
    """Times where a derivative of ``m`` may jump (knots, grid times, timeline joins)."""
    if isinstance(m, tj.CubicHermite) or type(m).__name__ == "CompactHermite":
        return np.asarray(m.times)  # type: ignore[attr-defined]
    if isinstance(m, tj.PathMotion):
        return np.asarray(m.grid_times)
    assert isinstance(m, TimelineMotion)
    out = []
    for piece in m._timeline.pieces:
        out += [piece.begin, piece.end, *(breakpoints(piece.motion) + piece.shift)]
    return np.asarray(out)


@pytest.fixture(scope="module", params=sorted(MOTIONS))
def motion(request: pytest.FixtureRequest) -> tj.Motion:
    m = MOTIONS[request.param]()
    assert isinstance(m, tj.Motion)
    assert m.duration > 0
    return m


def smooth_times(m: tj.Motion, h: float, n: int = 400) -> np.ndarray:
    """``n`` seeded times inside the motion, each at least ``10 h`` from every breakpoint."""
    rng = np.random.default_rng(7)
    t = rng.uniform(m.start_time, m.end_time, 4 * n)
    gap = np.min(np.abs(t[:, None] - breakpoints(m)[None, :]), axis=1)
    keep = t[gap > 10 * h][:n]
    assert keep.size >= n // 2, "too few smooth sample times"
    return np.sort(keep)


def _scale(values: np.ndarray) -> float:
    return float(np.max(np.abs(values))) + 1.0


@pytest.mark.parametrize("order", [1, 2, 3])
def test_each_derivative_is_the_finite_difference_of_the_order_below(
    motion: tj.Motion, order: int
) -> None:
    h = 1e-5 * motion.duration
    t = smooth_times(motion, h)
    below_plus = motion.evaluate(t + h, order - 1)
    below_minus = motion.evaluate(t - h, order - 1)
    fd = (below_plus - below_minus) / (2 * h)
    got = motion.evaluate(t, order)
    # the error of a central difference is h²/6 times the next derivative; far below this
    tol = 1e-5 * _scale(got)
    np.testing.assert_allclose(got, fd, rtol=0, atol=tol)
    named = (motion.velocity, motion.acceleration, motion.jerk)[order - 1]
    np.testing.assert_array_equal(named(t), got)


def test_position_is_the_integral_of_velocity(motion: tj.Motion) -> None:
    """Over the whole motion, breakpoints included (velocity is continuous; a kink only adds
    O(step² × acceleration jump) to the trapezoid rule): a wrong velocity anywhere shows."""
    t = np.linspace(motion.start_time, motion.end_time, 40001)
    p = motion.position(t)
    v = motion.velocity(t)
    dt = np.diff(t)[:, None]
    integral = np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, axis=0)
    np.testing.assert_allclose(p[1:] - p[0], integral, rtol=0, atol=1e-6 * _scale(p))


def test_shapes_and_scalar_calls_match_the_vector_call(motion: tj.Motion) -> None:
    n_j = motion.n_joints
    assert len(motion.joint_names) == n_j
    assert motion.end_time - motion.start_time == pytest.approx(motion.duration, abs=1e-12)
    t = np.linspace(motion.start_time, motion.end_time, 13)
    for order in range(4):
        vec = motion.evaluate(t, order)
        assert vec.shape == (t.size, n_j)
        assert motion.evaluate(t[:1], order).shape == (1, n_j)
        for i in (0, 5, 12):
            scalar = motion.evaluate(float(t[i]), order)
            assert scalar.shape == (n_j,)
            np.testing.assert_allclose(scalar, vec[i], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(
                motion.evaluate(np.float64(t[i]), order), scalar, rtol=0, atol=0
            )
    assert motion.position(t).shape == motion.velocity(t).shape == (t.size, n_j)


def test_outside_the_time_range_every_order_holds_its_end_value(motion: tj.Motion) -> None:
    before = [motion.start_time - 5.0, motion.start_time - 1e-9]
    after = [motion.end_time + 1e-9, motion.end_time + 5.0]
    for order in range(4):
        start = motion.evaluate(motion.start_time, order)
        end = motion.evaluate(motion.end_time, order)
        tol = 1e-12 * _scale(start)  # the vector path may round differently
        for t in before:
            np.testing.assert_allclose(motion.evaluate(t, order), start, rtol=0, atol=tol)
        for t in after:
            np.testing.assert_allclose(motion.evaluate(t, order), end, rtol=0, atol=tol)
        np.testing.assert_allclose(
            motion.evaluate(np.array(before), order), [start, start], rtol=0, atol=tol
        )
        np.testing.assert_allclose(
            motion.evaluate(np.array(after), order), [end, end], rtol=0, atol=tol
        )


def test_the_sampler_gives_the_motions_values(motion: tj.Motion) -> None:
    t = np.linspace(motion.start_time - 0.5, motion.end_time + 0.5, 301)
    times = [*t.tolist(), float(t[150]), *t[150:].tolist()]  # one step back, then on
    sampler = motion.sampler()
    for ti in times:
        p, v, a = sampler.state(ti)
        np.testing.assert_allclose(p, motion.position(ti), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(v, motion.velocity(ti), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(a, motion.acceleration(ti), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(sampler.position(ti), p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sampler.velocity(ti), v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sampler.acceleration(ti), a, rtol=0, atol=1e-9)


def test_every_retimed_and_blended_motion_is_within_the_limits_by_finite_differences(
    motion: tj.Motion, request: pytest.FixtureRequest
) -> None:
    """The limit claim with an oracle independent of the motion's derivative code:
    velocity and acceleration from finite differences of dense positions."""
    name = request.node.callspec.params["motion"]
    if name in ("hermite-moving-ends", "compact-hermite"):
        return  # made by hand, not to respect the limits
    # The jerk-limited path NLP is verified on 65 samples per grid interval, not exactly:
    # it may exceed a limit by a few 1e-6 between them.
    tol = 1e-5 if name == "retime-path-jerk" else 1e-6
    t = np.linspace(motion.start_time, motion.end_time, 20001)
    p = motion.position(t)
    dt = t[1] - t[0]
    v = np.diff(p, axis=0) / dt
    a = np.diff(p, n=2, axis=0) / dt**2
    # a difference quotient is a mean of the derivative over its stencil: never above the max
    assert np.all(np.abs(v) <= LIMITS.velocity * (1 + tol)), np.abs(v).max(axis=0)
    assert np.all(np.abs(a) <= LIMITS.acceleration * (1 + 1e-4)), np.abs(a).max(axis=0)
