"""The benchmarks' stream table row (``benchmarks/_common.py``): lateness p99 from the
bounded sample set itself, never an array of every sample."""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks._common import stream_row
from drivers._samples import Samples
from drivers.stream_result import StreamResult
from tests._helpers import stream_result


class _Unmaterialised(Samples):
    """Samples that refuse to become an array (an hour at 200 Hz is 720 000 of them)."""

    def __array__(self, dtype: None = None, copy: bool | None = None) -> Any:
        raise AssertionError("the row materialised every lateness sample")


def _result(lateness: Samples) -> StreamResult:
    return stream_result(
        cpu_time=0.5,
        period_p50=0.01,
        period_p99=0.011,
        period_max=0.02,
        lateness=lateness,
        missed_deadlines=3,
        overruns=1,
    )


def test_the_row_takes_lateness_p99_from_the_sample_set() -> None:
    values = np.random.default_rng(3).exponential(2e-3, 5000)
    lateness = _Unmaterialised()
    for value in values:
        lateness.append(float(value))
    row = stream_row("pty", _result(lateness))
    late99 = float(row.split()[5])  # ms, 3 decimals: cycles, p50, p99, max, late99
    assert late99 == round(float(np.percentile(values, 99)) * 1e3, 3)


def test_no_lateness_samples_is_zero() -> None:
    assert float(stream_row("pty", _result(_Unmaterialised())).split()[5]) == 0.0
