"""Mutants of replace() in the streamer (tools/mutation.py, ``streamer_core``): the row that
flags the splice, the check of the new motion first, a replacement in the last cycle.
Setting and oracles as in ``test_streamer_mutants.py``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from drivers import CycleInfo, StopReason, Streamer, StreamRefused, StreamResult
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, NAMES, FakeBus, Rows, move
from trajectory import CubicHermite


def test_a_replacement_moves_the_goal_and_flags_its_row() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock, sinks=[sink := Rows()])
    second = move([[0.5, -1.0], [-0.4, 0.3]])

    def on_cycle(info: CycleInfo) -> None:
        if info.time >= 0.5 and not streamer.splices:
            streamer.replace(second)

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.ok, result.summary()
    assert sum("splice" in r.flags for r in sink.rows) == 1
    np.testing.assert_allclose(result.final_error, 0.0, atol=1e-9)  # against the new goal
    np.testing.assert_allclose(bus.q, [-0.4, 0.3], atol=1e-9)


def test_replace_checks_the_new_motion_first() -> None:
    clock = VirtualClock()
    streamer = Streamer(FakeBus(clock, LIMITS), clock)
    fast = CubicHermite([0.0, 0.2], [[0.0, 0.0], [0.9, 0.0]], np.zeros((2, 2)), joint_names=NAMES)
    errors: list[StreamRefused] = []
    seen_stopping: list[bool] = []

    def on_cycle(info: CycleInfo) -> None:
        seen_stopping.append(info.stopping)
        if info.time >= 0.3 and not errors:
            with pytest.raises(StreamRefused) as exc:
                streamer.replace(fast)
            errors.append(exc.value)
            streamer.stop()

    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.reason is StopReason.STOP_REQUESTED
    assert errors[0].report is not None
    assert not errors[0].report.ok
    assert streamer.splices == []
    k = seen_stopping.index(True)  # the stop shows in the callbacks from its first cycle on
    assert all(seen_stopping[k:])
    assert not any(seen_stopping[:k])


def test_a_replacement_in_the_last_cycle_leaves_no_message_and_then_refuses() -> None:
    first = move([[0.0, 0.0], [0.9, -1.8]])
    second = move([[0.9, -1.8], [0.2, 0.1]])

    def play(on_cycle: Callable[[CycleInfo], None] | None) -> tuple[Streamer, StreamResult]:
        clock = VirtualClock()
        streamer = Streamer(FakeBus(clock, LIMITS), clock, progress=False)
        return streamer, streamer.run(first, on_cycle=on_cycle)

    _, plain = play(None)  # virtual time: the same run again ends at the same cycle
    last = plain.cycles - 1
    holder: dict[str, Streamer] = {}
    refused: list[str] = []

    def in_last(info: CycleInfo) -> None:
        if info.index == last and not holder["s"].splices:
            try:
                holder["s"].replace(second)
            except StreamRefused as exc:
                refused.append(str(exc))

    clock = VirtualClock()
    holder["s"] = streamer = Streamer(FakeBus(clock, LIMITS), clock, progress=False)
    result = streamer.run(first, on_cycle=in_last)
    # the run had ended with that cycle: its callback can no longer replace
    assert (result.cycles, result.reason, streamer.splices) == (plain.cycles, plain.reason, [])
    assert refused == [
        "replace(): no run in progress (it has ended or not started); pass the trajectory "
        "to run() instead"
    ]

    def late(t: float) -> BaseException | None:
        # another thread replaces while the cycle that reaches the goal is reading back
        if t >= first.duration and not holder["s"].splices and "sent" not in holder:
            holder["sent"] = holder["s"]
            holder["s"].replace(second)
        return None

    clock = VirtualClock()
    holder.pop("sent", None)
    holder["s"] = streamer = Streamer(FakeBus(clock, LIMITS, read_fault=late), clock)
    result = streamer.run(first)
    assert result.ok
    assert len(streamer.splices) == 1
    assert result.message == ""  # the goal reached before the splice leaves no trace


def test_a_new_streamer_has_applied_no_splice() -> None:
    clock = VirtualClock()
    assert Streamer(FakeBus(clock, LIMITS), clock).splices == []
