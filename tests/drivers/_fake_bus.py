"""The in-test ServoBus of the streamer tests: servos that reach each goal by the next cycle.

Also the two-joint limits and moves the tests play on it, a CSV-log reader, a sink that keeps
its rows and a virtual clock that interrupts. No SDK, no simulator: the bus records every
write, so the tests' oracles are its record.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers import JointState, ServoInfo
from drivers.run_log import LogRow, LogWriteFailed
from sim import VirtualClock
from trajectory import CubicHermite, JointLimits, plan

NAMES = ("a", "b")


class FakeBus:
    """Servos that reach each goal by the next cycle; optional fault hooks."""

    def __init__(
        self,
        clock: VirtualClock,
        limits: JointLimits,
        start: ArrayLike | None = None,
        *,
        read_fault: Callable[[float], BaseException | None] | None = None,
        write_fault: Callable[[float], BaseException | None] | None = None,
        hw: Callable[[float], tuple[int, ...]] | None = None,
        read_cost: float = 0.0005,
    ) -> None:
        self.clock = clock
        self.limits = limits
        self.joint_names = limits.joint_names or NAMES
        n = limits.n_joints
        self.q = np.zeros(n) if start is None else np.asarray(start, dtype=float)
        self.writes: list[tuple[float, NDArray[np.float64]]] = []
        self.read_fault = read_fault
        self.write_fault = write_fault
        self.hw = hw
        self.read_cost = read_cost
        self.torque_off: list[int] = []
        self.held = 0

    def write_positions(self, positions: ArrayLike) -> None:
        if self.write_fault is not None:
            exc = self.write_fault(self.clock.now())
            if exc is not None:
                raise exc
        q = np.array(positions, dtype=float)
        self.writes.append((self.clock.now(), q))
        self.q = q

    def read_state(self) -> JointState:
        self.clock.advance(self.read_cost)
        if self.read_fault is not None:
            exc = self.read_fault(self.clock.now())
            if exc is not None:
                self.clock.advance(0.004)  # a timeout costs time
                raise exc
        n = len(self.q)
        bits = self.hw(self.clock.now()) if self.hw is not None else (0,) * n
        return JointState(self.clock.now(), self.q.copy(), np.zeros(n), np.zeros(n), bits)

    def set_torque(self, enable: bool, joints: ArrayLike | None = None) -> None:
        if not enable and joints is not None:
            self.torque_off.extend(int(k) for k in np.atleast_1d(joints))

    def hold(self) -> None:
        self.held += 1

    def ping(self) -> tuple[ServoInfo, ...]:
        return ()

    def __enter__(self) -> FakeBus:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


LIMITS = JointLimits([[-1.0, 1.0], [-2.0, 0.5]], [1.0, 2.0], [4.0, 8.0], joint_names=NAMES)


def move(points: list[list[float]]) -> CubicHermite:
    return plan(np.array(points, dtype=float), LIMITS, joint_names=NAMES)


def read_log(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


class InterruptingClock(VirtualClock):
    """A virtual clock whose sleep raises KeyboardInterrupt once it reaches ``at``."""

    def __init__(self, at: float) -> None:
        super().__init__()
        self.at = at

    def sleep_until(self, deadline: float) -> None:
        super().sleep_until(deadline)
        if self.now() >= self.at:
            raise KeyboardInterrupt


class Rows:
    """A sink that keeps every row it is handed."""

    def __init__(self, fail_on_close: bool = False) -> None:
        self.rows: list[LogRow] = []
        self.closed = 0
        self.fail_on_close = fail_on_close

    def write(self, row: LogRow) -> None:
        self.rows.append(row)

    def close(self) -> None:
        self.closed += 1
        if self.fail_on_close:
            raise LogWriteFailed(Path("/mnt/usb/run.csv"), OSError(28, "No space left"))
