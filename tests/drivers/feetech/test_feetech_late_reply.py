"""Connect on a loaded machine: a reply later than the retry's settle time is not taken
for the firmware of a servo (issue 10, "MixedFirmware ID 1: 9.3").

The server in this test is slow the way a ``hermite sim serve`` process on a loaded host
is: every packet the host writes reaches the simulated chain ``PICKUP`` seconds later, and
from the first Model Number read of ID 1 on, nothing reaches it for ``STALL`` seconds
(longer than the packet timeout plus ``drivers.port.SETTLE_TIME``). Time is virtual.
"""

from __future__ import annotations

from collections import deque

import pytest

from drivers.errors import MixedFirmware
from drivers.feetech import protocol as p
from drivers.feetech.bus import FeetechBus
from drivers.port import SETTLE_TIME
from sim.clock import VirtualClock
from sim.feetech import StsServo, sts_chain
from sim.inprocess import InProcessPort
from trajectory.config import load_config

CONFIG = load_config("configs/so101.toml")
PICKUP = 0.3e-3
STALL = 0.026


class HookedClock(VirtualClock):
    """A virtual clock that runs ``hook(t)`` at each time registered with :meth:`at`."""

    def __init__(self) -> None:
        super().__init__()
        self.events: deque[float] = deque()
        self.hook = lambda t: None

    def at(self, t: float) -> None:
        self.events.append(t)

    def sleep_until(self, deadline: float) -> None:
        while self.events and self.events[0] <= deadline:
            t = self.events.popleft()
            super().sleep_until(t)
            self.hook(t)
        super().sleep_until(deadline)


class SlowServerPort(InProcessPort):
    """Packets reach the chain late, in order; those due together in one piece."""

    def __init__(self, chain, clock: HookedClock, trigger: bytes) -> None:  # type: ignore[no-untyped-def]
        super().__init__(chain)
        self.clock = clock
        self.trigger = trigger
        self.stall_end: float | None = None
        self.queue: deque[tuple[float, bytes]] = deque()
        clock.hook = self._deliver

    def writePort(self, packet) -> int:  # type: ignore[no-untyped-def]
        data = bytes(packet)
        now = self.clock.now()
        if self.stall_end is None and data == self.trigger:
            self.stall_end = now + STALL
        due = now + PICKUP
        if self.stall_end is not None and now < self.stall_end:
            due = max(due, self.stall_end)
        if self.queue:
            due = max(due, self.queue[-1][0])
        if not (self.queue and self.queue[-1][0] == due):
            self.clock.at(due)
        self.queue.append((due, data))
        return len(data)

    def _deliver(self, t: float) -> None:
        data = b""
        while self.queue and self.queue[0][0] <= t:
            data += self.queue.popleft()[1]
        if data:
            self.chain.transmit(data, t)

    def readPort(self, length: int) -> bytes:
        deadline = (self.packet_start_time + self.packet_timeout) / 1000.0
        now = self.clock.now()
        if self.queue and not self.chain.available(now) and self.queue[0][0] <= deadline:
            self.clock.sleep_until(self.queue[0][0])  # the server picks the packet up
        return super().readPort(length)


def _bus(firmware_of_1: tuple[int, int] | None = None) -> FeetechBus:
    clock = HookedClock()
    servos = [StsServo(j.id, firmware=firmware_of_1 if j.id == 1 else None) for j in CONFIG.joints]
    chain = sts_chain(servos, clock=clock)
    port = SlowServerPort(chain, clock, trigger=p.read(1, 3, 2))
    return FeetechBus(CONFIG, port=port, clock=clock)


def test_the_stall_outlasts_the_timeout_and_the_settle_time() -> None:
    assert STALL > SETTLE_TIME + 0.005  # the packet timeout of a 2-byte read is 4.2 ms


def test_a_late_model_number_reply_is_not_taken_for_the_firmware() -> None:
    bus = _bus()
    with bus:
        assert [i.firmware for i in bus.info] == [310] * 6
        assert [i.model_number for i in bus.info] == [777] * 6
    assert bus.port.stall_end is not None  # the stall did happen


def test_servos_that_really_differ_are_still_named() -> None:
    with pytest.raises(MixedFirmware, match=r"ID 1: 3\.9.*ID 2: 3\.10"):
        _bus(firmware_of_1=(3, 9)).open()
