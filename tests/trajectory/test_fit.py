"""Smooth replay of a recording: the deviation bound, the limits, and the reduction.

The oracle for the bound is direct: evaluate the result at every recorded sample time (mapped
by the reported time scale) and compare with the samples.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from trajectory.errors import InvalidInput
from trajectory.fit import RecordingFit, fit_recording
from trajectory.limits import JointLimits, check

LIMITS = JointLimits([[-1.0, 1.0], [-0.5, 2.0]], velocity=[2.0, 1.5], acceleration=6.0, jerk=60.0)


def deviation(fit: RecordingFit, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    # Where each sample is on the trajectory, rebuilt from the knots alone: between two
    # knots, time runs linearly (a lengthened or scaled segment keeps its shape).
    on_path = np.interp(t, t[fit.knots], fit.trajectory.times)
    assert np.allclose(on_path, fit.sample_times, rtol=0, atol=1e-12)
    return np.abs(fit.trajectory.position(on_path) - y).max(axis=0)


@st.composite
def recordings(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(min_value=2, max_value=60))
    steps = draw(hnp.arrays(float, n - 1, elements=st.floats(0.005, 0.2)))
    t = np.concatenate(([draw(st.floats(-5, 5))], steps)).cumsum()
    # Anything within the position limits, including jumps and samples on the bounds.
    unit = draw(hnp.arrays(float, (n, 2), elements=st.floats(0.0, 1.0)))
    y = LIMITS.lower + unit * (LIMITS.upper - LIMITS.lower)
    return t, y


#: Deviation tolerances the properties are checked at, rad.
TOLERANCES = st.floats(min_value=1e-4, max_value=0.05)
Recording = tuple[np.ndarray, np.ndarray]


@settings(max_examples=80, deadline=None)
@given(recordings(), TOLERANCES)
def test_deviation_bound_holds_for_any_recording_and_result_passes_check(
    recording: Recording, tolerance: float
) -> None:
    t, y = recording
    fit = fit_recording(t, y, tolerance, LIMITS)
    assert check(fit.trajectory, LIMITS).ok
    dev = deviation(fit, t, y)
    assert (dev <= tolerance * (1 + 1e-9) + 1e-12).all(), (dev, tolerance)
    assert np.allclose(fit.deviation, dev)
    assert fit.knots[0] == 0
    assert fit.knots[-1] == t.size - 1
    assert fit.time_scale >= 1.0


@settings(max_examples=40, deadline=None)
@given(recordings(), TOLERANCES)
def test_without_limits_the_timing_is_the_recordings(recording: Recording, tol: float) -> None:
    t, y = recording
    fit = fit_recording(t, y, [tol, 2 * tol])
    assert fit.time_scale == 1.0
    assert fit.stretched == 0
    assert np.array_equal(fit.trajectory.times, t[fit.knots])
    assert np.array_equal(fit.sample_times, t)
    assert (deviation(fit, t, y) <= np.array([1, 2]) * tol + 1e-12).all()


def test_smooth_noisy_recording_keeps_few_waypoints() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 20.0, 1 / 30)
    clean = np.column_stack([0.6 * np.sin(0.8 * t), 0.7 + 0.5 * np.cos(0.5 * t)])
    y = clean + rng.normal(0.0, 0.001, clean.shape)
    fit = fit_recording(t, y, 0.005, LIMITS)
    assert fit.knots.size < t.size / 10  # a 30 Hz recording of a slow motion
    assert fit.worst_deviation <= 0.005
    assert fit.time_scale == 1.0  # slow enough: the recording's timing is kept
    assert fit.reduction == t.size / fit.knots.size


def test_noise_does_not_cost_the_recordings_timing() -> None:
    # Noise of 0.002 rad against a tolerance of 0.005: the 2.5-sigma samples force knots
    # near them; the segments chosen must still keep the jerk limit at the recorded timing.
    rng = np.random.default_rng(14)
    t = np.arange(0.0, 30.0, 1 / 30)
    clean = np.column_stack([0.5 * np.sin(0.6 * t), 0.7 + 0.6 * np.sin(0.9 * t + 1)])
    y = clean + rng.normal(0.0, 0.002, clean.shape)
    fit = fit_recording(t, y, 0.005, LIMITS)
    assert fit.time_scale == 1.0
    assert fit.trajectory.duration < t[-1] - t[0] + 0.1  # a few segments lengthened at most
    assert check(fit.trajectory, LIMITS).ok
    assert (deviation(fit, t, y) <= 0.005 * (1 + 1e-9)).all()


def test_too_fast_recording_is_slowed_uniformly() -> None:
    t = np.linspace(0.0, 1.0, 31)
    y = np.column_stack([0.9 * np.sin(2 * np.pi * t), 0.5 + 0.0 * t])  # 5.7 rad/s peak
    fit = fit_recording(t, y, 0.002, LIMITS)
    assert fit.time_scale > 2.8  # at least the velocity ratio 5.65 / 2
    assert check(fit.trajectory, LIMITS).ok
    assert fit.trajectory.duration >= fit.time_scale * (1 - 1e-12)


def test_knots_hold_at_a_stop() -> None:
    t = np.arange(0.0, 4.0, 1 / 30)
    y = np.column_stack([np.where(t < 2, 0.5 * t / 2, 0.5), np.zeros_like(t)])
    fit = fit_recording(t, y, 0.001)
    assert fit.knots.size <= 8


@pytest.mark.parametrize(
    ("times", "samples", "tolerance", "words"),
    [
        ([0.0, 0.1, 0.1], [[0.0, 0.0]] * 3, 0.01, "strictly increasing"),
        ([0.0], [[0.0, 0.0]], 0.01, "at least 2 samples"),
        ([0.0, 1.0], [[0.0, 0.0]] * 2, 0.0, "tolerance must be positive"),
        ([0.0, 1.0], [[0.0, 0.0], [1.5, 0.0]], 0.01, "outside its position limits"),
        ([0.0, 1.0], [[0.0, 0.0, 0.0]] * 2, 0.01, "3 joint columns but limits has 2"),
    ],
)
def test_bad_input(times: list, samples: list, tolerance: float, words: str) -> None:
    with pytest.raises(InvalidInput, match=words):
        fit_recording(times, samples, tolerance, LIMITS)
