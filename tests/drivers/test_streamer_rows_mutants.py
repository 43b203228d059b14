"""Mutants of the streamer's rows and cycles (tools/mutation.py, ``streamer_core``): each row
as the bus saw it, sinks that fail, stalls and overruns, the progress bar's total.
Setting and oracles as in ``test_streamer_mutants.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers import CycleInfo, StopReason, Streamer
from drivers.bus import JointState
from drivers.run_log import LogRow, LogWriteFailed
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, FakeBus, Rows, move
from tests.drivers.test_streamer_shutdown import StallingClock


class Moving(FakeBus):
    """Reports a velocity that differs from every position (to tell the columns apart)."""

    def read_state(self) -> JointState:
        s = super().read_state()
        return JointState(s.time, s.position, np.array([0.1, -0.2]), s.current, s.hardware_error)


def test_every_row_and_callback_is_the_cycle_as_the_bus_saw_it() -> None:
    clock = VirtualClock()
    bus = Moving(clock, LIMITS)
    sink = Rows()
    infos: list[CycleInfo] = []
    traj = move([[0, 0], [0.4, -0.3]])
    result = Streamer(bus, clock, sinks=[sink]).run(traj, on_cycle=infos.append)
    assert result.ok
    rows = sink.rows
    n = result.cycles
    assert len(rows) == len(infos) == len(bus.writes) == n
    assert sink.closed == 1
    for k, (row, info, (t_write, q)) in enumerate(zip(rows, infos, bus.writes, strict=True)):
        assert row.cycle == info.index == k
        assert row.time == pytest.approx(0.01 * k, abs=1e-12) == info.time
        assert row.clock == pytest.approx(t_write + 0.0005, abs=1e-12)  # after the read
        np.testing.assert_array_equal(row.command, q)
        np.testing.assert_array_equal(info.command, q)
        np.testing.assert_array_equal(row.measured, q)  # the FakeBus is where it was sent
        assert info.state is not None
        np.testing.assert_array_equal(info.state.position, q)
        np.testing.assert_array_equal(row.velocity, [0.1, -0.2])
        assert row.reference is not None
        np.testing.assert_allclose(row.reference, traj.position(min(row.time, traj.duration)))
        np.testing.assert_array_equal(info.reference, row.reference)
        assert not info.stopping
    assert [r.stop for r in rows] == [""] * (n - 1) + ["completed"]
    assert "done" in rows[-1].flags
    assert not any("done" in r.flags for r in rows[:-1])


def test_a_sink_that_fails_to_close_fails_a_completed_run_only() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[Rows(fail_on_close=True)]).run(traj)
    assert result.reason is StopReason.LOG_FAILED
    assert result.message == "cannot write the run log /mnt/usb/run.csv: No space left"
    streamer = Streamer(FakeBus(clock, LIMITS), clock, sinks=[Rows(fail_on_close=True)])

    def stop(info: CycleInfo) -> None:
        if info.time >= 0.2:
            streamer.stop()

    result = streamer.run(traj, on_cycle=stop)
    assert (result.reason, result.message) == (StopReason.STOP_REQUESTED, "Streamer.stop()")


def test_a_stall_skips_whole_periods_and_the_timeline_waits() -> None:
    # the sleep for deadline d wakes at d + 0.035: three periods are skipped (the next
    # deadline is d + 0.04), the cycle runs 5 ms late, the timeline does not jump
    clock = StallingClock(at=0.3, stall=0.035)
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[sink]).run(move([[0, 0], [0.4, -0.3]]))
    assert result.ok
    assert (result.missed_deadlines, result.overruns) == (3, 0)
    times = np.array([r.time for r in sink.rows])
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    clocks = np.array([r.clock for r in sink.rows])
    gaps = np.diff(clocks)
    k = int(np.argmax(gaps))
    assert gaps[k] == pytest.approx(0.045, abs=1e-12)  # 0.01 + the 0.035 stall
    assert gaps[k + 1] == pytest.approx(0.005, abs=1e-12)  # back on the grid
    np.testing.assert_allclose(np.delete(gaps, [k, k + 1]), 0.01, atol=1e-12)
    late = np.asarray(result.lateness)  # the samples, sorted (the order is the log's)
    assert len(late) == result.cycles
    assert late[-1] == pytest.approx(0.005, abs=1e-12)  # one cycle 5 ms late
    np.testing.assert_allclose(late[:-1], 0.0, atol=1e-12)
    periods = np.asarray(result.periods)  # wake to wake, sorted
    assert len(periods) == result.cycles - 1
    np.testing.assert_allclose(periods[[0, -1]], [0.005, 0.045], atol=1e-12)
    np.testing.assert_allclose(periods[1:-1], 0.01, atol=1e-12)


def test_a_cycle_that_overruns_its_period_is_counted() -> None:
    clock = VirtualClock()
    slow = {"at": 0.3}

    def once(t: float) -> BaseException | None:
        if slow["at"] is not None and t >= slow["at"]:
            slow["at"] = None  # type: ignore[assignment]
            clock.advance(0.012)  # this cycle's read takes more than a period
        return None

    result = Streamer(FakeBus(clock, LIMITS, read_fault=once), clock).run(
        move([[0, 0], [0.4, -0.3]])
    )
    assert result.ok
    # it ends 12.5 ms after its deadline: an overrun; the next cycle wakes 2.5 ms late (less
    # than a period: nothing skipped)
    assert (result.overruns, result.missed_deadlines) == (1, 0)
    assert float(np.max(result.lateness)) == pytest.approx(0.0025, abs=1e-12)


class FailsOnLastRow(Rows):
    """A sink whose disk fills up exactly at the run's last row."""

    def write(self, row: LogRow) -> None:
        if row.stop:
            raise LogWriteFailed(Path("/mnt/usb/run.csv"), OSError(28, "No space left"))
        super().write(row)


def test_a_log_that_fails_on_the_last_row_is_the_reason_the_run_ended() -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[FailsOnLastRow()]).run(traj)
    assert result.reason is StopReason.LOG_FAILED
    assert result.message == "cannot write the run log /mnt/usb/run.csv: No space left"
    streamer = Streamer(FakeBus(clock, LIMITS), clock, sinks=[FailsOnLastRow()])

    def stop(info: CycleInfo) -> None:
        if info.time >= 0.2:
            streamer.stop()

    result = streamer.run(traj, on_cycle=stop)  # a controlled stop whose last row is lost
    assert result.reason is StopReason.LOG_FAILED


def test_a_trace_only_when_recorded_and_the_log_path_given(tmp_path: Path) -> None:
    clock = VirtualClock()
    traj = move([[0, 0], [0.3, 0.2]])
    result = Streamer(FakeBus(clock, LIMITS), clock).run(traj)
    assert (result.trace, result.log_path) == (None, None)
    log = tmp_path / "run.csv"
    result = Streamer(FakeBus(clock, LIMITS), clock, record=True, log=log).run(traj)
    assert result.trace is not None
    assert len(result.trace.time) == result.cycles
    assert result.log_path == log


def test_the_progress_bar_shows_the_spliced_total(capsys: pytest.CaptureFixture[str]) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    streamer = Streamer(bus, clock, progress=True, sinks=[sink := Rows()])
    first = move([[0, 0], [0.9, -1.8]])  # about 2 s
    short = move([[0.05, -0.1], [0.1, -0.15]])  # a fraction of a second

    def on_cycle(info: CycleInfo) -> None:
        if info.time >= 0.2 and not streamer.splices:
            streamer.replace(short)

    result = streamer.run(first, on_cycle=on_cycle)
    assert result.ok, result.summary()
    last = capsys.readouterr().err.rstrip("\n").rsplit("\r", 1)[-1]
    total = float(last.split("/", 1)[1].split(" s", 1)[0])
    end = sink.rows[-1].time  # the first cycle at or after the timeline's end
    assert end < 1.0 < first.duration
    assert end - 0.06 <= total <= end + 0.05


class StallsTwice(VirtualClock):
    """The host stalls 35 ms in the sleep that reaches 0.3 s and 25 ms in the one at 0.6 s."""

    def __init__(self) -> None:
        super().__init__()
        self.stalls = [(0.3, 0.035), (0.6, 0.025)]

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        if self.stalls and self.now() >= self.stalls[0][0]:
            self.advance(self.stalls.pop(0)[1])


def test_skipped_periods_add_up_over_stalls() -> None:
    clock = StallsTwice()
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, sinks=[sink]).run(move([[0, 0], [0.5, -0.6]]))
    assert result.ok
    assert result.missed_deadlines == 3 + 2
    times = np.array([r.time for r in sink.rows])
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)  # the timeline waited both times


def test_the_progress_bar_shows_the_total_after_a_rejoin(
    capsys: pytest.CaptureFixture[str],
) -> None:
    clock = StallingClock(at=0.5, stall=0.3)  # the servos rest: the run rejoins from rest
    sink = Rows()
    result = Streamer(FakeBus(clock, LIMITS), clock, progress=True, sinks=[sink]).run(
        move([[0, 0], [0.9, -1.8]])
    )
    assert result.ok, result.summary()
    assert sum("rejoin" in r.flags for r in sink.rows) == 1
    last = capsys.readouterr().err.rstrip("\n").rsplit("\r", 1)[-1]
    total = float(last.split("/", 1)[1].split(" s", 1)[0])
    end = sink.rows[-1].time  # the first cycle at or after the (longer) timeline's end
    assert end - 0.06 <= total <= end + 0.05
