"""MonotonicClock.sleep_until: one sleep on the remaining time, never a spin (fake time)."""

from __future__ import annotations

import pytest

from drivers import clock as clock_module
from drivers.clock import MonotonicClock


class FakeTime:
    """``time.monotonic`` / ``time.sleep`` on a counter; ``early`` s short on the first sleep."""

    def __init__(self, early: float = 0.0) -> None:
        self.t = 100.0
        self.early = early
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.t += seconds - (self.early if len(self.sleeps) == 1 else 0.0)


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> FakeTime:
    fake = FakeTime()
    monkeypatch.setattr(clock_module, "time", fake)
    return fake


def test_sleep_until_sleeps_the_whole_remaining_time_once(fake: FakeTime) -> None:
    MonotonicClock().sleep_until(100.005)
    assert fake.sleeps == [pytest.approx(0.005)]
    assert fake.t == pytest.approx(100.005)


def test_an_early_wake_sleeps_again_for_the_rest_without_spinning(fake: FakeTime) -> None:
    fake.early = 0.001
    MonotonicClock(spin=200e-6).sleep_until(100.005)  # spin is accepted and ignored
    assert fake.sleeps == [pytest.approx(0.005), pytest.approx(0.001)]
    assert all(s > 0.0 for s in fake.sleeps)  # no sleep(0) yield loop


def test_a_past_deadline_returns_at_once(fake: FakeTime) -> None:
    MonotonicClock().sleep_until(99.0)
    assert fake.sleeps == []
