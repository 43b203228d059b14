"""``hermite replay RUN.csv`` in bounded memory: bytes per logged cycle, and the same answers.

The memory oracle is tracemalloc's peak over the replay pipeline (read the log, its
reference as a motion, the recorded lookahead, the reference sampled at every cycle) divided
by the number of cycles: the log's own numbers are 8 bytes each, so a pipeline that keeps
nothing else per cycle stays within a small multiple of that, and a spline with per-knot
tables (~2.2 KB a knot) does not. The value oracles are scipy's CubicHermiteSpline through
the same knots and the batch resampling of :meth:`RunTrace.measured_at`.
"""

from __future__ import annotations

import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from drivers.run_log import (
    LogRow,
    ReplayComparer,
    RunLogWriter,
    RunTrace,
    compare_traces,
    plot_cycles,
    read_run_log,
    recorded_lookahead,
    reference_trajectory,
)

JOINTS = ("j0", "j1", "j2", "j3", "j4", "j5")
RATE = 200.0
LOOKAHEAD = 0.02


def wave(t: np.ndarray) -> np.ndarray:
    """A smooth reference, ``(M, 6)`` rad."""
    k = np.arange(1, 7)
    return 0.5 * np.sin(0.3 * k * t[:, None] + k)


def write_log(path: Path, n: int, *, stop_at: int | None = None) -> None:
    """A run log of ``n`` cycles as the streamer writes it (commands one period plus the
    lookahead ahead, measured lagging 10 ms), a controlled stop from cycle ``stop_at``."""
    t = np.arange(n) / RATE
    ref, cmd, meas = wave(t), wave(t + 1 / RATE + LOOKAHEAD), wave(t - 0.01)
    writer = RunLogWriter(path, JOINTS)
    for i in range(n):
        stopping = stop_at is not None and i >= stop_at
        flags = ("stopping",) if stopping else ("clamped",) if i % 97 == 0 else ()
        writer.write(
            LogRow(i, t[i], 100 + t[i], cmd[i], None if stopping else ref[i], meas[i],
                   np.zeros(6), flags, "completed" if i == n - 1 else "")
        )  # fmt: skip
    writer.close()


def pipeline_peak(path: Path) -> tuple[int, int]:
    """(cycles, tracemalloc peak bytes) of the replay pipeline short of the simulator."""
    tracemalloc.start()
    try:
        trace = read_run_log(path)
        reference = reference_trajectory(trace)
        recorded_lookahead(trace, 1 / RATE, reference)
        for a in range(0, trace.n_cycles, 4096):  # what a replay samples, cycle by cycle
            reference.position(trace.time[a : a + 4096])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return trace.n_cycles, peak


#: Bytes a cycle the pipeline may hold: the log's 1 + 3 x 6 numbers and the reference's 6
#: velocities are 200 bytes, its flags one; plus a fixed scratch (blocks of evaluations and
#: tangents, the lookahead search), whatever the length of the log.
BYTES_PER_CYCLE, SCRATCH = 220, 8_000_000


def test_the_replay_pipeline_keeps_a_few_hundred_bytes_a_cycle(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    write_log(path, 50_000)
    cycles, peak = pipeline_peak(path)
    assert cycles == 50_000
    assert peak < BYTES_PER_CYCLE * cycles + SCRATCH, f"{peak / cycles:.0f} bytes a cycle"


def test_reference_is_the_catmull_rom_spline_through_the_logged_reference(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.csv"
    write_log(path, 600, stop_at=500)
    trace = read_run_log(path)
    reference = reference_trajectory(trace)
    t, q = trace.time[:500], trace.reference[:500]  # the cycles before the stop
    v = np.zeros_like(q)
    v[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]  # Catmull–Rom, at rest at the ends
    oracle = CubicHermiteSpline(t, q, v)
    s = np.linspace(t[0], t[-1], 5001)
    for order in range(3):
        np.testing.assert_allclose(
            reference.evaluate(s, order), oracle(s, order), rtol=1e-9, atol=1e-9 * 10**order
        )
    assert reference.end_time == t[-1]


def test_long_reference_tangents_are_those_of_the_whole_log(tmp_path: Path) -> None:
    # more knots than one tangent block: the blocks join without a seam
    from drivers.run_log import compare
    from trajectory import tangents

    n = compare.TANGENT_BLOCK * 2 + 17
    t = np.arange(n) / RATE
    q = wave(t)
    trace = RunTrace(JOINTS, t, q, q, q, np.zeros(n, dtype=bool))
    reference = reference_trajectory(trace)
    np.testing.assert_array_equal(reference.velocities, tangents(t, q, "catmull-rom"))


def test_recorded_lookahead_reads_the_logged_lead(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    write_log(path, 3000)
    trace = read_run_log(path)
    assert recorded_lookahead(trace, 1 / RATE) == pytest.approx(LOOKAHEAD, abs=2e-4)
    assert trace.flags.has("clamped").sum() == len(range(0, 3000, 97))


def replay_trace(n: int, *, gaps: bool, stop_at: int | None) -> RunTrace:
    """A 'replay' at slightly different cycle times, some readings missing."""
    t = np.arange(n) / RATE + 0.0013
    meas = wave(t - 0.012)
    if gaps:
        meas[::13, 1] = np.nan
        meas[40:90, 2] = np.nan
        meas[:5, 3] = np.nan
        meas[-7:, 4] = np.nan
    stopping = np.zeros(n, dtype=bool)
    if stop_at is not None:
        stopping[stop_at:] = True
    return RunTrace(JOINTS, t, meas, meas, meas, stopping)


def batch_comparison(recorded: RunTrace, replayed: RunTrace) -> tuple[int, np.ndarray, np.ndarray]:
    """The comparison from first principles: resample the whole replay, then reduce."""
    sim = replayed.measured_at(recorded.time)
    live = ~recorded.stopping
    if replayed.stop_time is not None:
        live &= recorded.time < replayed.stop_time
    diff = sim - recorded.measured
    rms, mx = np.full(6, np.nan), np.full(6, np.nan)
    for k in range(6):
        d = diff[live, k]
        d = d[np.isfinite(d)]
        if d.size:
            rms[k], mx[k] = math.sqrt(float(np.mean(d * d))), float(np.abs(d).max())
    return int(live.sum()), rms, mx


@pytest.mark.parametrize(("gaps", "stop_at"), [(False, None), (True, None), (True, 8000)])
def test_comparing_row_by_row_equals_resampling_the_whole_replay(
    tmp_path: Path, gaps: bool, stop_at: int | None
) -> None:
    path = tmp_path / "run.csv"
    write_log(path, 9000, stop_at=8500)
    recorded = read_run_log(path)
    replayed = replay_trace(9100, gaps=gaps, stop_at=stop_at)
    cycles, rms, mx = batch_comparison(recorded, replayed)
    comparer = ReplayComparer(recorded)
    for i in range(replayed.n_cycles):  # as the replay's streamer hands them over
        measured = replayed.measured[i]
        comparer.write(
            LogRow(i, replayed.time[i], 0.0, measured, None, measured, None,
                   ("stopping",) if replayed.stopping[i] else ())
        )  # fmt: skip
    comparer.close()
    for got in (comparer.comparison(), compare_traces(recorded, replayed)):
        assert got.cycles == cycles
        np.testing.assert_allclose(got.rms, rms, rtol=1e-12)
        np.testing.assert_array_equal(got.max, mx)
    np.testing.assert_array_equal(
        comparer.resampled(), replayed.measured_at(recorded.time[plot_cycles(recorded)])
    )


def test_flags_are_small_codes_that_read_as_strings(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    write_log(path, 300, stop_at=290)
    flags = read_run_log(path).flags
    assert flags.codes.itemsize == 1
    assert flags[0] == "clamped"
    assert flags[1] == ""
    assert flags[-1] == "stopping"
    assert list(flags[289:]) == ["", *["stopping"] * 10]
    assert flags == tuple(flags)
    assert flags != tuple(flags)[:-1]
    assert sum("clamped" in f for f in flags) == len(range(0, 290, 97))
