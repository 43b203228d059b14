"""The run log's chunked reader, windowed reference and replay comparer, pinned where
mutation testing found them loose (tools/mutation.py, module ``run_log``).

Oracles: values and counts worked out by hand from small traces; the whole-log
reference (:func:`reference_trajectory`) for the windowed one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drivers.run_log import (
    LogRow,
    ReplayComparer,
    RunTrace,
    compare_traces,
    read_run_log,
    reference_trajectory,
)
from drivers.run_log.trace import FlagColumn
from drivers.run_log.window import LogReference, scan_run_log
from tests.drivers.test_run_log_stream import N_LOG, RATE, log_text

A = np.array


def _trace(n: int, measured: np.ndarray, stopping: np.ndarray | None = None) -> RunTrace:
    t = np.arange(n, dtype=float)
    col = t[:, None]
    return RunTrace(
        joint_names=("a",),
        time=t,
        command=col.copy(),
        reference=col.copy(),
        measured=measured.reshape(n, 1),
        stopping=np.zeros(n, dtype=bool) if stopping is None else stopping,
    )


def test_replay_rows_written_one_by_one_leave_out_stops_and_missing_readings() -> None:
    # recorded 1.0 throughout; replay 1.5, (no reading), 0.5, 4.0 stopping. The replay is
    # resampled linearly at the recorded times: 1.0 at cycle 1; cycle 3 is the replay's
    # stop. |diff| 0.5, 0, 0.5 over 3 cycles
    comparer = ReplayComparer(_trace(4, A([1.0, 1.0, 1.0, 1.0])))
    rows = [
        LogRow(0, 0.0, 0.0, A([0.0]), None, A([1.5])),
        LogRow(1, 1.0, 0.0, A([0.0]), None, None),
        LogRow(2, 2.0, 0.0, A([0.0]), None, A([0.5])),
        LogRow(3, 3.0, 0.0, A([0.0]), None, A([4.0]), flags=("stopping",)),
    ]
    for row in rows:
        comparer.write(row)
    comparer.close()
    cmp = comparer.comparison()
    assert cmp.cycles == 3
    np.testing.assert_allclose(cmp.rms, [np.sqrt(0.5 / 3)])
    np.testing.assert_allclose(cmp.max, [0.5])


def test_a_one_cycle_recording_is_compared() -> None:
    cmp = compare_traces(_trace(1, A([0.25])), _trace(1, A([1.0])))
    assert cmp.cycles == 1
    np.testing.assert_allclose(cmp.max, [0.75])


def test_every_block_of_a_long_replay_is_compared() -> None:
    # 9000 cycles, past two blocks of 4096: the only difference is the last cycle's
    n = 9000
    replay = np.zeros(n)
    replay[-1] = 0.7
    cmp = compare_traces(_trace(n, np.zeros(n)), _trace(n, replay))
    assert cmp.cycles == n
    np.testing.assert_allclose(cmp.max, [0.7])
    np.testing.assert_allclose(cmp.rms, [0.7 / np.sqrt(n)])


def test_flag_columns_slice_compare_and_print() -> None:
    col = FlagColumn.of(["", "stopping", "", "read_failed"])
    assert col.codes.dtype == np.uint8  # a byte a cycle for up to 256 distinct flag strings
    part = col[1:3]
    assert isinstance(part, FlagColumn)
    assert tuple(part) == ("stopping", "")
    assert col == ("", "stopping", "", "read_failed")
    assert (col == ("", "stopping", "", "clamped")) is False
    assert (col == ("", "stopping")) is False
    eight = FlagColumn.of(["x"] * 8)
    assert repr(eight) == f"FlagColumn({('x',) * 8!r})"
    assert repr(FlagColumn.of(["x"] * 9)) == "FlagColumn(<9>)"


def test_the_windowed_samplers_named_derivatives_are_the_whole_samplers(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.csv"
    path.write_text(log_text(N_LOG))
    whole = reference_trajectory(read_run_log(path))
    sampler = LogReference(scan_run_log(path, chunk_rows=50), chunk_rows=50).sampler()
    oracle = whole.sampler()
    for t in (np.arange(0, N_LOG, 7) / RATE + 0.0013).tolist():
        p, v, a = oracle.state(t)
        np.testing.assert_allclose(sampler.position(t), p, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sampler.velocity(t), v, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sampler.acceleration(t), a, rtol=1e-12, atol=1e-15)


def test_a_reading_missing_across_a_block_boundary_is_resampled_from_both_sides() -> None:
    # the replay reads 0.001 t, except at cycles 4094-4096 (the end of the first block
    # of 4096 and the start of the next): resampled linearly from cycles 4093 and 4097,
    # 0.001 t there too. The recording is 0.001 t, 0.3 more at cycle 4096: max 0.3
    n = 9000
    t = np.arange(n, dtype=float)
    replay = 0.001 * t
    replay[4094:4097] = np.nan
    recorded = 0.001 * t
    recorded[4096] += 0.3
    cmp = compare_traces(_trace(n, recorded), _trace(n, replay))
    assert cmp.cycles == n
    np.testing.assert_allclose(cmp.max, [0.3], rtol=1e-9)
    np.testing.assert_allclose(cmp.rms, [0.3 / np.sqrt(n)], rtol=1e-9)
