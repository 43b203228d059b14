"""Two edges of :func:`trajectory.retime.stretch.stretch_until_ok` found by mutation testing
(``tools/mutation.py retime``), after ``test_retime_stretch_mutants.py``.

Oracles: the rest-to-rest cubic ``0 → 1`` over one second (peak velocity 1.5) and the
documented margins of :mod:`trajectory.retime.tuning`.
"""

from __future__ import annotations

from trajectory.hermite import CubicHermite
from trajectory.limits import JointLimits, Quantity, check
from trajectory.retime import tuning
from trajectory.retime.stretch import stretch_until_ok


def _rest_to_rest() -> CubicHermite:
    return CubicHermite([0.0, 1.0], [[0.0], [1.0]], [[0.0], [0.0]], joint_names=("j",))


def test_exactly_at_a_dynamic_limit_and_outside_the_range_is_returned_as_it_is() -> None:
    # the velocity limit is the check's own peak value (ratio exactly 1), and the position
    # leaves the range: nothing to stretch, and a stretch cannot fix the position
    traj = _rest_to_rest()
    loose = JointLimits([[-0.5, 0.5]], 10.0, 60.0, joint_names=("j",))
    peak = check(traj, loose).worst(Quantity.VELOCITY).value
    limits = JointLimits([[-0.5, 0.5]], abs(peak), 60.0, joint_names=("j",))
    report = check(traj, limits)
    assert report.worst(Quantity.VELOCITY).ratio == 1.0
    assert not report.ok
    assert stretch_until_ok(traj, limits) is traj


def test_a_factor_within_the_fine_band_is_applied_with_the_fine_margin() -> None:
    # need = 1 + 1e-8 (< 1 + STRETCH_FINE_BELOW): the stretch overshoots it by the fine
    # margin only, far less than the coarse one
    need = 1.0 + 1e-8
    limits = JointLimits([[-2.0, 2.0]], 1.5 / need, 60.0, joint_names=("j",))
    out = stretch_until_ok(_rest_to_rest(), limits)
    assert check(out, limits, tol=0.0).ok
    overshoot = out.times[-1] / need - 1.0
    assert overshoot < 0.1 * tuning.STRETCH_MARGIN
    assert tuning.STRETCH_MARGIN_FINE < 0.1 * tuning.STRETCH_MARGIN  # the two bands differ


def test_a_factor_outside_the_fine_band_is_applied_with_the_coarse_margin() -> None:
    # need = 2 (velocity 1.5 against 0.75): the stretch overshoots it by the coarse margin,
    # the room for rounding in the check's extrema
    limits = JointLimits([[-2.0, 2.0]], 0.75, 60.0, joint_names=("j",))
    out = stretch_until_ok(_rest_to_rest(), limits)
    overshoot = out.times[-1] / 2.0 - 1.0
    assert 0.5 * tuning.STRETCH_MARGIN < overshoot < 2.0 * tuning.STRETCH_MARGIN
