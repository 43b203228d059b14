"""Every way a run ends goes through one shutdown path (virtual time, a fake bus).

Signals, a stop request, a failing callback, a log that cannot be written and a host stall
each end in a controlled stop within the acceleration limits (or, for a repeated signal,
the servos told to hold where they are), and the log's last row names the reason. The
oracle for "within the limits" is the commands as the servos receive them: the velocity
between consecutive goals, taken as 0 after a gap of more than a period (the servos reach
the last goal and wait there), changes by at most ``a_max * period`` per cycle.
"""

from __future__ import annotations

import io
import signal
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from drivers import StopReason, Streamer
from drivers.run_log import LogWriteFailed, RunLogWriter, read_run_log
from drivers.streamer import SERVOS_AT_REST_AFTER
from sim import VirtualClock
from tests.drivers._fake_bus import LIMITS, NAMES, FakeBus, move
from trajectory.errors import InvalidInput

PERIOD = 0.01
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT]


def velocity_steps(
    writes: list[tuple[float, NDArray[np.float64]]], start: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per cycle and joint: |change of the commanded velocity|, rad/s (see the module).

    The servos start at rest at ``start``; each goal is meant for one period after it is
    sent; after a gap of ``SERVOS_AT_REST_AFTER`` or more they rest at the last goal.
    """
    times = np.array([writes[0][0] - PERIOD] + [t for t, _ in writes])
    q = np.vstack([start] + [c for _, c in writes])
    v = np.diff(q, axis=0) / PERIOD  # the velocity each goal asks for
    before = np.vstack([np.zeros(q.shape[1]), v[:-1]])  # the velocity it starts from
    before[np.diff(times) >= SERVOS_AT_REST_AFTER] = 0.0  # a stall: at rest at the last goal
    return np.abs(v - before)


def assert_acceleration_limited(bus: FakeBus) -> None:
    bound = np.asarray(LIMITS.acceleration) * PERIOD * (1 + 1e-6) + 1e-9
    steps = velocity_steps(bus.writes, np.zeros(len(NAMES)))
    worst = np.unravel_index(np.argmax(steps / bound), steps.shape)
    assert np.all(steps <= bound), (worst, steps[worst], bound)


def signal_at(clock: VirtualClock, at: float, *signums: signal.Signals):  # type: ignore[no-untyped-def]
    """An on_cycle callback that raises ``signums`` one per cycle from time ``at`` on."""
    pending = list(signums)

    def on_cycle(info: object) -> None:
        if pending and clock.now() >= at:
            signal.raise_signal(pending.pop(0))

    return on_cycle


@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: s.name)
def test_a_stop_signal_is_a_controlled_stop_with_the_reason_logged(
    tmp_path: Path, signum: signal.Signals
) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    log = tmp_path / "run.csv"
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    streamer = Streamer(bus, clock, log=log, record=True)
    result = streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=signal_at(clock, 0.6, signum))
    assert result.reason is StopReason.INTERRUPTED
    assert result.message == ("Ctrl-C" if signum == signal.SIGINT else signum.name)
    assert result.signal == signum
    assert not result.forced
    assert {s: signal.getsignal(s) for s in SIGNALS} == previous  # handlers restored
    assert_acceleration_limited(bus)
    assert result.trace is not None
    assert result.trace.stopping[-1]
    np.testing.assert_allclose(bus.writes[-1][1], bus.writes[-2][1])  # at rest at the end
    rows = read_run_log(log)
    assert rows.stop_reason == "interrupted"
    assert bus.held == 0  # torque is the bus's close (off, or hold), not the streamer's
    assert bus.torque_off == []


def test_the_same_signal_again_holds_position_and_ends_the_run(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    log = tmp_path / "run.csv"
    on_cycle = signal_at(clock, 0.6, signal.SIGTERM, signal.SIGTERM)
    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.9, -1.8]]), on_cycle=on_cycle)
    assert result.reason is StopReason.INTERRUPTED
    assert result.forced
    assert result.message.startswith("SIGTERM again during the controlled stop (SIGTERM)")
    assert "torque on" in result.message
    assert bus.held == 1  # told to hold where they are; torque never switched off
    assert bus.torque_off == []
    text = log.read_text().splitlines()
    assert text[-1].split(",")[3:5] == ["forced", "interrupted"]


def test_a_third_signal_escalates_after_the_log_says_so(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    log = tmp_path / "run.csv"
    previous = signal.getsignal(signal.SIGINT)
    streamer = Streamer(bus, clock, log=log)

    def three_at_once(info: object) -> None:
        if clock.now() >= 0.6:
            for _ in range(3):
                signal.raise_signal(signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        streamer.run(move([[0, 0], [0.9, -1.8]]), on_cycle=three_at_once)
    assert signal.getsignal(signal.SIGINT) is previous
    assert bus.held == 1  # held, not torque off
    assert read_run_log(log).stop_reason == "interrupted"


def test_a_failing_callback_stops_in_control_and_is_named(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    log = tmp_path / "run.csv"
    calls = {"n": 0}

    def broken(info: object) -> None:
        calls["n"] += 1
        if clock.now() >= 0.6:
            raise ZeroDivisionError("oops")

    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.9, -1.8]]), on_cycle=broken)
    assert result.reason is StopReason.CALLBACK_FAILED
    assert result.message == "the on_cycle callback raised ZeroDivisionError: oops"
    assert calls["n"] == 61  # not called again after it failed
    assert_acceleration_limited(bus)
    assert read_run_log(log).stop_reason == "callback_failed"


class FullDisk(io.StringIO):
    """A text file that takes ``room`` characters, then fails as a full disk does."""

    def __init__(self, room: int) -> None:
        super().__init__()
        self.room = room
        self.name = "full.csv"

    def write(self, text: str) -> int:
        if self.tell() + len(text) > self.room:
            raise OSError(28, "No space left on device")
        return super().write(text)

    def close(self) -> None:
        self.saved = self.getvalue()
        super().close()


def test_a_log_that_cannot_be_written_stops_the_run_in_control(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    disk = FullDisk(room=6000)
    sink = RunLogWriter(tmp_path / "run.csv", NAMES, file=disk)
    result = Streamer(bus, clock, sinks=[sink], record=True).run(move([[0, 0], [0.9, -1.8]]))
    assert result.reason is StopReason.LOG_FAILED
    assert (
        result.message
        == f"cannot write the run log {tmp_path / 'run.csv'}: No space left on device"
    )
    assert_acceleration_limited(bus)
    assert result.trace is not None
    assert result.trace.stopping[-1]  # braked to rest, the in-memory trace says so
    assert result.trace.stop_reason == "log_failed"
    logged = disk.saved
    assert logged.endswith("\n")  # only whole rows reached the file
    assert len(logged.splitlines()) < result.cycles


def test_a_log_write_failure_names_the_file() -> None:
    err = LogWriteFailed(Path("/mnt/usb/run.csv"), OSError(28, "No space left on device"))
    assert str(err) == "cannot write the run log /mnt/usb/run.csv: No space left on device"
    assert isinstance(err, OSError)


class StallingClock(VirtualClock):
    """A virtual clock whose host stalls ``stall`` s once, at ``at``."""

    def __init__(self, at: float, stall: float) -> None:
        super().__init__()
        self.at, self.stall, self.done = at, stall, False

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        if not self.done and self.now() >= self.at:
            self.done = True
            self.advance(self.stall)


@pytest.mark.parametrize("stall", [0.015, 0.05, 0.3])
def test_after_a_stall_the_command_is_limited_in_acceleration(tmp_path: Path, stall: float) -> None:
    # no Bus Watchdog (a FakeBus has none): after the stall the servos rest at the last
    # goal; the command picks up from rest within the acceleration limit, not at full speed
    clock = StallingClock(at=0.5, stall=stall)
    bus = FakeBus(clock, LIMITS)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.9, -1.8]]))
    assert result.ok, result.summary()
    assert result.missed_deadlines >= 1
    assert_acceleration_limited(bus)
    assert np.all(
        np.abs(np.diff([c for _, c in bus.writes], axis=0)) <= LIMITS.velocity * PERIOD + 1e-12
    )
    flags = read_run_log(log).flags
    assert sum("rejoin" in f for f in flags) == (stall >= SERVOS_AT_REST_AFTER)


def test_lookahead_beyond_a_few_periods_and_an_infinite_window_are_refused() -> None:
    clock = VirtualClock()
    bus = FakeBus(clock, LIMITS)
    with pytest.raises(InvalidInput, match=r"lookahead 100 s is more than 0\.1 s") as info:
        Streamer(bus, clock, lookahead=100.0)
    assert info.value.argument == "lookahead"
    assert Streamer(bus, clock, rate=10, lookahead=0.3).lookahead == 0.3  # 3 periods at 10 Hz
    with pytest.raises(InvalidInput, match="an infinite one never would") as info:
        Streamer(bus, clock, failure_window=float("inf"))
    assert info.value.argument == "failure_window"


@pytest.mark.parametrize("stall", [0.02, 0.05, 0.3])
def test_a_stall_between_the_lateness_check_and_the_write_is_seen(
    tmp_path: Path, stall: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the host stalls once while the command is computed, after the cycle checked how late
    # it woke: the servos rest at the last goal that reached the bus, so the goal sent after
    # the stall must start from rest (the oracle reads the write times of the bus)
    from drivers import _run

    clock = VirtualClock()
    command = _run.Run.command
    stalled = []

    def stalling_command(self: _run.Run, t: float, flags: list[str]) -> NDArray[np.float64]:
        if not stalled and t >= 0.5:
            stalled.append(t)
            clock.advance(stall)
        return command(self, t, flags)

    monkeypatch.setattr(_run.Run, "command", stalling_command)
    bus = FakeBus(clock, LIMITS)
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, log=log).run(move([[0, 0], [0.9, -1.8]]))
    assert result.ok, result.summary()
    assert stalled
    assert_acceleration_limited(bus)
    flags = read_run_log(log).flags
    assert sum("rejoin" in f for f in flags) == (stall >= SERVOS_AT_REST_AFTER)


@pytest.mark.parametrize("outage", [0.07, 0.12])
def test_after_failed_writes_the_command_picks_up_from_rest(tmp_path: Path, outage: float) -> None:
    # the loop stays on time but goal writes fail for ``outage`` s (longer than
    # SERVOS_AT_REST_AFTER): the servos rest at the last goal that reached them, so the
    # first goal after the outage starts from rest
    # within the acceleration limit, not at the timeline's speed (the oracle reads the
    # bus's write times)
    from drivers.errors import BusError

    clock = VirtualClock()

    def outage_at(t: float) -> BaseException | None:
        return BusError("sync write failed") if 0.4 <= t < 0.4 + outage else None

    bus = FakeBus(clock, LIMITS, write_fault=outage_at)
    log = tmp_path / "run.csv"
    streamer = Streamer(bus, clock, log=log, failure_window=0.2)
    result = streamer.run(move([[0, 0], [0.9, -1.8]]))
    assert result.ok, result.summary()
    assert result.write_failures >= round(outage / PERIOD) - 1
    assert_acceleration_limited(bus)
    assert any("rejoin" in f for f in read_run_log(log).flags)


@pytest.mark.parametrize("outage", [0.01, 0.02, 0.03])
def test_after_a_short_write_outage_the_command_continues_from_the_last_goal(
    tmp_path: Path, outage: float
) -> None:
    # writes fail for less than SERVOS_AT_REST_AFTER: the timeline waits for them, so the
    # first goal after the outage continues the last goal that reached the bus (no catch-up
    # of the skipped cycles); the oracle reads the bus's write times
    from drivers.errors import BusError

    clock = VirtualClock()

    def outage_at(t: float) -> BaseException | None:
        return BusError("sync write failed") if 0.4 <= t < 0.4 + outage - 1e-9 else None

    bus = FakeBus(clock, LIMITS, write_fault=outage_at)
    result = Streamer(bus, clock, log=tmp_path / "run.csv").run(move([[0, 0], [0.9, -1.8]]))
    assert result.ok, result.summary()
    assert result.write_failures == round(outage / PERIOD)
    q = np.array([c for _, c in bus.writes])
    v = np.diff(q, axis=0) / PERIOD  # the velocity each goal asks for, write after write
    assert np.all(np.abs(np.diff(v, axis=0)) <= np.asarray(LIMITS.acceleration) * PERIOD + 1e-9)
