"""StreamResult's own rules: when a run kept its rate, what it says when it did not, and a
summary whose columns line up whatever the joint names."""

from __future__ import annotations

from typing import Any

import pytest

from drivers.stream_result import MISSED_DEADLINES_ALLOWED, StopReason, StreamResult
from tests._helpers import stream_result


def _result(
    cycles: int = 1000,
    missed: int = 0,
    reason: StopReason = StopReason.COMPLETED,
    names: tuple[str, ...] = ("a", "b"),
    **extra: Any,
) -> StreamResult:
    return stream_result(names, cycles=cycles, missed_deadlines=missed, reason=reason, **extra)


def test_the_allowance_is_one_percent() -> None:
    assert MISSED_DEADLINES_ALLOWED == 0.01


@pytest.mark.parametrize(
    ("cycles", "missed", "kept"),
    [
        (1000, 0, True),
        (1000, 10, True),
        (1000, 11, False),
        (818, 282, False),
        (50, 1, True),
        (50, 2, False),
    ],
)
def test_kept_rate_allows_one_percent_of_the_cycles_one_at_least(
    cycles: int, missed: int, kept: bool
) -> None:
    r = _result(cycles, missed)
    assert r.kept_rate is kept
    assert r.ok  # completed whatever the timing
    assert r.succeeded is kept
    assert (r.verdict() is None) is kept


def test_a_late_run_says_how_late_in_its_verdict_and_summary() -> None:
    r = _result(818, 282)
    line = (
        "rate not kept: 282 deadlines missed in 818 cycles at 50 Hz (34% of the cycles; "
        "at most 1% may)"
    )
    verdict = r.verdict()
    assert verdict is not None
    assert verdict.startswith(line)
    assert r.summary().splitlines()[2] == line


def test_a_stopped_run_verdict_is_its_reason() -> None:
    r = _result(reason=StopReason.PATH_TOLERANCE)
    assert not r.succeeded
    assert r.verdict() == "path_tolerance: joint 'a' is off its path"
    assert "rate not kept" not in r.summary()


def test_summary_columns_line_up_with_long_joint_names() -> None:
    names = ("left_follower/forearm_roll", "w", "right_leader/gripper")
    r = _result(names=names, holding=(False, False, True))
    lines = r.summary().splitlines()
    table = lines[2:]
    header, rows = table[0], table[1:]
    assert [row.split()[0] for row in rows] == list(names)
    assert "right_leader/gripper (holding)" in rows[2]
    # every number column ends where its heading ends
    for title in ("rms err", "max err", "margin", "goal err"):
        end = header.index(title) + len(title)
        for row in rows:
            assert row[end - 1] != " ", (title, row)
            assert end == len(row) or row[end] == " ", (title, row)
    # at least two spaces between the longest name and the first number
    assert "(holding)  " in rows[2]


def test_summary_keeps_the_narrow_layout_for_short_names() -> None:
    lines = _result(names=("base", "gripper")).summary().splitlines()
    heading = f"{'joint':<14}{'rms err':>10}{'max err':>10}{'margin':>10}{'goal err':>10}"
    assert lines[2] == f"{heading}  (rad)"
    assert lines[3].startswith("base          ")
