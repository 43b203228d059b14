"""MultiBus over buses that split their reads: every request goes out before any reply is
collected, in the calling thread, and a failing bus does not leave the others' replies.

Oracles: the order of calls recorded by hand-written buses, the thread each call ran in,
and the four-bus read of simulated chains against each chain's own servos.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from drivers.bus import JointState
from drivers.errors import BusError, BusTimeout
from drivers.multibus import MultiBus, OverlappedBus
from sim.arm import SimulatedArm
from tests.drivers._multibus import robot
from trajectory import JointLimits


class Split:
    """A bus with read_begin/read_end that records its calls (and their threads)."""

    def __init__(self, names: tuple[str, ...], log: list[tuple[str, str, int]], fail: str = ""):
        self.joint_names = names
        self.log = log
        self.fail = fail
        self.q = np.zeros(len(names))

    def _note(self, what: str) -> None:
        self.log.append((self.joint_names[0], what, threading.get_ident()))
        if what == self.fail:
            raise BusTimeout([1], joints=[self.joint_names[0]], operation=what)

    def write_positions(self, q: np.ndarray) -> None:
        self._note("write")
        self.q = np.asarray(q, dtype=float)

    def read_begin(self) -> None:
        self._note("begin")

    def read_end(self) -> JointState:
        self._note("end")
        n = len(self.q)
        return JointState(0.0, self.q.copy(), np.zeros(n), np.zeros(n), (0,) * n)

    def read_state(self) -> JointState:
        self.read_begin()
        return self.read_end()


def _robot(log: list[tuple[str, str, int]], fail: dict[str, str] | None = None) -> MultiBus:
    fail = fail or {}
    limits = JointLimits([[-1, 1]] * 3, 1.0, 1.0, joint_names=("a", "b", "c"))
    buses = {
        "x": Split(("a",), log, fail.get("x", "")),
        "y": Split(("b",), log, fail.get("y", "")),
        "z": Split(("c",), log, fail.get("z", "")),
    }
    return MultiBus(buses, limits)


def test_every_read_request_goes_out_before_any_reply_is_collected_in_this_thread() -> None:
    log: list[tuple[str, str, int]] = []
    bus = _robot(log)
    assert bus.overlapped
    bus.write_positions([0.1, 0.2, 0.3])
    state = bus.read_state()
    assert state.position.tolist() == [0.1, 0.2, 0.3]
    steps = [what for _, what, _ in log]
    assert steps == ["write"] * 3 + ["begin"] * 3 + ["end"] * 3
    assert {tid for _, _, tid in log} == {threading.get_ident()}
    bus.close()


@pytest.mark.parametrize("step", ["begin", "end"])
def test_a_failing_bus_is_named_and_the_others_replies_are_still_collected(step: str) -> None:
    log: list[tuple[str, str, int]] = []
    bus = _robot(log, {"y": step})
    with pytest.raises(BusError, match="bus 'y'"):
        bus.read_state()
    ends = [joint for joint, what, _ in log if what == "end"]
    assert "a" in ends  # x and z were collected: nothing of theirs is left in flight
    assert "c" in ends
    assert ("b" in ends) == (step == "end")  # y's reply is collected only once it was sent
    bus.close()


def test_buses_without_split_reads_keep_their_worker_threads() -> None:
    class Plain:
        def __init__(self, names: tuple[str, ...]) -> None:
            self.joint_names = names
            self.threads: set[int] = set()

        def write_positions(self, q: np.ndarray) -> None:
            self.threads.add(threading.get_ident())

        def read_state(self) -> JointState:
            self.threads.add(threading.get_ident())
            return JointState(0.0, np.zeros(1), np.zeros(1), np.zeros(1), (0,))

    limits = JointLimits([[-1, 1]] * 2, 1.0, 1.0, joint_names=("a", "b"))
    a, b = Plain(("a",)), Plain(("b",))
    bus = MultiBus({"x": a, "y": b}, limits)
    assert not isinstance(a, OverlappedBus)
    assert not bus.overlapped
    bus.write_positions([0.0, 0.0])
    bus.read_state()
    assert threading.get_ident() not in a.threads | b.threads
    bus.close()


def test_four_simulated_buses_read_their_own_servos_overlapped() -> None:
    config = robot(4, 3, names=("a", "b", "c", "d"))
    arm = SimulatedArm(config)
    goal = np.linspace(-0.5, 0.5, config.n_joints)
    with arm.bus() as bus:
        assert bus.overlapped  # type: ignore[attr-defined]
        for _ in range(150):
            bus.write_positions(goal)
            state = bus.read_state()
            arm.clock.advance(0.01)
        np.testing.assert_allclose(state.position, goal, atol=0.01)
        np.testing.assert_allclose(arm.positions(), state.position, atol=0.01)
