"""Streamer.replace on the in-test bus: the splice is continuous, stays within the limits,
brakes where it must and is never lost (oracles: the bus's record of every write, finite
differences against the limits)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import CycleInfo, StopReason, Streamer, StreamRefused, StreamResult
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, NAMES, FakeBus, move
from trajectory import CubicHermite


def test_replace_is_continuous_in_position_and_velocity() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock, rate=100)
    first = move([[0, 0], [0.9, -1.8]])
    state = {"done": False}

    def on_cycle(info: object) -> None:
        if not state["done"] and clock.now() >= 0.9:
            state["done"] = True
            # a new move that starts elsewhere and at rest: the blend must absorb both jumps
            streamer.replace(move([[0.3, -1.0], [-0.5, 0.2]]))

    result = streamer.run(first, on_cycle=on_cycle)
    assert result.ok, result.summary()
    assert len(streamer.splices) == 1
    q = np.array([w for _, w in bus.writes])
    v = np.diff(q, axis=0) / 0.01
    a = np.diff(q, n=2, axis=0) / 0.01**2
    assert np.all(np.abs(v) <= LIMITS.velocity + 1e-9)
    assert np.all(np.abs(a) <= LIMITS.acceleration * 1.05)  # no jump anywhere
    assert np.allclose(q[-1], [-0.5, 0.2], atol=1e-3)


def _replace_at(
    first: CubicHermite, second: CubicHermite, at: float, **kw: object
) -> tuple[Streamer, FakeBus, StreamResult]:
    """Play ``first`` on a FakeBus and ``replace(second)`` at the first cycle at ``at`` s."""
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS, start=first.position(first.start_time))
    streamer = Streamer(bus, clock, rate=100, progress=False, **kw)  # type: ignore[arg-type]
    state = {"done": False}

    def on_cycle(info: CycleInfo) -> None:
        if not state["done"] and info.time >= at:
            state["done"] = True
            streamer.replace(second)

    return streamer, bus, streamer.run(first, on_cycle=on_cycle)


def _assert_smooth(bus: FakeBus, period: float = 0.01) -> None:
    q = np.array([w for _, w in bus.writes])
    v = np.diff(q, axis=0) / period
    a = np.diff(q, n=2, axis=0) / period**2
    assert np.all(np.abs(v) <= LIMITS.velocity * (1 + 1e-9)), np.abs(v).max(axis=0)
    assert np.all(np.abs(a) <= LIMITS.acceleration * (1 + 1e-6)), np.abs(a).max(axis=0)


def test_replace_that_must_reverse_near_a_position_limit_brakes_first() -> None:
    # joint b runs at -1.9 rad/s towards its -2.0 limit when the new move, which starts
    # back at -0.48, arrives: no single cubic can turn it around in time, so the streamer
    # used to take a 5 s one anyway, clamped at the limit and stopped dead (84 rad/s², 10x)
    first = move([[-0.575, -0.100], [-0.683, -1.501]])
    second = move([[-0.429, -0.477], [0.673, -1.453]])
    streamer, bus, result = _replace_at(first, second, 0.63)
    assert result.ok, result.summary()
    assert len(streamer.splices) == 1
    _assert_smooth(bus)
    assert np.allclose(bus.q, second.position(second.end_time), atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), when=st.floats(0.0, 0.95))
def test_property_replace_stays_within_the_limits(seed: int, when: float) -> None:
    rng = np.random.default_rng(seed)
    lo, hi = LIMITS.lower, LIMITS.upper
    first = move((lo + (hi - lo) * rng.uniform(size=(int(rng.integers(2, 4)), 2))).tolist())
    second = move((lo + (hi - lo) * rng.uniform(size=(int(rng.integers(2, 4)), 2))).tolist())
    _, bus, result = _replace_at(first, second, when * first.duration)
    assert result.ok, result.summary()
    _assert_smooth(bus)
    assert np.allclose(bus.q, second.position(second.end_time), atol=1e-6)


def test_replace_that_cannot_be_reached_stops_instead_of_raising() -> None:
    # without the precheck, a replacement can start faster than the limit: no move reaches
    # it within the limits, so the run stops in control (it used to raise out of run())
    first = move([[0.0, 0.0], [0.9, -1.8]])
    bad = CubicHermite(  # 3 rad/s all along, three times joint a's limit
        [0.0, 0.5], [[-0.7, 0.0], [0.8, 0.0]], [[3.0, 0.0], [3.0, 0.0]], joint_names=NAMES
    )
    _, bus, result = _replace_at(first, bad, 0.5, precheck=False)
    assert result.reason is StopReason.STOP_REQUESTED
    assert "replace()" in result.message
    _assert_smooth(bus)


def test_replace_outside_a_run_or_during_a_stop_is_refused() -> None:
    clock = VirtualClock()
    first = move([[0.0, 0.0], [0.9, -1.8]])
    other = move([[0.9, -1.8], [0.0, 0.0]])
    streamer = Streamer(FakeBus(clock, LIMITS), clock, progress=False)
    with pytest.raises(StreamRefused, match=r"replace\(\): no run in progress"):
        streamer.replace(other)  # before run(): it used to be dropped silently by run()
    refused: list[str] = []

    def on_cycle(info: CycleInfo) -> None:
        if info.time >= 0.5 and not info.stopping:
            streamer.stop()
        elif info.stopping and not refused:
            with pytest.raises(StreamRefused, match="controlled stop") as exc:
                streamer.replace(other)
            refused.append(str(exc.value))

    result = streamer.run(first, on_cycle=on_cycle)
    assert result.reason is StopReason.STOP_REQUESTED
    assert len(refused) == 1
    assert "stop_requested: Streamer.stop()" in refused[0]
    assert streamer.splices == []
    with pytest.raises(StreamRefused, match="no run in progress"):
        streamer.replace(other)  # after the run ended: it used to be accepted and lost


def test_replace_arriving_in_the_last_cycle_is_played_not_lost() -> None:
    clock = VirtualClock()
    first = move([[0.0, 0.0], [0.9, -1.8]])
    second = move([[0.9, -1.8], [0.2, 0.1]])
    holder: dict[str, Streamer] = {}

    def late(t: float) -> BaseException | None:
        # another thread replaces while the cycle that reaches the goal is reading back
        if t >= first.duration and not holder["s"].splices and "sent" not in holder:
            holder["sent"] = holder["s"]
            holder["s"].replace(second)
        return None

    bus = FakeBus(clock, LIMITS, read_fault=late)
    holder["s"] = streamer = Streamer(bus, clock, progress=False)
    result = streamer.run(first)
    assert result.ok, result.summary()
    assert len(streamer.splices) == 1
    assert np.allclose(bus.q, second.position(second.end_time), atol=1e-6)


@pytest.mark.parametrize("lookahead", [0.03, 0.05])
def test_a_splice_with_lookahead_joins_where_the_commands_are(lookahead: float) -> None:
    # the commands run `lookahead` ahead of the timeline: the blend used to start at the
    # cycle's time, `lookahead` behind the last command (10x the acceleration limit at 0.03)
    first = move([[0.0, 0.0], [0.9, -1.8]])
    second = move([[0.5, -1.0], [0.0, 0.0]])
    streamer, bus, result = _replace_at(first, second, 0.8, lookahead=lookahead)
    assert result.ok, result.summary()
    assert len(streamer.splices) == 1
    assert streamer.splices[0][0] == pytest.approx(0.81 + lookahead)  # timeline time
    _assert_smooth(bus)
    assert np.allclose(bus.q, [0.0, 0.0], atol=1e-6)
