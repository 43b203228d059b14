"""In-process transport: a real ``dynamixel_sdk.PortHandler`` wired to a simulated chain.

The SDK's packet handlers and group classes run unmodified; only the port is replaced.
Time is the chain's clock (normally a :class:`~sim.clock.VirtualClock`): ``writePort``
puts bytes on the wire at the current time, and ``readPort`` returns the status bytes
that have crossed the wire by now. When none have, it advances the clock to when the
requested bytes will have arrived, or to just past the packet timeout, whichever is
first — so the SDK's busy-poll loop ends after one or two calls, deterministically, with
no sleeping and no spinning. A ``readPort`` with nothing pending and no running timeout
advances the clock by one byte time (time passes while a program polls).

The packet timeout is ``packet_length × tx_time_per_byte + 2 × latency_ms + 2`` ms;
``latency_ms`` (default 1.0) stands in for the SDK's hard-coded ``LATENCY_TIMER = 16``
(the USB adapter's latency timer).

Examples
--------
>>> import dynamixel_sdk as sdk
>>> from sim import SimServo, SimulatedChain
>>> chain = SimulatedChain([SimServo(1), SimServo(2)])
>>> port = InProcessPort(chain)
>>> port.openPort()
True
>>> ph = sdk.PacketHandler(2.0)
>>> ph.ping(port, 2)
(1020, 0, 0)
>>> ph.write1ByteTxRx(port, 1, 64, 1)
(0, 0)
>>> ph.read1ByteTxRx(port, 1, 64)
(1, 0, 0)
>>> round(port.getCurrentTime(), 3)   # virtual milliseconds
2.24
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from dynamixel_sdk import PortHandler

from sim.errors import PortClosedError, SimConfigError

if TYPE_CHECKING:
    from sim.chain import SimulatedChain

__all__ = ["InProcessPort"]

_EPS = 1e-6  # s past a deadline, so the SDK's strict "> timeout" test fires


class InProcessPort(PortHandler):
    """A ``dynamixel_sdk.PortHandler`` whose wire is a :class:`~sim.chain.SimulatedChain`.

    Parameters
    ----------
    chain : SimulatedChain
        The simulated bus.
    latency_ms : float, optional
        USB latency-timer stand-in used in the packet timeout, ms (default 1.0).
    port_name : str, optional
        Name reported by ``getPortName()`` (default ``"sim://chain"``).
    """

    def __init__(
        self, chain: SimulatedChain, *, latency_ms: float = 1.0, port_name: str = "sim://chain"
    ) -> None:
        if not latency_ms >= 0.0:
            raise SimConfigError(f"latency_ms must be >= 0, got {latency_ms!r}")
        super().__init__(port_name)
        self.chain = chain
        self.latency_ms = float(latency_ms)
        self.baudrate = chain.baudrate

    # --- SDK PortHandler interface (camelCase is the SDK's) -------------------------
    def openPort(self) -> bool:
        """Open the port at the current baud rate."""
        return bool(self.setBaudRate(self.baudrate))

    def closePort(self) -> None:
        """Close the port (pending bytes stay on the simulated wire)."""
        self.is_open = False

    def clearPort(self) -> None:
        """Drop the status bytes that have already arrived (``reset_input_buffer``)."""
        self._require_open()
        self.chain.clear_input(self.chain.clock.now())

    def setupPort(self, cflag_baud: int) -> bool:
        """Configure the simulated adapter for ``self.baudrate`` (called by setBaudRate)."""
        self.is_open = True
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        self.chain.set_host_baudrate(self.baudrate)
        self.chain.clear_input(self.chain.clock.now())
        return True

    def getBytesAvailable(self) -> int:
        """Status bytes that have arrived and not been read."""
        self._require_open()
        return self.chain.available(self.chain.clock.now())

    def writePort(self, packet: bytes | bytearray | Sequence[int]) -> int:
        """Transmit ``packet`` now; return its length."""
        self._require_open()
        data = bytes(packet)
        self.chain.transmit(data, self.chain.clock.now())
        return len(data)

    def readPort(self, length: int) -> bytes:
        """Return up to ``length`` status bytes, advancing virtual time if none are there."""
        self._require_open()
        chain = self.chain
        clock = chain.clock
        now = clock.now()
        avail = chain.available(now)
        if avail:
            return chain.receive(min(length, avail), now)
        if length <= 0:
            return b""
        deadline = (self.packet_start_time + self.packet_timeout) / 1000.0 + _EPS
        arrival = chain.arrival_time(min(length, chain.pending)) if chain.pending else None
        if arrival is not None:
            target = deadline if now < deadline < arrival else arrival
        elif deadline > now:
            target = deadline
        else:
            target = now + chain.byte_time
        clock.sleep_until(target)
        return chain.receive(length, clock.now())

    def setPacketTimeout(self, packet_length: int) -> None:
        """Arm the timeout: ``packet_length`` bytes + ``2 × latency_ms`` + 2 ms."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """Arm the timeout for ``msec`` ms from now."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = msec

    def getCurrentTime(self) -> float:
        """The chain clock in milliseconds."""
        return self.chain.clock.now() * 1000.0

    def _require_open(self) -> None:
        if not self.is_open:
            raise PortClosedError(
                f"in-process port {self.port_name!r} is closed; call openPort() first"
            )
