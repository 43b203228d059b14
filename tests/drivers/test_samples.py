"""drivers._samples.Samples: numpy's order statistics, exactly, in bounded memory.

Oracle: numpy.percentile / numpy.median / max over the same samples kept in a list.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import _samples
from drivers._samples import Samples

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
# few distinct values (a virtual clock's periods), or arbitrary ones (a wall clock's)
samples = st.one_of(
    st.lists(st.sampled_from([0.005, 0.0050000000000001, 0.0049999999999999, 0.0]), min_size=1),
    st.lists(finite, min_size=1, max_size=300),
)


def filled(values: list[float]) -> Samples:
    s = Samples()
    for x in values:
        s.append(x)
    return s


@settings(max_examples=300, deadline=None)
@given(samples, st.sampled_from([0.0, 1.0, 25.0, 50.0, 90.0, 99.0, 99.9, 100.0]))
def test_percentile_median_max_are_numpys(values: list[float], q: float) -> None:
    s = filled(values)
    assert s.size == len(values)
    assert s.percentile(q) == float(np.percentile(values, q))
    assert s.median() == float(np.median(values))
    assert s.max() == max(values)
    np.testing.assert_array_equal(np.asarray(s), np.sort(values))


@settings(max_examples=50, deadline=None)
@given(st.lists(finite, min_size=1, max_size=60), st.integers(1, 7), st.integers(2, 40))
def test_across_buffer_spills_and_the_raw_fallback(
    values: list[float], buffer: int, max_distinct: int
) -> None:
    # tiny buffer and distinct-value cap: every path (merge, raw blocks) runs
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_samples, "BUFFER", buffer)
        mp.setattr(_samples, "MAX_DISTINCT", max_distinct)
        s = filled(values * 3)
    for q in (50.0, 99.0):
        assert s.percentile(q) == float(np.percentile(values * 3, q))
    assert s.median() == float(np.median(values * 3))
    assert s.size == 3 * len(values)


def test_mapped_is_the_function_of_every_sample() -> None:
    values = [0.0051, 0.0049, 0.005, 0.0052, 0.0049]
    err = filled(values).mapped(lambda p: np.abs(p - 0.005))
    oracle = np.abs(np.asarray(values) - 0.005)
    assert err.percentile(99) == float(np.percentile(oracle, 99))
    assert err.max() == float(oracle.max())


def test_empty_and_nan_are_refused() -> None:
    s = Samples()
    for ask in (s.max, s.median, lambda: s.percentile(50)):
        with pytest.raises(ValueError, match="no samples"):
            ask()
    with pytest.raises(ValueError, match="NaN"):
        s.append(float("nan"))


def test_repeating_values_take_bounded_memory() -> None:
    # a virtual clock's periods: a handful of distinct floats, however many cycles
    period = 1 / 200
    deadlines = np.cumsum(np.full(400_000, period))
    steps = np.diff(deadlines)
    assert np.unique(steps).size < 200
    tracemalloc.start()
    try:
        s = filled(steps.tolist()[:1000])
        before = tracemalloc.get_traced_memory()[0]
        for x in steps.tolist():
            s.append(x)
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 50_000, f"{grown} bytes for {steps.size} samples"
    assert s.percentile(99) == float(np.percentile(np.r_[steps[:1000], steps], 99))


def test_numpy_max_of_samples_is_their_largest() -> None:
    s = Samples()
    for v in (0.25, 3.0, -1.0, 3.0):
        s.append(v)
    assert np.max(s) == 3.0
    assert np.max(s, axis=0) == 3.0
    assert float(np.amax(s)) == 3.0
