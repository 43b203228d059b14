"""The knot search of trajectory.fit against an exhaustive shortest path.

Oracle: every pair of samples ``i < j`` is tried as a segment, with no look-ahead bound: the
Hermite basis functions written out here (not the search's power basis or its coefficient
bounds) give the segment at every inner sample, the limits are checked at the closed-form
extrema of a cubic (velocity at the ends or where the acceleration is zero, acceleration at
the ends, constant jerk), and a shortest path over those segments with the module's costs
(1 a segment, ``N`` for adjacent samples beyond the limits) gives the fewest knots. The fit
must need exactly that many: the search skips no segment that could shorten the path.

The recordings are slow motions with plateaus and little noise against the tolerance, so
that many feasible segments are much longer than any fixed look-ahead would be.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from trajectory.fit import _smoothed, fit_recording
from trajectory.limits import JointLimits

#: Position limits far from every sample, so rule 3 never adds a knot to the search's path.
LIMITS = JointLimits(
    [[-10.0, 10.0], [-10.0, 10.0]], velocity=[1.0, 0.8], acceleration=2.0, jerk=[8.0, 6.0]
)


def within_limits(
    h: np.ndarray,
    p0: np.ndarray,
    v0: np.ndarray,
    p1: np.ndarray,
    v1: np.ndarray,
    limits: JointLimits,
) -> np.ndarray:
    """Per segment (rows), whether velocity, acceleration and jerk keep *limits*."""
    # second derivative in s = tau / h of the Hermite form, at s = 0 and s = 1
    d2_0 = -6 * p0 - 4 * h * v0 + 6 * p1 - 2 * h * v1
    d2_1 = 6 * p0 + 2 * h * v0 - 6 * p1 + 4 * h * v1
    d3 = 12 * p0 + 6 * h * v0 - 12 * p1 + 6 * h * v1
    speed = np.maximum(np.abs(v0), np.abs(v1))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = d2_0 / (d2_0 - d2_1)  # where the acceleration is zero
    s = np.where(np.isfinite(s) & (s > 0) & (s < 1), s, 0.0)
    d1 = (
        (6 * s * s - 6 * s) * p0
        + (3 * s * s - 4 * s + 1) * h * v0
        + (6 * s - 6 * s * s) * p1
        + (3 * s * s - 2 * s) * h * v1
    )
    speed = np.maximum(speed, np.abs(d1) / h)
    acc = np.maximum(np.abs(d2_0), np.abs(d2_1)) / h**2
    ok = (speed <= limits.velocity) & (acc <= limits.acceleration)
    ok &= np.abs(d3) / h**3 <= limits.jerk
    return ok.all(axis=1)


def fewest_knots(t: np.ndarray, y: np.ndarray, tol: np.ndarray, limits: JointLimits | None) -> int:
    pos, vel = _smoothed(t, y, tol)
    n = t.size
    cost = np.full(n, np.inf)
    cost[0] = 0.0
    for i in range(n - 1):
        j = np.arange(i + 1, n)
        h = (t[j] - t[i])[:, None]  # (E, 1): one row per end
        s = (t[None, j] - t[i]) / h  # (E, E): each later sample in the segment's unit time
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = 3 * s**2 - 2 * s**3, s**3 - s**2
        value = (
            h00[..., None] * pos[i]
            + (h10 * h)[..., None] * vel[i]
            + h01[..., None] * pos[j][:, None]
            + (h11 * h)[..., None] * vel[j][:, None]
        )  # (E, E, J): end, sample
        inside = j[None, :] < j[:, None]
        near = (np.abs(value - y[None, j]) <= tol).all(axis=2) | ~inside
        ok = near.all(axis=1)
        step = np.where(ok, 1.0, np.inf)
        if limits is not None:
            fine = within_limits(h, pos[i], vel[i], pos[j], vel[j], limits)
            step = np.where(fine, step, np.inf)
            if not fine[0]:
                step[0] = n  # adjacent samples beyond the limits: allowed at a cost
        cost[j] = np.minimum(cost[j], cost[i] + step)
    # a path's cost is segments + (n - 1) per forced one, and it has fewer than n segments
    forced = int(cost[-1] // n)
    return int(cost[-1] - forced * (n - 1)) + 1


@st.composite
def slow_recordings(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    n = draw(st.integers(min_value=2, max_value=110))
    rate = draw(st.sampled_from([30.0, 60.0, 100.0]))
    jitter = draw(hnp.arrays(float, n - 1, elements=st.floats(0.8, 1.2)))
    t = np.concatenate(([0.0], jitter / rate)).cumsum()
    freq = draw(hnp.arrays(float, 2, elements=st.floats(0.02, 0.6)))
    amp = draw(hnp.arrays(float, 2, elements=st.floats(0.0, 0.5)))
    y = amp * np.sin(2 * np.pi * freq * t[:, None] + np.array([0.3, 1.7]))
    hold = draw(st.tuples(st.integers(0, n), st.integers(0, n)))
    a, b = min(hold), max(hold)
    if a < b:  # a pause: the recording holds still (a stop in a pick-and-place demo)
        y[a:b] = y[a]
    noise = draw(st.floats(0.0, 0.003))
    seed = draw(st.integers(0, 2**32 - 1))
    return t, y + np.random.default_rng(seed).normal(0.0, noise, y.shape)


def drifting(seed: int, most: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """A slow 60 Hz motion with slowly drifting sensor noise (low-passed, 0.1 s)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(60, most))
    t = np.arange(n) / 60.0
    freq, amp = rng.uniform(0.02, 0.3, 2), rng.uniform(0, 0.4, 2)
    y = amp * np.sin(2 * np.pi * freq * t[:, None] + np.array([0.3, 1.7]))
    white = rng.normal(0, 1, y.shape)
    drift = np.zeros_like(white)
    for k in range(1, n):
        drift[k] = np.exp(-1 / 6) * drift[k - 1] + white[k]
    y += drift * 0.002 / drift.std() * rng.uniform(0, 1) + rng.normal(0, 0.0005, y.shape)
    return t, y


def _line(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / 30.0
    return t, np.column_stack([0.3 * t, -0.2 * t])


@settings(max_examples=40, deadline=None)
@given(
    st.one_of(slow_recordings(), st.integers(0, 2**32 - 1).map(lambda seed: drifting(seed, 130))),
    st.floats(min_value=2e-3, max_value=0.02),
    st.booleans(),
)
@example(_line(100), 1e-3, False)  # one segment of 100 samples
def test_knot_count_is_the_exhaustive_shortest_path(
    recording: tuple[np.ndarray, np.ndarray], tolerance: float, with_limits: bool
) -> None:
    t, y = recording
    tol = np.array([tolerance, 2 * tolerance])
    limits = LIMITS if with_limits else None
    fit = fit_recording(t, y, tol, limits)
    assert fit.knots.size == fewest_knots(t, y, tol, limits)
    dev = np.abs(fit.trajectory.position(fit.sample_times) - y).max(axis=0)
    assert (dev <= tol * (1 + 1e-9) + 1e-12).all(), (dev, tol)


@pytest.mark.parametrize("seed", [3, 5, 12, 18])
def test_segments_past_infeasible_ends_are_found(seed: int) -> None:
    # Recordings on which a search that looks further ahead only while the farthest end it
    # tried is still within the tolerance (32 samples, then doubled) needs one knot more:
    # the best segment is longer than 32 samples but its 32nd end is not feasible.
    t, y = drifting(seed)
    tol = np.array([0.005, 0.005])
    fit = fit_recording(t, y, tol)
    assert fit.knots.size == fewest_knots(t, y, tol, None)
    assert np.diff(fit.knots).max() > 33


def test_long_segments_are_found() -> None:
    # A straight line sampled 200 times: one segment through all of it.
    t = np.linspace(0.0, 4.0, 200)
    y = np.column_stack([0.3 * t, -0.2 * t])
    fit = fit_recording(t, y, 1e-3)
    assert fit.knots.tolist() == [0, 199]
