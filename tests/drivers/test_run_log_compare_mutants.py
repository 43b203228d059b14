"""The replay comparer over a log read in small chunks, the plot decimation and the logged
lookahead of a short log, pinned where mutation testing found them loose
(tools/mutation.py, module ``run_log``).

Oracles: the comparer over the whole trace (one chunk, no scan) and counts of compared
cycles worked out by hand from the logs' construction; replays whose values at the plotted
cycles are known in closed form; a lookahead planted in a log whose reference is a line
(near it: the reference's Catmull-Rom tangents are 0 at its two ends, so its last segment
bends).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from drivers.run_log import (
    LogRow,
    ReplayComparer,
    RunTrace,
    compare_traces,
    read_run_log,
    recorded_lookahead,
)
from drivers.run_log import compare as compare_module
from drivers.run_log.compare import PlotRows, logged_lookahead
from drivers.run_log.window import scan_run_log
from tests.drivers.test_run_log_stream import JOINTS, N_LOG, RATE, log_text, replay_rows

STOP_AT = N_LOG - 50  # the "stopped" log's first stopping row


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("compare_logs")
    out = {}
    for name, kwargs in {"plain": {}, "stopped": {"stop_at": STOP_AT}}.items():
        out[name] = root / f"{name}.csv"
        out[name].write_text(log_text(N_LOG, **kwargs))  # type: ignore[arg-type]
    return out


def _compare(comparer: ReplayComparer, rows: list[LogRow]) -> ReplayComparer:
    for row in rows:
        comparer.write(row)
    comparer.close()
    return comparer


@pytest.mark.parametrize("chunk_rows", [1, 7, 64])
@pytest.mark.parametrize("name", ["plain", "stopped"])
@pytest.mark.parametrize(("n_replay", "replay_stop"), [(100, None), (N_LOG + 30, 150)])
def test_a_log_read_in_small_chunks_compares_as_the_whole_trace(
    logs: dict[str, Path], chunk_rows: int, name: str, n_replay: int, replay_stop: int | None
) -> None:
    # a replay shorter than the log (the rest of the log is read and counted at the end) or
    # longer and stopping at row 150 (t = 0.75 + 0.0013 s: recorded rows 0..150 before it)
    whole = read_run_log(logs[name])
    replay = replay_rows(n_replay, replay_stop)
    oracle = _compare(ReplayComparer(whole), replay)
    streamed = _compare(ReplayComparer(scan_run_log(logs[name]), chunk_rows=chunk_rows), replay)
    want, got = oracle.comparison(), streamed.comparison()
    recorded_live = STOP_AT if name == "stopped" else N_LOG
    hand = recorded_live if replay_stop is None else min(recorded_live, replay_stop + 1)
    assert want.cycles == got.cycles == hand
    np.testing.assert_array_equal(got.rms, want.rms)
    np.testing.assert_array_equal(got.max, want.max)
    assert np.all(np.isfinite(got.rms))
    assert np.all(got.max > 0)
    np.testing.assert_array_equal(streamed.resampled(), oracle.resampled())
    assert streamed.resampled().dtype == oracle.resampled().dtype == np.float64
    if n_replay < N_LOG:  # recorded cycles after the replay's last reading: nothing to plot
        assert np.isnan(streamed.resampled()[n_replay + 1 :]).all()
    expected = PlotRows.of(whole)
    for comparer in (oracle, streamed):
        plotted = comparer.recorded_plot()
        for field in ("time", "reference", "measured"):
            np.testing.assert_array_equal(getattr(plotted, field), getattr(expected, field))
        assert plotted.stop_reason == "completed"  # the last row's, in the last chunk
        assert plotted.stop_time == (STOP_AT / RATE if name == "stopped" else None)


def test_a_scan_in_another_joint_order_is_read_in_that_order(logs: dict[str, Path]) -> None:
    # the comparer reads the log's chunks in the scan's joint order, not the file's
    order = tuple(reversed(JOINTS))
    whole = read_run_log(logs["plain"]).reorder(order)
    replay = []
    for r in replay_rows(120, None):
        assert r.measured is not None
        replay.append(LogRow(r.cycle, r.time, r.clock, r.command[::-1], None, r.measured[::-1]))
    oracle = _compare(ReplayComparer(whole), replay)
    scan = scan_run_log(logs["plain"], order, chunk_rows=16)
    streamed = _compare(ReplayComparer(scan, chunk_rows=16), replay)
    want, got = oracle.comparison(), streamed.comparison()
    assert streamed.joint_names == order
    np.testing.assert_array_equal(got.rms, want.rms)
    np.testing.assert_array_equal(got.max, want.max)
    np.testing.assert_array_equal(streamed.recorded_plot().measured, PlotRows.of(whole).measured)


def _line_trace(n: int, slope: float) -> RunTrace:
    t = np.arange(n, dtype=float)
    return RunTrace(
        joint_names=("a",),
        time=t,
        command=t[:, None].copy(),
        reference=t[:, None].copy(),
        measured=(slope * t)[:, None],
        stopping=np.zeros(n, dtype=bool),
    )


@pytest.mark.parametrize("n", [9000, 250])
def test_a_long_replay_is_resampled_at_every_kth_recorded_cycle(
    monkeypatch: pytest.MonkeyPatch, n: int
) -> None:
    # PLOT_POINTS 100: every ceil(n / 100)-th cycle is plotted (90 or 3), also across the
    # comparer's blocks of 4096 rows (4096 is not a multiple of 90: the second block's first
    # plotted cycle is 4140). The replay is 2 t at the recorded times t = 0, 1, ...
    monkeypatch.setattr(compare_module, "PLOT_POINTS", 100)
    step = -(-n // 100)
    comparer = ReplayComparer(_line_trace(n, 1.0))
    replay = _line_trace(n, 2.0)
    comparer.feed(replay.time[:4096], replay.measured[:4096], replay.stopping[:4096])
    comparer.feed(replay.time[4096:], replay.measured[4096:], replay.stopping[4096:])
    cmp = comparer.comparison()
    cycles = np.arange(0, n, step)
    np.testing.assert_array_equal(comparer.resampled()[:, 0], 2.0 * cycles)
    np.testing.assert_array_equal(comparer.recorded_plot().time, cycles.astype(float))
    assert cmp.max[0] == n - 1  # |2t - t| at the last cycle
    assert cmp.cycles == n


def test_a_joint_never_compared_is_nan_without_a_warning() -> None:
    # joint b of the replay has no reading at all: its RMS and max are NaN (0 / 0 is not
    # computed with a warning); joint a differs by 0.5 everywhere
    recorded = RunTrace(
        joint_names=("a", "b"),
        time=np.arange(3.0),
        command=np.zeros((3, 2)),
        reference=np.zeros((3, 2)),
        measured=np.zeros((3, 2)),
        stopping=np.zeros(3, dtype=bool),
    )
    replayed = RunTrace(
        joint_names=("a", "b"),
        time=np.arange(3.0),
        command=np.zeros((3, 2)),
        reference=np.zeros((3, 2)),
        measured=np.column_stack([np.full(3, 0.5), np.full(3, np.nan)]),
        stopping=np.zeros(3, dtype=bool),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cmp = compare_traces(recorded, replayed)
    assert cmp.cycles == 3
    np.testing.assert_allclose(cmp.rms[0], 0.5)
    np.testing.assert_allclose(cmp.max[0], 0.5)
    assert np.isnan(cmp.rms[1])
    assert np.isnan(cmp.max[1])


def _short_log(path: Path, lead: float) -> None:
    # four cycles at 100 Hz, one joint: reference q = 0.5 t, command q(t + lead). The longest
    # lead searched is half the span, 0.015 s, so rows 0 and 0.01 s are the only fitted ones
    # (t + 0.015 <= 0.03): exactly two
    lines = ["cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas,a:vel,a:err"]
    for i in range(4):
        t = i / 100
        stop = "completed" if i == 3 else ""
        lines.append(f"{i},{t:.6f},{t:.6f},,{stop},{0.5 * (t + lead):.9f},{0.5 * t:.9f},,,")
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("chunk_rows", [1, 3, 100])
def test_the_logged_lookahead_of_a_log_with_two_fitted_cycles(
    tmp_path: Path, chunk_rows: int
) -> None:
    path = tmp_path / "short.csv"
    _short_log(path, lead=0.013)  # a period of 0.01 s plus a lookahead of 0.003 s
    scan = scan_run_log(path, chunk_rows=chunk_rows)
    assert scan.n_live == 2
    whole = recorded_lookahead(read_run_log(path), 0.01)
    assert whole == pytest.approx(0.003, abs=5e-4)
    assert logged_lookahead(scan, 0.01, chunk_rows=chunk_rows) == whole
