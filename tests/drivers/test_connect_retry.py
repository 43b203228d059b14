"""A retry after a timeout first drops the late reply of the failed attempt (virtual time).

A loaded host (or a descheduled pty server) can hand a reply over after its timeout. The
retry then must not take that late reply for its own, which would leave the retry's reply
for the next transaction: a READ of the same length from the same servo takes it silently
(firmware "9.3" was the model number 777). :class:`ScriptedPort` plays such a host.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.feetech import protocol as p
from drivers.feetech.bus import FeetechBus
from drivers.port import SETTLE_TIME, settle
from sim import VirtualClock
from trajectory.config import load_config

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "so101.toml"


class ScriptedPort:
    """The k-th write's reply ``replies[k]`` becomes readable ``delays[k]`` s after it, in
    order (a reply never overtakes an earlier one: the host's pipe is first in, first out).

    Timeouts as the real port's: bytes + 2 x 1 ms + 2 ms; ``readPort`` advances the
    clock to the next reply or the deadline, whichever comes first.
    """

    is_open = True
    port_name = "scripted"
    tx_time_per_byte = 0.01  # ms

    def __init__(self, clock: VirtualClock, replies: list[bytes], delays: list[float]) -> None:
        self.clock = clock
        self.script = list(zip(replies, delays, strict=True))
        self.queue: list[tuple[float, bytes]] = []  # (time readable, bytes)
        self.deadline = 0.0
        self.writes = 0

    def _ready(self) -> int:
        now = self.clock.now()
        return sum(len(b) for t, b in self.queue if t <= now)  # times are non-decreasing

    def getBytesAvailable(self) -> int:
        return self._ready()

    def writePort(self, packet: bytes) -> int:
        reply, delay = self.script[self.writes]
        self.writes += 1
        after = self.queue[-1][0] if self.queue else 0.0
        self.queue.append((max(self.clock.now() + delay, after), reply))
        return len(packet)

    def setPacketTimeout(self, n: int) -> None:
        self.deadline = self.clock.now() + (n * self.tx_time_per_byte + 4.0) / 1000.0

    def isPacketTimeout(self) -> bool:
        return self.clock.now() >= self.deadline

    def readPort(self, length: int) -> bytes:
        if not self._ready():
            later = [t for t, _ in self.queue[:1] if t > self.clock.now()]
            self.clock.sleep_until(min([*later, self.deadline]))
        out = b""
        while self.queue and self.queue[0][0] <= self.clock.now() and len(out) < length:
            t, data = self.queue.pop(0)
            take = data[: length - len(out)]
            out += take
            if len(take) < len(data):
                self.queue.insert(0, (t, data[len(take) :]))
        return out

    def getBaudRate(self) -> int:
        return 1_000_000


def _bus(port: ScriptedPort) -> FeetechBus:
    bus = FeetechBus(load_config(CONFIG), port=port, clock=port.clock)
    bus._port, bus._open = port, True  # talk to the scripted port without connecting
    return bus


def test_the_retry_takes_its_own_reply_and_the_next_read_its_own() -> None:
    clock = VirtualClock()
    model = p.build_status(1, 0, (777).to_bytes(2, "little"))
    firmware = p.build_status(1, 0, bytes((3, 10)))
    # READ model: attempt 1 answered 6 ms late (its timeout is 4.16 ms), the retry 2 ms
    # late; then READ firmware, answered at once (behind the retry's reply)
    port = ScriptedPort(clock, [model, model, firmware], [0.006, 0.002, 0.0001])
    bus = _bus(port)
    assert bus._read_item(0, "model_number") == 777
    assert bus._read_raw(0, 0, 2, "read firmware") == bytes((3, 10))  # not the model's bytes
    assert port.writes == 3
    assert clock.now() >= SETTLE_TIME  # the retry waited for the late reply and dropped it


def test_settle_drops_what_arrives_within_the_settle_time_only() -> None:
    clock = VirtualClock()
    port = ScriptedPort(clock, [b"\xff" * 8, b"\xfe" * 8], [0.005, 0.05])
    port.writePort(b"a")
    port.writePort(b"b")
    assert settle(port, clock) == 8  # the first reply came within 20 ms, the second not
    assert clock.now() == pytest.approx(SETTLE_TIME)
    assert port.getBytesAvailable() == 0
