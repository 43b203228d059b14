"""The knots :func:`logged_lookahead` keeps for its fit (``_NearKnots``), pinned where the
complete mutation run found them loose (tools/mutation.py, module ``run_log``).

Oracles: the rule of ``_NearKnots``'s docstring applied by brute force, knot by knot and
pick by pick: knot ``k`` of ``K`` is kept when some pick ``t_p`` has ``t_p < times[k+1]``
(or ``k >= K-2``) and ``times[k-1] <= t_p + reach`` (or ``k <= 1``); the whole-log
:func:`recorded_lookahead` and the lookahead planted in the log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.run_log import RunTrace, compare_traces, read_run_log, recorded_lookahead
from drivers.run_log.compare import _NearKnots, logged_lookahead
from drivers.run_log.window import LogReference, scan_run_log
from tests.drivers.test_run_log_stream import LEAD, N_LOG, RATE, log_text


def _kept_by_the_rule(times: np.ndarray, picks: np.ndarray, reach: float) -> list[int]:
    n = times.size
    kept = []
    for k in range(n):
        for tp in picks:
            after_ok = k >= n - 2 or tp < times[k + 1]
            before_ok = k <= 1 or times[k - 1] <= tp + reach
            if after_ok and before_ok:
                kept.append(k)
                break
    return kept


@pytest.mark.parametrize("block", [1, 4, 7, 100])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_knots_kept_are_those_the_picks_reach(block: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 60
    times = np.cumsum(rng.uniform(0.005, 0.02, n))
    q = rng.normal(size=(n, 2))
    v = rng.normal(size=(n, 2))
    picks = np.sort(rng.choice(times[:-10], size=6, replace=False))
    reach = 0.05
    near = _NearKnots(n, reach)
    for a in range(0, n, block):  # a chunk's picks, then the knots known once it is read
        b = min(a + block, n)
        mine = picks[(picks >= times[a]) & (picks <= times[b - 1])]
        near.picks(mine, np.zeros((mine.size, 2)))
        near.knots(a, times[a:b], q[a:b], v[a:b])
    t, cmd, ref = near.finish(("x", "y"))
    np.testing.assert_array_equal(t, picks)
    assert cmd.shape == (picks.size, 2)
    want = _kept_by_the_rule(times, picks, reach)
    np.testing.assert_array_equal(ref.times, times[want])
    np.testing.assert_array_equal(ref.positions, q[want])
    assert ref.joint_names == ("x", "y")


@pytest.mark.parametrize("chunk_rows", [1, 2, 5, 50])
def test_a_log_whose_first_rows_are_all_clamped_gives_the_whole_logs_lookahead(
    tmp_path: Path, chunk_rows: int
) -> None:
    # the first 20 rows clamped (none fitted): the knots of the first chunks are decided
    # before any fitted cycle is known (they were an IndexError); same value as the whole log
    lines = log_text(N_LOG).splitlines()
    for i in range(2, 22):  # the comment and the header first
        cells = lines[i].split(",")
        cells[3] = "clamped"
        lines[i] = ",".join(cells)
    path = tmp_path / "run.csv"
    path.write_text("\n".join(lines) + "\n")
    whole = recorded_lookahead(read_run_log(path), 1 / RATE)
    assert whole == pytest.approx(LEAD, abs=2e-4)
    scan = scan_run_log(path, chunk_rows=chunk_rows)
    assert logged_lookahead(scan, 1 / RATE, chunk_rows=chunk_rows) == whole


def test_a_log_with_one_fitted_cycle_has_no_lookahead(tmp_path: Path) -> None:
    # two cycles 0.01 s apart: the longest lead is 0.005 s, only row 0 is fitted (0 + 0.005
    # <= 0.01): no fit, lookahead 0
    path = tmp_path / "two.csv"
    path.write_text(
        "cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas,a:vel,a:err\n"
        "0,0.000000,0.000000,,,0.001000,0.000000,,,\n"
        "1,0.010000,0.010000,,completed,0.006000,0.005000,,,\n"
    )
    scan = scan_run_log(path, chunk_rows=1)
    assert scan.n_live == 1
    assert recorded_lookahead(read_run_log(path), 0.01) == 0.0
    assert logged_lookahead(scan, 0.01, chunk_rows=1) == 0.0


def test_the_logged_lookahead_of_a_scan_in_another_joint_order(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_text(log_text(N_LOG))
    order = ("c", "a", "b")
    whole = recorded_lookahead(read_run_log(path).reorder(order), 1 / RATE)
    scan = scan_run_log(path, order, chunk_rows=16)
    assert logged_lookahead(scan, 1 / RATE, chunk_rows=16) == whole


def test_a_first_joint_without_readings_leaves_the_others_compared() -> None:
    # joint a of the replay never has a reading, joint b is 0.5 off everywhere
    t = np.arange(3.0)
    recorded = RunTrace(("a", "b"), t, np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)),
                        np.zeros(3, dtype=bool))  # fmt: skip
    measured = np.column_stack([np.full(3, np.nan), np.full(3, 0.5)])
    replayed = RunTrace(("a", "b"), t, np.zeros((3, 2)), np.zeros((3, 2)), measured,
                        np.zeros(3, dtype=bool))  # fmt: skip
    cmp = compare_traces(recorded, replayed)
    assert np.isnan(cmp.rms[0])
    np.testing.assert_allclose(cmp.rms[1], 0.5)
    np.testing.assert_allclose(cmp.max[1], 0.5)


def test_a_one_cycle_comparison_has_the_rms_of_its_one_difference() -> None:
    one = RunTrace(("a",), np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1)), np.full((1, 1), 0.25),
                   np.zeros(1, dtype=bool))  # fmt: skip
    other = RunTrace(("a",), np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1)), np.ones((1, 1)),
                     np.zeros(1, dtype=bool))  # fmt: skip
    cmp = compare_traces(one, other)
    np.testing.assert_allclose(cmp.rms, [0.75])


def test_the_windowed_reference_evaluates_positions_by_default(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_text(log_text(N_LOG))
    ref = LogReference(scan_run_log(path, chunk_rows=16), chunk_rows=16)
    ticks = np.array([0.01, 0.3, 0.9])
    np.testing.assert_array_equal(ref.evaluate(ticks), ref.position(ticks))
