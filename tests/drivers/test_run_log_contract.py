"""The run log as a contract: every column of every row, against what the bus itself saw.

A recording bus (servos that follow with a known lag and report a known velocity, reads
that fail for whole cycles at chosen cycles) keeps its own record of every goal written and
every state returned, with the clock at that moment. The CSV log's every cell is checked
against that record, the trajectory's reference and the :class:`StreamResult`; the
in-memory trace against the file. The log is complete up to the last cycle while the run
goes on: another process reads it from the ``on_cycle`` callback.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from drivers import CycleInfo, JointState, ServoInfo, StopReason, Streamer
from drivers.errors import BusTimeout
from drivers.run_log import read_run_log
from sim import VirtualClock
from trajectory import CubicHermite, JointLimits, plan

NAMES = ("a", "b")
LIMITS = JointLimits([[-1.0, 1.0], [-2.0, 0.5]], [1.0, 2.0], [4.0, 8.0], joint_names=NAMES)
PERIOD = 0.01
FAILED_CYCLES = (7, 30, 31)  # every read of these cycles fails


class RecordingBus:
    """Servos that move 80 % of the way to each goal per cycle; records all it does."""

    def __init__(self, clock: VirtualClock, fail_cycles: tuple[int, ...] = ()) -> None:
        self.clock = clock
        self.limits = LIMITS
        self.joint_names = NAMES
        self.q = np.zeros(2)
        self.target = self.q.copy()
        self.fail_cycles = fail_cycles
        self.writes: list[tuple[float, NDArray[np.float64]]] = []
        self.reads: dict[int, tuple[float, NDArray[np.float64], NDArray[np.float64]]] = {}
        self.failed_attempts = 0

    def write_positions(self, positions: ArrayLike) -> None:
        goal = np.array(positions, dtype=float)
        self.writes.append((self.clock.now(), goal))
        self.target = goal

    def read_state(self) -> JointState:
        self.clock.advance(0.0005)
        cycle = len(self.writes) - 1
        if cycle in self.fail_cycles:
            self.failed_attempts += 1
            self.clock.advance(0.002)
            raise BusTimeout([1, 2], joints=list(NAMES), operation="sync read")
        old = self.q
        self.q = old + 0.8 * (self.target - old)
        vel = (self.q - old) / PERIOD + np.array([0.001, -0.002])  # not derivable from q
        self.reads[cycle] = (self.clock.now(), self.q.copy(), vel)
        return JointState(self.clock.now(), self.q.copy(), vel, np.zeros(2), (0, 0))

    def set_torque(self, enable: bool, joints: ArrayLike | None = None) -> None:
        pass

    def hold(self) -> None:
        pass

    def ping(self) -> tuple[ServoInfo, ...]:
        return ()

    def __enter__(self) -> RecordingBus:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def move() -> CubicHermite:
    return plan(np.array([[0.0, 0.0], [0.8, -1.5], [0.2, 0.3]]), LIMITS, joint_names=NAMES)


def _cells(row: dict[str, str], kind: str) -> NDArray[np.float64] | None:
    cells = [row[f"{name}:{kind}"] for name in NAMES]
    if all(c == "" for c in cells):
        return None
    return np.array([float(c) for c in cells])


def test_every_column_of_every_row_is_what_happened(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = RecordingBus(clock, FAILED_CYCLES)
    traj = move()
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, rate=1 / PERIOD, log=log, record=True).run(traj)
    assert result.ok, result.summary()
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    header = ["cycle", "time", "clock", "flags", "stop"]
    header += [f"{n}:{k}" for k in ("cmd", "ref", "meas", "vel", "err") for n in NAMES]
    assert list(rows[0]) == header
    assert len(rows) == result.cycles == len(bus.writes)
    t0 = bus.writes[0][0]
    errors = []
    for k, row in enumerate(rows):
        assert int(row["cycle"]) == k
        time = float(row["time"])
        assert time == pytest.approx(k * PERIOD, abs=1e-9)
        # cmd: the goal on the bus this cycle, written at time + t0, meant for one period later
        t_write, goal = bus.writes[k]
        assert t_write == pytest.approx(t0 + k * PERIOD, abs=1e-9)
        np.testing.assert_allclose(_cells(row, "cmd"), goal, atol=5e-7)
        np.testing.assert_allclose(goal, traj.position(time + PERIOD), atol=1e-9)
        ref = _cells(row, "ref")
        assert ref is not None
        np.testing.assert_allclose(ref, traj.position(time), atol=5e-7)
        flags = row["flags"].split(";") if row["flags"] else []
        if k in FAILED_CYCLES:
            assert "read_failed" in flags
            for kind in ("meas", "vel", "err"):
                assert _cells(row, kind) is None, (k, kind)
            continue
        assert "read_failed" not in flags
        t_read, q, vel = bus.reads[k]
        assert float(row["clock"]) == pytest.approx(t_read, abs=5e-7)  # made after the read
        np.testing.assert_allclose(_cells(row, "meas"), q, atol=5e-7)
        np.testing.assert_allclose(_cells(row, "vel"), vel, atol=5e-7)
        err = traj.position(time) - q
        np.testing.assert_allclose(_cells(row, "err"), err, atol=1e-6)
        errors.append(err)
    assert [r["stop"] for r in rows[:-1]] == [""] * (len(rows) - 1)
    assert rows[-1]["stop"] == result.reason.value == "completed"
    assert rows[-1]["flags"].split(";")[-1] == "done"
    # the result summarises the same rows
    e = np.abs(np.array(errors))
    np.testing.assert_allclose(result.max_error, e.max(axis=0), atol=1e-12)
    np.testing.assert_allclose(result.rms_error, np.sqrt((e**2).mean(axis=0)), atol=1e-12)
    last_q = bus.reads[max(bus.reads)][1]
    np.testing.assert_allclose(result.final_error, np.abs(traj.position(traj.end_time) - last_q))
    assert result.duration == pytest.approx(float(rows[-1]["time"]), abs=1e-6)
    assert result.read_failures == bus.failed_attempts > len(FAILED_CYCLES)  # retried too
    assert result.retries == bus.failed_attempts - len(FAILED_CYCLES)
    # the in-memory trace and the file are the same run
    trace, read = result.trace, read_run_log(log)
    assert trace is not None
    assert read.stop_reason == trace.stop_reason == "completed"
    assert read.flags == trace.flags
    for name in ("time", "command", "reference", "measured"):
        np.testing.assert_allclose(getattr(read, name), getattr(trace, name), atol=5e-7)
    assert np.isnan(read.measured[list(FAILED_CYCLES)]).all()


READER = """
import csv, sys
with open(sys.argv[1], newline="") as f:
    rows = list(csv.reader(f))
print(len(rows) - 1, rows[-1][0], rows[-1][5], rows[-1][6])
"""


def test_the_log_is_complete_up_to_the_last_cycle_while_the_run_goes_on(tmp_path: Path) -> None:
    """Another process reads the file from the callback: every earlier cycle is there (the
    row of the current cycle is written after its callback)."""
    clock = VirtualClock()
    bus = RecordingBus(clock)
    log = tmp_path / "run.csv"
    seen: list[tuple[int, list[str]]] = []

    def peek(info: CycleInfo) -> None:
        if info.index in (1, 40):
            out = subprocess.run(
                [sys.executable, "-c", READER, str(log)],
                capture_output=True,
                text=True,
                timeout=60,
                check=True,
            )
            seen.append((info.index, out.stdout.split()))

    result = Streamer(bus, clock, rate=1 / PERIOD, log=log).run(move(), on_cycle=peek)
    assert result.ok, result.summary()
    assert [index for index, _ in seen] == [1, 40]
    for index, (n_rows, last_cycle, cmd_a, cmd_b) in seen:
        assert int(n_rows) == index
        assert int(last_cycle) == index - 1
        goal = bus.writes[index - 1][1]
        np.testing.assert_allclose([float(cmd_a), float(cmd_b)], goal, atol=5e-7)


def test_a_stopped_run_logs_its_reason_on_the_last_row_only(tmp_path: Path) -> None:
    clock = VirtualClock()
    bus = RecordingBus(clock, fail_cycles=tuple(range(20, 1000)))
    log = tmp_path / "run.csv"
    result = Streamer(bus, clock, rate=1 / PERIOD, log=log).run(move())
    assert result.reason is StopReason.COMMUNICATION
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == result.cycles == len(bus.writes)
    assert [r["stop"] for r in rows] == [""] * (len(rows) - 1) + ["communication"]
    stopping = [k for k, r in enumerate(rows) if "stopping" in r["flags"].split(";")]
    assert stopping == list(range(stopping[0], len(rows)))  # from the start of the stop on
    for k, row in enumerate(rows):
        np.testing.assert_allclose(_cells(row, "cmd"), bus.writes[k][1], atol=5e-7)
        if k in stopping:  # while stopping the reference is the braking command for now
            np.testing.assert_allclose(_cells(row, "ref"), bus.writes[k - 1][1], atol=5e-7)
