"""A run log read in chunks: the same answers as the whole log, in memory independent of its
length.

Oracles: the whole-log functions (:func:`read_run_log`, :func:`reference_trajectory`,
:func:`recorded_lookahead`, :class:`ReplayComparer` over a whole trace), bit for bit, at
every chunk size (hypothesis); numpy's median of the knot spacing; tracemalloc's peak of the
streaming pipeline on a log and on one four times as long.
"""

from __future__ import annotations

import io
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from drivers.run_log import (
    LogRow,
    ReplayComparer,
    RunLogError,
    iter_chunks,
    read_run_log,
    recorded_lookahead,
    reference_trajectory,
)
from drivers.run_log import compare as compare_module
from drivers.run_log.compare import PlotRows, logged_lookahead
from drivers.run_log.window import LogReference, scan_run_log

JOINTS = ("a", "b", "c")
RATE = 200.0
LEAD = 0.02
GROUPS = ("cmd", "ref", "meas", "vel", "err")
HEADER = "cycle,time,clock,flags,stop," + ",".join(f"{j}:{g}" for g in GROUPS for j in JOINTS)


def wave(t: np.ndarray) -> np.ndarray:
    k = np.arange(1, len(JOINTS) + 1)
    return 0.4 * np.sin(0.7 * k * t[:, None] + k)


def log_text(n: int, *, stop_at: int | None = None, cut: bool = False, gaps: bool = True) -> str:
    """A run log of ``n`` cycles as the streamer writes it: commands one period plus LEAD
    ahead (every 97th clamped), measured lagging 10 ms (some readings missing), a controlled
    stop from ``stop_at`` (no reference there), a comment line, optionally a cut last line."""
    t = np.arange(n) / RATE
    ref, cmd, meas = wave(t), wave(t + 1 / RATE + LEAD), wave(t - 0.01)
    lines = ["# recorded on the bench", HEADER]
    for i in range(n):
        stopping = stop_at is not None and i >= stop_at
        flags = "stopping" if stopping else "clamped" if i % 97 == 0 else ""
        if gaps and i % 41 == 5:
            flags = ";".join(f for f in (flags, "read_failed") if f)
        last = i == n - 1
        r = [""] * 3 if stopping else [f"{x:.6f}" for x in ref[i]]
        m = [""] * 3 if gaps and i % 41 == 5 else [f"{x:.6f}" for x in meas[i]]
        cells = [f"{x:.6f}" for x in cmd[i]] + r + m + ["0.0"] * 3 + [""] * 3
        stop = "completed" if last else ""
        lines.append(f"{i},{t[i]:.6f},{100 + t[i]:.6f},{flags},{stop}," + ",".join(cells))
    text = "\n".join(lines) + "\n"
    return text[:-9] if cut else text


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("logs")
    out = {}
    for name, kwargs in {
        "plain": {},
        "stopped": {"stop_at": N_LOG - 50},
        "cut": {"cut": True},
    }.items():
        out[name] = root / f"{name}.csv"
        out[name].write_text(log_text(N_LOG, **kwargs))  # type: ignore[arg-type]
    return out


#: Cycles of the logs the chunk sizes are drawn for (every chunk boundary is possible).
N_LOG = 240
chunk_sizes = st.integers(1, N_LOG + 10)
examples = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@examples
@given(chunk_sizes, st.sampled_from(["plain", "stopped", "cut"]))
@example(1, "cut")  # the cut line after a full chunk: an empty last chunk
def test_chunks_joined_are_the_whole_log(logs: dict[str, Path], rows: int, name: str) -> None:
    whole = read_run_log(logs[name])
    chunks = list(iter_chunks(logs[name], rows))
    assert all(c.trace.n_cycles == rows for c in chunks[:-1])
    # an empty chunk only last: it carries a cut last line that followed a full chunk
    full = [c for c in chunks if c.trace.n_cycles]
    assert all(c.trace.n_cycles for c in chunks[:-1])
    if not chunks[-1].trace.n_cycles:
        assert chunks[-1].trace.truncated
        assert chunks[-1].start == whole.n_cycles
    assert [c.start for c in full] == list(range(0, whole.n_cycles, rows))
    np.testing.assert_array_equal(np.concatenate([c.trace.time for c in chunks]), whole.time)
    for column in ("command", "reference", "measured"):
        got = np.concatenate([getattr(c.trace, column) for c in chunks])
        np.testing.assert_array_equal(got, getattr(whole, column))
    assert [f for c in chunks for f in c.trace.flags] == list(whole.flags)
    assert chunks[-1].trace.stop_reason == whole.stop_reason
    assert chunks[-1].trace.truncated == whole.truncated == (name == "cut")
    # each row's line: the comment and the header come first
    np.testing.assert_array_equal(np.concatenate([c.lines for c in chunks])[:3], [3, 4, 5])


@pytest.mark.parametrize("rows", [1, 2, 3, 4, 100])
def test_errors_come_in_file_order_whatever_the_chunk_size(rows: int) -> None:
    good = log_text(3, gaps=False).splitlines()
    bad_number = good[3].replace("0.010000", "0.0x", 1).split(",")
    bad_number[1] = "0.0x"
    text = "\n".join([*good, ",".join(bad_number), "1,2,3"]) + "\n"  # line 6 bad, 7 ragged
    with pytest.raises(RunLogError, match=r"<log>: line 6, column 'time': '0.0x' is not a number"):
        for _ in iter_chunks(io.StringIO(text), rows):
            pass
    text = "\n".join([*good, "1,2,3", ",".join(bad_number)]) + "\n"
    with pytest.raises(RunLogError, match=r"line 6: 3 cells, the header has 20"):
        for _ in iter_chunks(io.StringIO(text), rows):
            pass


@examples
@given(chunk_sizes, st.sampled_from(["plain", "stopped", "cut"]))
def test_the_windowed_reference_is_the_whole_reference_bit_for_bit(
    logs: dict[str, Path], rows: int, name: str
) -> None:
    whole = reference_trajectory(read_run_log(logs[name]))
    scan = scan_run_log(logs[name], chunk_rows=rows)
    ref = LogReference(scan, chunk_rows=rows)
    assert (ref.start_time, ref.end_time) == (whole.start_time, whole.end_time)
    assert scan.step == float(np.median(np.diff(whole.times)))
    ticks = np.arange(-3, N_LOG + 12) / RATE + 0.0013  # past both ends too
    oracle, ahead = whole.sampler(), whole.sampler()
    cmd, now = ref.sampler(), ref.sampler()
    for t in ticks.tolist():  # the two channels of a streamer, in time order
        for got, want in zip(cmd.state(t + 0.025), ahead.state(t + 0.025), strict=True):
            np.testing.assert_array_equal(got, want)
        for got, want in zip(now.state(t), oracle.state(t), strict=True):
            np.testing.assert_array_equal(got, want)
    assert ref.rewinds == 0
    for order in range(3):
        np.testing.assert_array_equal(ref.evaluate(ticks, order), whole.evaluate(ticks, order))
    np.testing.assert_array_equal(ref.position(whole.end_time), whole.position(whole.end_time))
    # queries out of order (a splice looking back) are answered too, the log read again
    back = ticks[::-1].copy()
    np.testing.assert_array_equal(ref.position(back), whole.position(back))
    np.testing.assert_array_equal(ref.position(float(ticks[5])), whole.position(float(ticks[5])))


@examples
@given(chunk_sizes, st.sampled_from(["plain", "stopped", "cut"]), st.sampled_from([10, 2000]))
def test_the_logged_lookahead_is_the_whole_logs(
    logs: dict[str, Path], rows: int, name: str, fit_cycles: int
) -> None:
    with pytest.MonkeyPatch.context() as mp:  # 10: picks spread, their reaches apart
        mp.setattr(compare_module, "LEAD_FIT_CYCLES", fit_cycles)
        whole = recorded_lookahead(read_run_log(logs[name]), 1 / RATE)
        scan = scan_run_log(logs[name], chunk_rows=rows)
        assert logged_lookahead(scan, 1 / RATE, chunk_rows=rows) == whole
    assert whole == pytest.approx(LEAD, abs=2e-4)


def replay_rows(n: int, stop_at: int | None) -> list[LogRow]:
    """A replay at slightly different cycle times, some readings missing."""
    t = np.arange(n) / RATE + 0.0013
    meas = wave(t - 0.012)
    meas[::13, 1] = np.nan
    meas[40:90, 2] = np.nan
    stop = ("stopping",)
    return [
        LogRow(i, t[i], 0.0, meas[i], None, meas[i], None,
               stop if stop_at is not None and i >= stop_at else ())
        for i in range(n)
    ]  # fmt: skip


@examples
@given(
    chunk_sizes,
    st.sampled_from(["plain", "stopped", "cut"]),
    st.sampled_from([None, 100, N_LOG - 20]),
    st.integers(60, N_LOG + 60),
)
def test_comparing_against_the_log_in_chunks_is_comparing_against_the_whole_trace(
    logs: dict[str, Path], rows: int, name: str, stop_at: int | None, n_replay: int
) -> None:
    whole = read_run_log(logs[name])
    replay = replay_rows(n_replay, stop_at)
    oracle, streamed = ReplayComparer(whole), ReplayComparer(scan_run_log(logs[name]))
    for comparer in (oracle, streamed):
        for row in replay:
            comparer.write(row)
        comparer.close()
    want, got = oracle.comparison(), streamed.comparison()
    assert got.cycles == want.cycles
    np.testing.assert_array_equal(got.rms, want.rms)
    np.testing.assert_array_equal(got.max, want.max)
    np.testing.assert_array_equal(streamed.resampled(), oracle.resampled())
    plotted, expected = streamed.recorded_plot(), PlotRows.of(whole)
    for field in ("time", "reference", "measured"):
        np.testing.assert_array_equal(getattr(plotted, field), getattr(expected, field))
    assert (plotted.stop_time, plotted.stop_reason) == (expected.stop_time, expected.stop_reason)


def test_a_log_out_of_time_order_is_refused_naming_the_line(tmp_path: Path) -> None:
    lines = log_text(5, gaps=False).splitlines()
    back = lines[5].split(",")
    back[1] = "0.001000"  # cycle 3 at 1 ms, after cycle 2 at 10 ms
    path = tmp_path / "run.csv"
    path.write_text("\n".join([*lines[:5], ",".join(back), *lines[6:]]) + "\n")
    with pytest.raises(RunLogError, match=r"run\.csv: line 6: time 0\.001 is before"):
        scan_run_log(path, chunk_rows=2)
    again = lines[5].split(",")
    again[1] = lines[4].split(",")[1]
    path.write_text("\n".join([*lines[:5], ",".join(again), *lines[6:]]) + "\n")
    with pytest.raises(RunLogError, match=r"line 6: time 0\.01 repeats"):
        scan_run_log(path)


# ----------------------------------------------------------------------------- memory
def fast_log(path: Path, n: int) -> None:
    """``n`` cycles of the smooth log, written in bulk (no gaps, a stop in the last 50)."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(HEADER + "\n")
        row = "%d,%.6f,%.6f,%s,%s," + ",".join(["%.6f"] * 12) + ",,,\n"
        for a in range(0, n, 10_000):
            t = np.arange(a, min(a + 10_000, n)) / RATE
            cells = np.hstack([wave(t + 1 / RATE + LEAD), wave(t), wave(t - 0.01), 0 * wave(t)])
            f.writelines(
                row % (a + i, t[i], t[i], "", "completed" if a + i == n - 1 else "", *cells[i])
                for i in range(t.size)
            )


def streaming_peak(path: Path, rows: int) -> int:
    """tracemalloc peak of the streaming replay pipeline short of the simulator (bytes),
    reading ``rows`` rows a chunk."""
    tracemalloc.start()
    try:
        scan = scan_run_log(path, chunk_rows=rows)
        logged_lookahead(scan, 1 / RATE, chunk_rows=rows)
        reference = LogReference(scan, chunk_rows=rows)
        comparer = ReplayComparer(scan, chunk_rows=rows)
        for a in range(0, scan.n_cycles, 1024):  # what a replay samples, in time order
            t = np.arange(a, min(a + 1024, scan.n_cycles)) / RATE
            reference.position(t + 1 / RATE + LEAD)
            q = reference.position(t)
            comparer.feed(t, q, np.zeros(t.size, dtype=bool))
        comparer.comparison()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak


@pytest.mark.timeout(900)
def test_the_streaming_pipelines_memory_does_not_grow_with_the_log(tmp_path: Path) -> None:
    # few fitted cycles and plotted points, so that the lookahead's knots and the plot's
    # rows stop growing early (at the defaults they stop growing past 2000 x 0.5 s of log,
    # 17 min at 200 Hz, and 20 000 cycles: too long here)
    short, long = tmp_path / "short.csv", tmp_path / "long.csv"
    fast_log(short, 6_000)
    fast_log(long, 24_000)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compare_module, "LEAD_FIT_CYCLES", 20)
        mp.setattr(compare_module, "PLOT_POINTS", 500)
        # chunks of 512 rows: both logs are many chunks long (the steady state)
        peak_short, peak_long = streaming_peak(short, 512), streaming_peak(long, 512)
    # a whole-log pipeline holds >= 8 (1 + 3 x 3) bytes a cycle: 1.4 MB more for the long one
    assert peak_long < peak_short + 400_000, (peak_short, peak_long)
    assert peak_long < 4_000_000
