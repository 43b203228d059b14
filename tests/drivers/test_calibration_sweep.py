"""The sweep's handling of reads that fail: transient errors are skipped until ``patience``
runs out, a lost port ends it at once.

Oracle: a scripted reader that fails on chosen calls (its own count), on a virtual clock.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.calibration import sweep
from drivers.errors import BusTimeout, CorruptPacket, PortError, UnexpectedStatus
from sim.clock import VirtualClock
from trajectory.errors import InvalidInput


class Reader:
    """Reads ``100 + call`` on every call except those in ``fail`` (which raise ``error``)."""

    def __init__(self, fail: set[int], error: Exception) -> None:
        self.calls = 0
        self.fail = fail
        self.error = error

    def __call__(self) -> np.ndarray:
        self.calls += 1
        if self.calls in self.fail:
            raise self.error
        return np.array([100 + self.calls])


@pytest.mark.parametrize("error", [BusTimeout([1]), CorruptPacket("crc"), UnexpectedStatus(1, 9)])
def test_a_few_failed_reads_are_skipped(error: Exception) -> None:
    clock = VirtualClock()
    read = Reader({1, 3, 4, 10}, error)
    tracker = sweep(read, clock, 1, until=lambda t: read.calls >= 10, period=0.05)
    # calls 2 and 9 were the first and last that answered
    assert (tracker.low.tolist(), tracker.high.tolist()) == ([102.0], [109.0])
    assert clock.now() == pytest.approx(9 * 0.05)


def test_failures_for_longer_than_patience_raise_the_last_error() -> None:
    clock = VirtualClock()
    error = BusTimeout([1])
    read = Reader(set(range(2, 1000)), error)
    with pytest.raises(BusTimeout) as caught:
        sweep(read, clock, 1, until=lambda t: False, period=0.125, patience=0.5)
    assert caught.value is error
    # read 1 answered at t=0; reads at 0.125 .. 0.375 were skipped, the one at 0.5 raised
    assert read.calls == 5
    assert clock.now() == pytest.approx(0.5)


def test_patience_zero_raises_on_the_first_failure() -> None:
    read = Reader({1}, CorruptPacket("crc"))
    with pytest.raises(CorruptPacket):
        sweep(read, VirtualClock(), 1, until=lambda t: True, patience=0.0)


def test_a_lost_port_ends_the_sweep_at_once() -> None:
    read = Reader({2}, PortError("/dev/ttyUSB0", "unplugged"))
    with pytest.raises(PortError):
        sweep(read, VirtualClock(), 1, until=lambda t: False, patience=10.0)
    assert read.calls == 2


@pytest.mark.parametrize("patience", [-1.0, float("inf"), float("nan")])
def test_patience_must_be_finite_and_not_negative(patience: float) -> None:
    read = Reader(set(), BusTimeout([1]))
    with pytest.raises(InvalidInput, match="patience"):
        sweep(read, VirtualClock(), 1, until=lambda t: True, patience=patience)
