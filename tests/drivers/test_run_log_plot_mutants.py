"""The plot of a log too long to hold, replay rows written one by one past a block, the flag
column's items and the windowed reference's state, pinned where the complete mutation run
found them loose (tools/mutation.py, module ``run_log``).

Oracles: differences of linear replays summed by hand; the arrays handed to
:func:`trajectory.plot.plot_tracking` against the comparer's own plotted rows; the
whole-log reference's sampler for the windowed one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.run_log import LogRow, ReplayComparer, RunTrace, plot_run, read_run_log
from drivers.run_log import compare as compare_module
from drivers.run_log.trace import FlagColumn
from drivers.run_log.window import LogReference, scan_run_log
from tests.drivers.test_run_log_compare_mutants import _line_trace
from tests.drivers.test_run_log_stream import N_LOG, RATE, log_text


def test_replay_rows_written_past_a_block_are_each_compared_once() -> None:
    # 9000 replay rows written one by one (two full blocks of 4096 and a rest): replay 2t
    # against recorded t, so the difference at cycle i is i: max 8999, RMS sqrt(sum i² / n)
    n = 9000
    comparer = ReplayComparer(_line_trace(n, 1.0))
    for i in range(n):
        comparer.write(LogRow(i, float(i), 0.0, np.array([0.0]), None, np.array([2.0 * i])))
    comparer.close()
    cmp = comparer.comparison()
    d = np.arange(n, dtype=float)
    assert cmp.cycles == n
    np.testing.assert_allclose(cmp.max, [n - 1.0])
    np.testing.assert_allclose(cmp.rms, [np.sqrt(np.sum(d * d) / n)], rtol=1e-12)


def test_a_recording_without_a_stop_reason_plots_none() -> None:
    # a whole trace without a stop reason: the plotted rows say none; their times are floats
    comparer = ReplayComparer(_line_trace(5, 1.0))
    comparer.feed(np.arange(5.0), np.arange(5.0)[:, None], np.zeros(5, dtype=bool))
    comparer.close()
    comparer.comparison()
    rows = comparer.recorded_plot()
    assert rows.stop_reason == ""
    assert rows.stop_time is None
    assert rows.joint_names == ("a",)
    assert rows.time.dtype == np.float64
    np.testing.assert_array_equal(rows.time, np.arange(5.0))


def test_the_plot_of_a_log_too_long_to_hold_is_the_comparers_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # plot_run given the comparer's PlotRows and its resampled replay (an array): both are
    # drawn as they are, named by the log's joints, the stop marked with the log's reason
    import trajectory.plot

    calls: list[tuple[tuple[object, ...], dict[str, object]]] = []

    def plot_tracking(*a: object, **k: object) -> str:
        calls.append((a, k))
        return "figure"

    monkeypatch.setattr(trajectory.plot, "plot_tracking", plot_tracking)
    path = tmp_path / "run.csv"
    path.write_text(log_text(N_LOG, stop_at=N_LOG - 50))
    comparer = ReplayComparer(scan_run_log(path), chunk_rows=16)
    t = np.arange(N_LOG) / RATE
    comparer.feed(t, np.zeros((N_LOG, 3)), np.zeros(N_LOG, dtype=bool))
    comparer.close()
    comparer.comparison()
    rows = comparer.recorded_plot()
    assert rows.joint_names == ("a", "b", "c")
    replay = comparer.resampled()
    assert plot_run(rows, compare={"replay": replay}) == "figure"
    (time, reference, measured), kw = calls[-1]
    whole = read_run_log(path)
    np.testing.assert_array_equal(time, whole.time)
    np.testing.assert_array_equal(reference, whole.reference)
    assert measured["replay"] is replay  # type: ignore[index]
    np.testing.assert_array_equal(measured["measured"], whole.measured)  # type: ignore[index]
    assert kw["joint_names"] == ("a", "b", "c")
    assert kw["events"] == [((N_LOG - 50) / RATE, "controlled stop: completed")]


def test_a_flag_column_item_is_its_flags() -> None:
    col = FlagColumn.of(["", "stopping", "clamped;read_failed", "stopping"])
    assert [col[k] for k in range(4)] == ["", "stopping", "clamped;read_failed", "stopping"]
    assert col[-1] == "stopping"


def test_the_windowed_references_state_is_the_whole_references(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_text(log_text(N_LOG))
    whole = compare_module.reference_trajectory(read_run_log(path))
    ref = LogReference(scan_run_log(path, chunk_rows=16), chunk_rows=16)
    oracle = whole.sampler()
    for t in (0.0013, 0.4, 1.1):
        for got, want in zip(ref.state(t), oracle.state(t), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def _gapped_replay(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Replay readings t + 1e-4 t² at t = 0 .. n-1, missing on rows 4000-4299 (across the
    first block boundary, 4096)."""
    t = np.arange(n, dtype=float)
    y = t + 1e-4 * t * t
    y[4000:4300] = np.nan
    return t, y


def _expected(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """max and RMS of (replay resampled linearly across its gap) - recorded t."""
    ok = np.isfinite(y)
    d = np.interp(t, t[ok], y[ok]) - t
    return float(np.abs(d).max()), float(np.sqrt(np.mean(d * d)))


def test_a_gap_across_a_block_of_written_rows_is_bridged_by_its_own_readings() -> None:
    # rows written one by one; the gap is bridged from the last reading before it (row
    # 3999), not from any row of an earlier block
    n = 9000
    t, y = _gapped_replay(n)
    comparer = ReplayComparer(_line_trace(n, 1.0))
    for i in range(n):
        comparer.write(LogRow(i, t[i], 0.0, np.array([0.0]), None, np.array([y[i]])))
    comparer.close()
    cmp = comparer.comparison()
    mx, rms = _expected(t, y)
    assert cmp.cycles == n
    np.testing.assert_allclose(cmp.max, [mx], rtol=1e-12)
    np.testing.assert_allclose(cmp.rms, [rms], rtol=1e-9)


def test_compare_traces_bridges_a_gap_across_its_blocks() -> None:
    n = 9000
    t, y = _gapped_replay(n)
    replayed = _line_trace(n, 1.0)
    replayed = RunTrace(
        joint_names=("a",),
        time=t,
        command=replayed.command,
        reference=replayed.reference,
        measured=y[:, None],
        stopping=np.zeros(n, dtype=bool),
    )
    cmp = compare_module.compare_traces(_line_trace(n, 1.0), replayed)
    mx, rms = _expected(t, y)
    np.testing.assert_allclose(cmp.max, [mx], rtol=1e-12)
    np.testing.assert_allclose(cmp.rms, [rms], rtol=1e-9)
