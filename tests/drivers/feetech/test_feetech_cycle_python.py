"""The streaming cycle's plain-Python paths equal the general ones, bit for bit.

Oracles: the numpy conversions of :class:`drivers.units.UnitConverter` (``ticks``,
``radians``, ``velocity``) with ``np.clip`` and a numpy range check, the
:class:`~drivers.bus.JointState` constructor, and, for :meth:`FeetechPort.transact`, the
bytes seen on the other end of a socket.
"""

from __future__ import annotations

import math
import os
import select
import socket
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.bus import JointState
from drivers.errors import BusError
from drivers.feetech.control_table import MODELS
from drivers.feetech.cycle import cycle_state
from drivers.feetech.link import request
from drivers.feetech.port import FeetechPort
from drivers.feetech.units import FeetechUnits

STS = MODELS["STS3215"]
joint_st = st.tuples(st.floats(-1.0, 1.0), st.sampled_from([1, -1]))


def _units(joints: list[tuple[float, int]]) -> FeetechUnits:
    return FeetechUnits.for_joints([(STS, offset, sense) for offset, sense in joints])


goal_st = st.one_of(st.floats(-4.0, 4.0), st.just(math.nan), st.just(math.inf))


@given(st.lists(st.tuples(joint_st, goal_st), min_size=1, max_size=8), st.data())
def test_the_goal_encoder_is_the_range_check_ticks_and_clip(
    rows: list[tuple[tuple[float, int], float]], data: st.DataObject
) -> None:
    units = _units([j for j, _ in rows])
    n = len(rows)
    lower = np.array(data.draw(st.lists(st.floats(-3.0, 0.0), min_size=n, max_size=n)))
    upper = lower + np.array(data.draw(st.lists(st.floats(0.0, 3.0), min_size=n, max_size=n)))
    tick_lo = np.array(data.draw(st.lists(st.integers(0, 2048), min_size=n, max_size=n)))
    tick_hi = tick_lo + np.array(data.draw(st.lists(st.integers(0, 2047), min_size=n, max_size=n)))
    goals = np.array([q for _, q in rows])
    got = units.goal_encoder(lower, upper, tick_lo, tick_hi)(goals.tolist())
    inside = bool(np.all((goals >= lower) & (goals <= upper)))
    if not inside:
        assert got is None
        return
    expected = np.clip(units.ticks(goals), tick_lo, tick_hi)
    assert got == expected.tolist()
    assert got is not None
    assert all(type(t) is int for t in got)


@given(
    st.lists(
        st.tuples(joint_st, st.integers(-32767, 32767), st.integers(-32767, 32767)),
        min_size=1,
        max_size=8,
    )
)
def test_radians_and_velocity_of_lists_are_the_numpy_conversions(
    rows: list[tuple[tuple[float, int], int, int]],
) -> None:
    units = _units([j for j, _, _ in rows])
    ticks, speeds = [t for _, t, _ in rows], [v for _, _, v in rows]
    assert units.radians_of(ticks).tobytes() == units.radians(np.array(ticks)).tobytes()
    assert units.velocity_of(speeds).tobytes() == units.velocity(np.array(speeds)).tobytes()


def test_the_cycle_state_is_the_constructors() -> None:
    args = (0.25, np.arange(3.0), np.ones(3), np.full(3, np.nan), (0, 32, 0))
    fast, slow = cycle_state(*args), JointState(*args)
    assert vars(fast).keys() == vars(slow).keys()
    for name, value in vars(slow).items():
        assert np.array_equal(getattr(fast, name), value, equal_nan=True), name
    assert fast.faulted == (1,)
    assert fast.n_joints == 3
    with pytest.raises(AttributeError):  # still frozen
        fast.time = 1.0  # type: ignore[misc]


class _Answering:
    """A poll object on the port's end: a wait with a timeout first takes what the port
    wrote off the other end and answers it with ``reply``."""

    def __init__(self, fd: int, other: socket.socket, reply: bytes) -> None:
        self._poll = select.poll()
        self._poll.register(fd, select.POLLIN)
        self.other, self.reply, self.heard = other, reply, b""

    def poll(self, timeout: float = 0) -> list[tuple[int, int]]:
        if isinstance(timeout, float):  # read_until's wait; the drain asks poll(0)
            try:
                heard = self.other.recv(4096)
            except BlockingIOError:  # nothing new: already answered
                heard = b""
            if heard:
                self.heard += heard
                self.other.sendall(self.reply)
        return self._poll.poll(timeout)


@pytest.fixture
def sockets() -> Iterator[tuple[socket.socket, socket.socket]]:
    a, b = socket.socketpair()
    a.setblocking(False)
    b.setblocking(False)
    yield a, b
    a.close()
    b.close()


class _Ser:
    """pyserial's ``in_waiting`` (FIONREAD) on the socket."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    @property
    def in_waiting(self) -> int:
        import fcntl
        import struct
        import termios

        return int(struct.unpack("I", fcntl.ioctl(self.fd, termios.FIONREAD, bytes(4)))[0])


def _port_on(a: socket.socket, b: socket.socket, reply: bytes) -> tuple[FeetechPort, _Answering]:
    port = FeetechPort("/dev/not-opened", latency_ms=5.0)
    port.ser, port._fd, port.is_open = _Ser(a.fileno()), a.fileno(), True
    poller = _Answering(a.fileno(), b, reply)
    port._poller = poller
    port.tx_time_per_byte = 0.01
    return port, poller


@pytest.mark.skipif(os.name != "posix", reason="poll and FIONREAD are POSIX")
def test_transact_drops_what_waits_then_writes_and_reads_the_reply(
    sockets: tuple[socket.socket, socket.socket],
) -> None:
    a, b = sockets
    port, poller = _port_on(a, b, b"\x01\x02\x03\x04")
    b.sendall(b"late reply")  # a reply that came after its transaction ended
    assert port.transact(b"\xaa\xbb", 4) == b"\x01\x02\x03\x04"
    assert poller.heard == b"\xaa\xbb"  # and the late reply was not taken
    assert port.packet_timeout == pytest.approx(0.01 * 6 + 2 * 5.0 + 2.0)
    poller.reply = b"\x05\x06"  # a short reply: what came, once the deadline passed
    assert port.transact(b"\xcc", 4) == b"\x05\x06"
    assert port.isPacketTimeout()


@pytest.mark.skipif(os.name != "posix", reason="poll and FIONREAD are POSIX")
def test_a_packet_the_port_takes_only_in_part_is_a_bus_error(
    sockets: tuple[socket.socket, socket.socket], monkeypatch: pytest.MonkeyPatch
) -> None:
    a, b = sockets
    port, _ = _port_on(a, b, b"\x01")
    monkeypatch.setattr("drivers.feetech.port.write_all", lambda ser, fd, data: len(data) - 1)
    assert port.transact(b"\xaa\xbb", 1) is None
    with pytest.raises(BusError, match="sync read: the port took only part of the packet"):
        request(port, b"\xaa\xbb", 1, "sync read", (1,))
