"""The run log's writer, reader, trace and comparisons, pinned where mutation testing found
them loose (tools/mutation.py). Oracles are written out by hand: the exact CSV text, the
interpolated values, the RMS of known differences, a lookahead planted in synthetic logs.
"""

from __future__ import annotations

import dataclasses
import errno
import io
from pathlib import Path

import numpy as np
import pytest

from drivers.run_log import (
    LogRow,
    LogWriteFailed,
    RunLogError,
    RunLogWriter,
    RunTrace,
    TraceRecorder,
    compare_traces,
    is_run_log,
    read_run_log,
    recorded_lookahead,
    reference_trajectory,
)
from trajectory import CubicHermite, InvalidInput

A = np.array


# --- writer: the exact text, flushed per row ------------------------------------------------


def test_the_csv_text_of_every_column(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    writer = RunLogWriter(path, ("a", "b"))
    assert path.read_bytes().decode() == (
        "cycle,time,clock,flags,stop,a:cmd,b:cmd,a:ref,b:ref,a:meas,b:meas,a:vel,b:vel,"
        "a:err,b:err\r\n"
    )
    writer.write(LogRow(0, 0.0, 5.0, A([0.1, 0.2]), A([0.5, 0.25]), A([0.25, 0.5]), A([1.0, -2.0])))
    # flushed: another reader sees the row before close()
    assert path.read_text().splitlines()[1] == (
        "0,0.000000,5.000000,,,0.100000,0.200000,0.500000,0.250000,0.250000,0.500000,"
        "1.000000,-2.000000,0.250000,-0.250000"
    )
    writer.write(LogRow(1, 0.01, 5.01, A([0.3, 0.4]), A([0.1, 0.2]), None, flags=("a", "b")))
    writer.write(LogRow(2, 0.02, 5.02, A([0.3, 0.4]), None, A([0.1, 0.2]), stop="done"))
    lines = path.read_text().splitlines()
    assert lines[2] == "1,0.010000,5.010000,a;b,,0.300000,0.400000,0.100000,0.200000,,,,,,"
    assert lines[3] == "2,0.020000,5.020000,,done,0.300000,0.400000,,,0.100000,0.200000,,,,"
    writer.close()
    writer.close()  # a second close does nothing


class _Failing(io.StringIO):
    def __init__(self, fail_on: str, cause: OSError) -> None:
        super().__init__()
        self.fail_on, self.cause, self.writes = fail_on, cause, 0

    def write(self, s: str) -> int:
        self.writes += 1
        if self.fail_on == "write" and self.writes > 1:
            raise self.cause
        return super().write(s)

    def close(self) -> None:
        if self.fail_on == "close":
            raise self.cause
        super().close()


def test_a_failed_write_names_the_file_and_later_writes_are_skipped() -> None:
    f = _Failing("write", OSError(errno.ENOSPC, "No space left on device"))
    writer = RunLogWriter("/logs/run.csv", ("a",), file=f)
    row = LogRow(0, 0.0, 0.0, A([0.0]))
    with pytest.raises(LogWriteFailed) as info:
        writer.write(row)
    assert str(info.value) == "cannot write the run log /logs/run.csv: No space left on device"
    assert info.value.path == Path("/logs/run.csv")
    assert info.value.cause is f.cause
    n = f.writes
    writer.write(row)  # abandoned: no error, nothing written
    writer.close()
    assert f.writes == n


def test_a_failed_close_is_reported() -> None:
    writer = RunLogWriter("run.csv", ("a",), file=_Failing("close", OSError("disk gone")))
    with pytest.raises(LogWriteFailed, match=r"cannot write the run log run\.csv: disk gone"):
        writer.close()


def test_a_log_that_cannot_be_created_is_reported(tmp_path: Path) -> None:
    with pytest.raises(LogWriteFailed, match="cannot write the run log"):
        RunLogWriter(tmp_path / "no" / "such" / "dir.csv", ("a",))


def test_the_cause_without_strerror_still_says_something() -> None:
    assert str(LogWriteFailed(Path("x.csv"), OSError("boom"))) == (
        "cannot write the run log x.csv: boom"
    )
    assert (
        str(LogWriteFailed(Path("x.csv"), OSError())) == "cannot write the run log x.csv: OSError"
    )


# --- recorder and trace ---------------------------------------------------------------------


def test_the_recorder_keeps_many_rows_and_the_last_stop_reason() -> None:
    rec = TraceRecorder(("a",))
    for i in range(150):  # past the first block of 64 rows, twice
        ref = None if i == 7 else A([i * 0.5])
        rec.write(LogRow(i, i * 0.01, 0.0, A([float(i)]), ref, A([-float(i)]),
                         stop="late" if i == 100 else ""))  # fmt: skip
    trace = rec.trace()
    assert trace.n_cycles == 150
    np.testing.assert_allclose(trace.time, np.arange(150) * 0.01)
    np.testing.assert_array_equal(trace.command[:, 0], np.arange(150.0))
    np.testing.assert_array_equal(trace.measured[:, 0], -np.arange(150.0))
    assert np.isnan(trace.reference[7, 0])
    assert trace.reference[8, 0] == 4.0
    assert trace.stop_reason == "late"
    assert trace.stop_time is None


def _trace(**kw: object) -> RunTrace:
    base: dict[str, object] = {
        "joint_names": ("a", "b"),
        "time": A([0.0, 1.0, 2.0, 3.0]),
        "command": A([[0.0, 10.0], [1.0, 11.0], [2.0, 12.0], [3.0, 13.0]]),
        "reference": A([[0.0, 10.0], [1.0, 11.0], [2.0, 12.0], [3.0, 13.0]]),
        "measured": A([[0.5, 9.0], [np.nan, 9.5], [2.5, np.nan], [3.5, np.nan]]),
        "stopping": A([False, False, True, True]),
    }
    base.update(kw)
    return RunTrace(**base)  # type: ignore[arg-type]


def test_error_stop_time_and_reorder() -> None:
    trace = _trace()
    np.testing.assert_array_equal(trace.error[0], [-0.5, 1.0])
    assert trace.stop_time == 2.0
    assert trace.reorder(("a", "b")) is trace
    swapped = trace.reorder(("b", "a"))
    assert swapped.joint_names == ("b", "a")
    np.testing.assert_array_equal(swapped.command[:, 0], trace.command[:, 1])
    np.testing.assert_array_equal(swapped.reference[:, 1], trace.reference[:, 0])
    np.testing.assert_array_equal(swapped.measured[0], [9.0, 0.5])


def test_measured_at_bridges_gaps_and_is_nan_outside_the_readings() -> None:
    out = _trace().measured_at([-0.5, 0.0, 1.0, 1.5, 3.0, 3.5])
    # a: readings at 0, 2, 3 (1 missing, bridged); b: readings at 0 and 1 only
    np.testing.assert_allclose(out[:, 0], [np.nan, 0.5, 1.5, 2.0, 3.5, np.nan])
    np.testing.assert_allclose(out[:, 1], [np.nan, 9.0, 9.5, np.nan, np.nan, np.nan])
    one = _trace(measured=A([[0.5, np.nan], [np.nan, np.nan], [np.nan, 1.0], [np.nan, np.nan]]))
    assert np.isnan(one.measured_at([0.0, 2.0])).all()  # one reading is no span


def test_from_rows_marks_the_stop_and_leaves_unknowns_nan() -> None:
    trace = RunTrace.from_rows(
        ("a",), [(0.0, [1.0], None, [0.5], False), (0.5, [2.0], [2.0], None, True)], stop_reason="x"
    )
    np.testing.assert_array_equal(trace.stopping, [False, True])
    assert trace.flags == ("", "stopping")
    assert np.isnan(trace.reference[0, 0])
    assert np.isnan(trace.measured[1, 0])
    assert (trace.stop_reason, trace.stop_time, trace.truncated) == ("x", 0.5, False)


# --- reader ---------------------------------------------------------------------------------

HEADER = "cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas,a:vel,a:err\n"


def test_a_ragged_row_is_named() -> None:
    with pytest.raises(RunLogError) as info:
        read_run_log(io.StringIO(HEADER + "0,0,0,,,1,1,1,1\n"))
    assert str(info.value) == "<log>: line 2: 9 cells, the header has 10"


@pytest.mark.parametrize(
    ("header", "message"),
    [
        ("cycle,time,clock,stop,a:cmd\n", "<log>: line 1: no 'flags' column; is this a run log?"),
        ("time,flags,stop,a:ref\n", "<log>: line 1: no '<joint>:cmd' columns; is this a run log?"),
        ("time,flags,stop,a:cmd,b:cmd,a:ref\n", "<log>: line 1: missing column(s) b:ref"),
        (
            "time,flags,stop,a:cmd,a:ref,b:cmd,b:ref\n",
            "<log>: line 1: missing column(s) a:meas, b:meas",
        ),
    ],
)
def test_a_bad_header_is_named(header: str, message: str) -> None:
    with pytest.raises(RunLogError) as info:
        read_run_log(io.StringIO(header))
    assert str(info.value) == message


def test_cells_are_stripped_and_blank_ones_are_nan(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_text(HEADER + "0, 0.5 ,5,, ,  ,1.0,,0,0\n1,1.0,5,stopping,done,2,2,2,0,0\n")
    trace = read_run_log(path)
    assert trace.time.tolist() == [0.5, 1.0]
    assert np.isnan(trace.command[0, 0])
    assert np.isnan(trace.measured[0, 0])
    assert (trace.stop_reason, trace.truncated) == ("done", False)
    path.write_text(HEADER + "0,0,5,,,0,x,0,0,0\n")
    with pytest.raises(RunLogError, match=r"run\.csv: line 2, column 'a:ref': 'x'"):
        read_run_log(path)


def test_a_row_cut_off_mid_way_is_left_out_and_flagged() -> None:
    trace = read_run_log(io.StringIO(HEADER + "0,0,5,,,1,1,1,0,0\n1,0.01,5,,,2,2,2"))
    assert (trace.n_cycles, trace.truncated) == (1, True)
    whole = read_run_log(io.StringIO(HEADER + "0,0,5,,,1,1,1,0,0\r\n"))
    assert (whole.n_cycles, whole.truncated) == (1, False)


def test_is_run_log_rejects_undecodable_and_headerless_files(tmp_path: Path) -> None:
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00garbage")
    (tmp_path / "empty.csv").write_text("")
    assert not is_run_log(tmp_path / "bin.csv")
    assert not is_run_log(tmp_path / "empty.csv")


# --- comparisons ----------------------------------------------------------------------------


def test_reference_trajectory_skips_the_stop_and_unknown_references() -> None:
    ref = A([[0.0, 0.0], [1.0, 2.0], [np.nan, np.nan], [3.0, 6.0], [9.0, 9.0]])
    trace = _trace(
        time=A([0.0, 1.0, 2.0, 3.0, 4.0]),
        command=ref,
        reference=ref,
        measured=ref,
        stopping=A([False, False, False, False, True]),
    )
    traj = reference_trajectory(trace)
    np.testing.assert_array_equal(traj.times, [0.0, 1.0, 3.0])
    assert traj.joint_names == ("a", "b")
    np.testing.assert_allclose(traj.position(1.0), [1.0, 2.0])


def test_reference_trajectory_needs_two_cycles() -> None:
    trace = _trace(reference=A([[0.0, 0.0], [np.nan, 1.0], [2.0, 2.0], [3.0, 3.0]]))
    with pytest.raises(InvalidInput, match="fewer than two cycles with a reference"):
        reference_trajectory(trace)


def test_compare_traces_rms_and_max_over_the_live_cycles() -> None:
    recorded = _trace(
        measured=A([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
        stopping=A([False, False, False, True]),
    )
    replayed = _trace(
        measured=A([[0.3, np.nan], [-0.4, np.nan], [5.0, np.nan], [7.0, np.nan]]),
        stopping=A([False, False, True, True]),
    )
    cmp = compare_traces(recorded, replayed)
    # live: recorded not stopping (0, 1, 2) and before the replay's stop at 2.0 (0, 1)
    assert cmp.cycles == 2
    assert cmp.joint_names == ("a", "b")
    np.testing.assert_allclose(cmp.rms, [np.sqrt((0.09 + 0.16) / 2), np.nan])
    np.testing.assert_allclose(cmp.max, [0.4, np.nan])


def _planted(lookahead: float, period: float = 0.01) -> RunTrace:
    t = np.arange(0.0, 3.0, period)
    ref = np.stack([np.sin(t), 0.5 * np.cos(2 * t)], axis=1)
    lead = t + period + lookahead
    cmd = np.stack([np.sin(lead), 0.5 * np.cos(2 * lead)], axis=1)
    flags = tuple("clamped" if i == 50 else "" for i in range(t.size))
    cmd[50] = 99.0  # a clamped cycle is not fitted
    return _trace(time=t, command=cmd, reference=ref, measured=ref, stopping=t > 2.8, flags=flags)


@pytest.mark.parametrize("lookahead", [0.0, 0.0123, 0.01234, 0.05])
def test_recorded_lookahead_finds_the_planted_one(lookahead: float) -> None:
    found = recorded_lookahead(_planted(lookahead), 0.01)
    assert found == pytest.approx(lookahead, abs=2e-4)
    assert found == round(found, 4)  # reported to 0.1 ms


def test_recorded_lookahead_of_a_run_at_rest_is_zero() -> None:
    trace = _trace(
        time=A([0.0, 1.0]),
        command=np.zeros((2, 2)),
        reference=np.zeros((2, 2)),
        measured=np.zeros((2, 2)),
        stopping=A([False, False]),
    )
    ref = CubicHermite([0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 2)))
    assert recorded_lookahead(trace, 0.01, reference=ref) == 0.0


# --- second pass: what the first run of tools/mutation.py left alive -----------------------


def test_a_failed_write_closes_the_file_even_when_close_fails_too() -> None:
    class Broken(_Failing):
        def close(self) -> None:
            self.closed_once = True
            raise OSError("close failed too")

    f = Broken("write", OSError("write failed"))
    writer = RunLogWriter("run.csv", ("a",), file=f)
    with pytest.raises(LogWriteFailed, match="write failed"):
        writer.write(LogRow(0, 0.0, 0.0, A([0.0])))
    assert f.closed_once


def test_a_failed_write_closes_the_file() -> None:
    f = _Failing("write", OSError("write failed"))
    writer = RunLogWriter("run.csv", ("a",), file=f)
    with pytest.raises(LogWriteFailed):
        writer.write(LogRow(0, 0.0, 0.0, A([0.0])))
    assert f.closed


def test_a_log_that_cannot_be_created_carries_its_path(tmp_path: Path) -> None:
    path = tmp_path / "no" / "dir.csv"
    with pytest.raises(LogWriteFailed) as info:
        RunLogWriter(path, ("a",))
    assert info.value.path == path
    assert str(path) in str(info.value)


def test_an_empty_recording_is_an_empty_trace_of_its_joints() -> None:
    trace = TraceRecorder(("a", "b")).trace()
    assert trace.joint_names == ("a", "b")
    assert (trace.n_cycles, trace.stop_reason, trace.truncated) == (0, "", False)
    assert trace.stopping.dtype == np.bool_
    assert trace.command.shape == (0, 2)


def test_reorder_with_a_missing_joint_names_the_log() -> None:
    with pytest.raises(InvalidInput) as info:
        _trace().reorder(("a", "c"))
    assert str(info.value).startswith("the run log: joints do not match")


def test_measured_at_a_scalar_time() -> None:
    np.testing.assert_allclose(_trace().measured_at(0.0), [[0.5, 9.0]])


def test_from_rows_keeps_every_column() -> None:
    trace = RunTrace.from_rows(
        ("a",), [(0.0, [1.0], [2.0], [3.0], False), (1.0, [4.0], [5.0], [6.0], False)]
    )
    assert trace.joint_names == ("a",)
    assert (trace.stop_reason, trace.stop_time) == ("", None)
    np.testing.assert_array_equal(trace.command[:, 0], [1.0, 4.0])
    np.testing.assert_array_equal(trace.reference[:, 0], [2.0, 5.0])
    np.testing.assert_array_equal(trace.measured[:, 0], [3.0, 6.0])


def test_a_log_without_a_stop_reason_reads_empty(tmp_path: Path) -> None:
    trace = read_run_log(io.StringIO(HEADER + "0,0,5,,,1,1,1,0,0\n"))
    assert trace.stop_reason == ""


def test_an_open_file_is_named_by_its_name_in_errors(tmp_path: Path) -> None:
    path = tmp_path / "named.csv"
    path.write_text(HEADER + "0,0,5,,,1,1\n")
    with path.open(newline="") as f, pytest.raises(RunLogError) as info:
        read_run_log(f)
    assert str(info.value).startswith(f"{path}: line 2:")


@pytest.mark.parametrize("column", ["a:cmd", "a:meas"])
def test_a_bad_cell_in_any_group_names_its_line(column: str) -> None:
    cells = {"a:cmd": "0,0,5,,,x,1,1,0,0\n", "a:meas": "0,0,5,,,1,1,x,0,0\n"}[column]
    with pytest.raises(RunLogError) as info:
        read_run_log(io.StringIO(HEADER + "0,0,5,,,1,1,1,0,0\n" + cells))
    assert str(info.value) == f"<log>: line 3, column {column!r}: 'x' is not a number"


def test_a_log_with_carriage_return_line_ends_is_whole(tmp_path: Path) -> None:
    path = tmp_path / "cr.csv"
    path.write_bytes((HEADER + "0,0,5,,,1,1,1,0,0\n").replace("\n", "\r").encode())
    trace = read_run_log(path)
    assert (trace.n_cycles, trace.truncated) == (1, False)


def test_reference_trajectory_of_exactly_two_cycles() -> None:
    trace = _trace(reference=A([[0.0, 0.0], [1.0, 1.0], [np.nan, 2.0], [np.nan, 3.0]]))
    assert reference_trajectory(trace).times.tolist() == [0.0, 1.0]
    with pytest.raises(InvalidInput) as info:
        reference_trajectory(_trace(reference=np.full((4, 2), np.nan)))
    assert str(info.value) == "the run log has fewer than two cycles with a reference to replay"


def test_compare_traces_subtracts_and_leaves_out_recorded_stops() -> None:
    recorded = _trace(
        measured=A([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]),
        stopping=A([False, True, False, False]),
    )
    replayed = _trace(
        measured=A([[1.5, 0.0], [9.0, 0.0], [0.5, 0.0], [1.0, 0.0]]),
        stopping=A([False, False, False, True]),
    )
    cmp = compare_traces(recorded, replayed)
    # live: cycles 0 and 2 (1 is a recorded stop, 3 is the replay's stop): |diff| 0.5, 0.5
    assert cmp.cycles == 2
    np.testing.assert_allclose(cmp.rms, [0.5, 0.0])
    np.testing.assert_allclose(cmp.max, [0.5, 0.0])


def test_recorded_lookahead_ignores_stops_and_unknown_commands() -> None:
    trace = _planted(0.02)
    cmd = trace.command.copy()
    cmd[trace.stopping] = 0.0  # a stop holds still: nothing like the reference ahead
    cmd[10:12] = np.nan  # cycles without a command
    trace = _trace(
        time=trace.time,
        command=cmd,
        reference=trace.reference,
        measured=trace.measured,
        stopping=trace.stopping,
        flags=trace.flags,
    )
    lead = recorded_lookahead(trace, 0.01)
    assert lead == pytest.approx(0.02, abs=2e-4)
    assert lead == round(lead, 4)  # reported to 0.1 ms


def test_recorded_lookahead_of_a_short_run_searches_half_its_duration() -> None:
    period = 0.005
    t = np.arange(0.0, 0.4, period)
    ref = np.stack([np.sin(3 * t), t**2], axis=1)
    lead = t + period + 0.1
    cmd = np.stack([np.sin(3 * lead), lead**2], axis=1)
    trace = _trace(time=t, command=cmd, reference=ref, measured=ref, stopping=t < 0)
    assert recorded_lookahead(trace, period) == pytest.approx(0.1, abs=5e-4)


def test_recorded_lookahead_uses_a_given_reference_and_spreads_a_long_run() -> None:
    period = 0.001
    t = np.arange(0.0, 3.0, period)  # 3000 cycles: more than the fit takes
    q = np.stack([np.sin(t), np.cos(t)], axis=1)
    lead = t + period + 0.03
    cmd = np.stack([np.sin(lead), np.cos(lead)], axis=1)
    ref = CubicHermite(t, q, np.stack([np.cos(t), -np.sin(t)], axis=1))
    # the trace's own reference column is unknown: only the given reference can be used
    trace = _trace(
        time=t, command=cmd, reference=np.full_like(q, np.nan), measured=q, stopping=t < 0
    )
    assert recorded_lookahead(trace, period, reference=ref) == pytest.approx(0.03, abs=2e-4)


def test_recorded_lookahead_needs_two_fitted_cycles() -> None:
    trace = _planted(0.02)
    n = trace.n_cycles
    for keep in (2, 1):
        flags = tuple("" if i in (100, 160)[:keep] else "clamped" for i in range(n))
        clamped = dataclasses.replace(trace, flags=flags)
        expected = 0.02 if keep == 2 else 0.0
        assert recorded_lookahead(clamped, 0.01) == pytest.approx(expected, abs=2e-4)


def test_an_indented_comment_line_is_skipped() -> None:
    trace = read_run_log(io.StringIO(HEADER + "   # a note\n" + "0,0,5,,,1,1,1,0,0\n"))
    assert trace.n_cycles == 1


def test_plot_run_hands_plot_tracking_the_decimated_run(monkeypatch: pytest.MonkeyPatch) -> None:
    import trajectory.plot
    from drivers.run_log import compare, plot_run

    calls: list[tuple[tuple[object, ...], dict[str, object]]] = []
    monkeypatch.setattr(
        trajectory.plot, "plot_tracking", lambda *a, **k: calls.append((a, k)) or "figure"
    )
    n = 7
    t = np.arange(n) * 0.5
    q = np.stack([t, -t], axis=1)
    trace = _trace(
        time=t, command=q, reference=q, measured=q + 1.0, stopping=t >= 2.5, stop_reason="halt"
    )
    other = _trace(time=t, command=q, reference=q, measured=q + 2.0, stopping=t < 0)
    monkeypatch.setattr(compare, "PLOT_POINTS", 3)  # 7 cycles: every 3rd is drawn
    fig = plot_run(trace, tolerance=[0.1, 0.2], compare={"replay": other}, title="run")
    assert fig == "figure"
    (time, reference, measured), kw = calls[-1]
    np.testing.assert_array_equal(time, [0.0, 1.5, 3.0])
    np.testing.assert_array_equal(reference, q[::3])
    assert list(measured) == ["measured", "replay"]  # type: ignore[call-overload]
    np.testing.assert_array_equal(measured["measured"], q[::3] + 1.0)  # type: ignore[index]
    np.testing.assert_allclose(measured["replay"], q[::3] + 2.0)  # type: ignore[index]
    assert kw == {
        "joint_names": ("a", "b"),
        "tolerance": [0.1, 0.2],
        "events": [(2.5, "controlled stop: halt")],
        "title": "run",
    }
    monkeypatch.setattr(compare, "PLOT_POINTS", 100)  # short run: every cycle, default label
    plot_run(_trace(stop_reason=""), label="sim")
    (time, _, measured), kw = calls[-1]
    np.testing.assert_array_equal(time, [0.0, 1.0, 2.0, 3.0])
    assert list(measured) == ["sim"]  # type: ignore[call-overload]
    assert kw["events"] == [(2.0, "controlled stop: stop")]
    plot_run(_trace(stopping=np.zeros(4, dtype=bool)))
    (_, _, measured), kw = calls[-1]
    assert list(measured) == ["measured"]  # type: ignore[call-overload]
    assert kw["events"] == []
