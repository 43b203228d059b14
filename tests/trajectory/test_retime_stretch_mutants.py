"""The uniform stretch of :mod:`trajectory.retime.stretch`, pinned for mutation testing
(``tools/mutation.py retime_stretch``).

Oracles: closed forms of the rest-to-rest cubic ``q(t) = D (3 u² − 2 u³)``, ``u = t / T``:
peak velocity ``1.5 D / T`` (at ``T / 2``), peak acceleration ``6 D / T²`` (at both ends),
constant jerk ``−12 D / T³``; a uniform stretch by ``c`` divides them by ``c``, ``c²``, ``c³``
(and leaves positions alone), so the factor that brings every dynamic limit to 1 is
``max(r_v, sqrt(r_a), cbrt(r_j))`` of the ratios worked out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.hermite import CubicHermite
from trajectory.limits import JointLimits, check
from trajectory.retime.stretch import (
    binding,
    dynamic_ratio,
    stretch_until_ok,
    stretched,
    without_jerk,
)


def _rest_to_rest(distance: float = 1.0, duration: float = 1.0, t0: float = 0.0) -> CubicHermite:
    """One joint 'j', 0 → ``distance`` over ``[t0, t0 + duration]``, at rest at both ends."""
    return CubicHermite(
        [t0, t0 + duration], [[0.0], [distance]], [[0.0], [0.0]], joint_names=("j",)
    )


def _limits(vel: float, acc: float, jerk: float | None, pos: float = 2.0) -> JointLimits:
    return JointLimits([[-pos, pos]], vel, acc, jerk=jerk, joint_names=("j",))


# D = 1, T = 1: peak |v| = 1.5, |a| = 6, |j| = 12, position 1 of the half range `pos`.
@pytest.mark.parametrize(
    ("vel", "acc", "jerk", "need", "which"),
    [
        (1.0, 1.5, 12.0 / 27.0, 3.0, "jerk: cbrt(27)"),
        (1.0, 1.5, None, 2.0, "acceleration: sqrt(4)"),
        (1.0, 1.5, 1200.0, 2.0, "acceleration, jerk slack"),
        (0.75, 60.0, 1200.0, 2.0, "velocity: 1.5 / 0.75"),
        (5.0, 60.0, 1200.0, float(np.sqrt(0.1)), "all slack: sqrt(6 / 60) leads"),
        (5.0, 600.0, 12.0 * 8.0, 0.5, "all slack: cbrt(12 / 96) leads"),
        (15.0, 600.0, 12.0e3, 0.1, "all slack: velocity 1.5 / 15 leads"),
    ],
)
def test_dynamic_ratio_is_the_largest_of_the_root_ratios(vel, acc, jerk, need, which) -> None:
    got_need, got_pos = dynamic_ratio(_rest_to_rest(), _limits(vel, acc, jerk))
    assert got_need == pytest.approx(need, rel=1e-9), which
    assert got_pos == pytest.approx(0.5, rel=1e-9)  # |1 - 0| / 2


def test_dynamic_ratio_reports_the_position_ratio_even_when_it_is_small() -> None:
    _need, pos = dynamic_ratio(_rest_to_rest(distance=0.25), _limits(10.0, 100.0, None, pos=1.0))
    assert pos == pytest.approx(0.25, rel=1e-9)


def test_dynamic_ratio_takes_the_worst_joint() -> None:
    # joint a: 0 -> 1 (v 1.5, a 6); joint b: 0 -> 2 (v 3, a 12), limits v 1, a 100: need 3
    traj = CubicHermite([0.0, 1.0], [[0.0, 0.0], [1.0, 2.0]], np.zeros((2, 2)))
    limits = JointLimits([[-4.0, 4.0], [-4.0, 4.0]], 1.0, 100.0)
    need, pos = dynamic_ratio(traj, limits)
    assert need == pytest.approx(3.0, rel=1e-9)
    assert pos == pytest.approx(0.5, rel=1e-9)  # joint b: 2 / 4


def test_stretched_scales_times_about_the_start_and_divides_velocities() -> None:
    traj = CubicHermite(
        [2.0, 3.0, 5.0],
        [[0.0, 1.0], [1.0, 0.5], [2.0, 0.0]],
        [[0.0, 0.2], [1.5, -0.4], [0.0, 0.0]],
        joint_names=("a", "b"),
    )
    out = stretched(traj, 2.0)
    np.testing.assert_allclose(out.times, [2.0, 4.0, 8.0])
    np.testing.assert_allclose(out.positions, traj.positions)
    np.testing.assert_allclose(out.velocities, [[0.0, 0.1], [0.75, -0.2], [0.0, 0.0]])
    assert out.joint_names == ("a", "b")
    # the same path, velocity 1/c and acceleration 1/c² at matching times
    t = np.linspace(2.0, 5.0, 13)
    np.testing.assert_allclose(out.position(2.0 + 2.0 * (t - 2.0)), traj.position(t), atol=1e-12)
    np.testing.assert_allclose(out.velocity(2.0 + 2.0 * (t - 2.0)), traj.velocity(t) / 2.0)


@pytest.mark.parametrize(
    ("vel", "acc", "jerk", "need"),
    [
        (1.0, 1.5, 12.0 / 27.0, 3.0),  # jerk binds
        (1.0, 1.5, None, 2.0),  # acceleration binds
        (0.75, 60.0, None, 2.0),  # velocity binds
        (1.5 / 1.2, 60.0, None, 1.2),
    ],
)
def test_stretch_until_ok_stretches_by_the_needed_factor_and_no_more(vel, acc, jerk, need) -> None:
    t0 = 1.5
    traj = _rest_to_rest(t0=t0)
    limits = _limits(vel, acc, jerk)
    out = stretch_until_ok(traj, limits)
    assert check(out, limits).ok
    factor = (out.times[-1] - t0) / 1.0
    assert need <= factor <= need * (1.0 + 1e-7)
    assert out.times[0] == t0
    np.testing.assert_allclose(out.positions, traj.positions)
    assert out.joint_names == ("j",)


def test_a_factor_just_above_one_is_applied_and_then_holds() -> None:
    # velocity 1.5 against a limit 1.5 / (1 + 1e-8): a factor within the fine band
    limits = _limits(1.5 / (1.0 + 1e-8), 60.0, None)
    assert not check(_rest_to_rest(), limits, tol=0.0).ok
    out = stretch_until_ok(_rest_to_rest(), limits)
    assert check(out, limits, tol=0.0).ok
    assert 1.0 + 1e-8 <= out.times[-1] <= 1.0 + 2e-8


def test_a_feasible_trajectory_is_returned_as_it_is() -> None:
    traj = _rest_to_rest()
    assert stretch_until_ok(traj, _limits(5.0, 60.0, 1200.0)) is traj


def test_a_position_violation_alone_is_not_stretched() -> None:
    # the path leaves the range (1 of a half range 0.5), no dynamic limit binds: a stretch
    # cannot help, so the input comes back untouched (not compressed, not stretched)
    traj = _rest_to_rest()
    limits = _limits(5.0, 60.0, 1200.0, pos=0.5)
    assert not check(traj, limits).ok
    assert stretch_until_ok(traj, limits) is traj


def test_without_jerk_drops_only_the_jerk_limit() -> None:
    limits = JointLimits(
        [[-1.0, 2.0], [-3.0, 0.5]], [1.0, 2.0], [3.0, 4.0], jerk=[5.0, 6.0], joint_names=("a", "b")
    )
    out = without_jerk(limits)
    assert out.jerk is None
    np.testing.assert_array_equal(out.position, limits.position)
    np.testing.assert_array_equal(out.velocity, [1.0, 2.0])
    np.testing.assert_array_equal(out.acceleration, [3.0, 4.0])
    assert out.joint_names == ("a", "b")
    plain = JointLimits([[-1.0, 1.0]], 1.0, 1.0)
    assert without_jerk(plain) is plain


def test_binding_names_each_violation_worst_first() -> None:
    # joint a: 0 -> 1 (v 1.5 at t = 0.5, a 6 at t = 0); joint b: 0 -> 2 (v 3, a 12)
    traj = CubicHermite([0.0, 1.0], [[0.0, 0.0], [1.0, 2.0]], np.zeros((2, 2)))
    limits = JointLimits([[-4.0, 4.0], [-4.0, 4.0]], 2.0, 10.0, joint_names=("a", "b"))
    traj = CubicHermite(traj.times, traj.positions, traj.velocities, joint_names=("a", "b"))
    # b velocity 3 / 2 = 1.5, b acceleration 12 / 10 = 1.2; a is within (0.75, 0.6)
    assert binding(traj, limits) == ("b velocity at t=0.5", "b acceleration at t=0")
    assert binding(traj, JointLimits([[-4.0, 4.0]] * 2, 5.0, 50.0)) == ()
