"""The serial port of a Feetech bus: waits on the fd, monotonic deadlines, any baud rate.

Built on :mod:`drivers.port` (the parts every family shares). Its methods are the port
interface of the servo SDKs (``writePort``, ``readPort``, ``setPacketTimeout``, ...), the
same interface the simulator's in-process port has, so :mod:`drivers.feetech.link` drives
either and the official ``scservo_sdk`` could drive this one:

- ``readPort(n)`` waits on the descriptor until ``n`` bytes arrived or the packet deadline
  passed (never spinning).
- ``setPacketTimeout(n) = n · t_byte + 2 · latency_ms + margin_ms``; ``latency_ms`` defaults
  to the USB adapter's ``latency_timer`` (Linux sysfs), else 1 ms.
- any positive baud rate (the STS codes go down to 38 400 and up to 1 M).
- ``transact(packet, n)`` is one transaction of :mod:`drivers.feetech.link` in one call:
  what ``getBytesAvailable`` + ``readPort`` (drop what waits), ``writePort``,
  ``setPacketTimeout(len(packet) + n)`` and ``readPort(n)`` do, with one ``poll`` to learn
  that nothing waits.

Examples
--------
>>> port = FeetechPort("/dev/ttyUSB-does-not-exist", latency_ms=1.0)
>>> port.is_open, port.latency_ms
(False, 1.0)
>>> port.open(0)
Traceback (most recent call last):
...
drivers.errors.PortError: port /dev/ttyUSB-does-not-exist: baud rate must be positive, got 0; ...
"""

from __future__ import annotations

from typing import Any

from drivers.errors import PortError
from drivers.port import OPEN_ERRORS, PolledPort, open_error, read_until, write_all

__all__ = ["FeetechPort"]


class FeetechPort(PolledPort):
    """A pyserial port with fd waits and a latency allowance.

    Parameters
    ----------
    port_name, latency_ms, margin_ms, exclusive
        As :class:`drivers.port.PolledPort` (e.g. ``/dev/ttyACM0`` or a pty from ``hermite
        sim serve``).
    """

    def _init_port(self, port_name: str) -> None:
        self.port_name = port_name
        self.baudrate = 1_000_000
        self.is_open = False
        self.ser: Any = None
        self.tx_time_per_byte = 0.01
        self.packet_start_time = 0.0
        self.packet_timeout = 0.0

    def open(self, baudrate: int) -> None:
        """Open the device at ``baudrate`` bit/s.

        Raises
        ------
        PortError
            Naming the port and what to check (missing, permissions, in use, baud rate).
        """
        if int(baudrate) <= 0:
            raise PortError(self.port_name, f"baud rate must be positive, got {baudrate}")
        try:
            self.setBaudRate(int(baudrate))
        except OPEN_ERRORS as exc:
            raise open_error(self.port_name, exc, int(baudrate)) from exc

    def setBaudRate(self, baudrate: int) -> bool:
        """Switch to ``baudrate`` (opening the device the first time)."""
        self.baudrate = int(baudrate)
        self.tx_time_per_byte = 10_000.0 / self.baudrate  # ms per byte
        if self.is_open:
            self.ser.baudrate = self.baudrate
            return True
        self._device_opened(self.baudrate)
        return True

    def getBaudRate(self) -> int:
        """The current bit rate."""
        return self.baudrate

    def getBytesAvailable(self) -> int:
        """Bytes received and not read yet."""
        return int(self.ser.in_waiting)

    def setPacketTimeoutMillis(self, msec: float) -> None:
        """Deadline ``msec`` ms from now."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = float(msec)

    def isPacketTimeout(self) -> bool:
        """Whether the packet deadline has passed."""
        return self._remaining_ms() <= 0.0

    def transact(self, packet: bytes, reply_length: int) -> bytes | None:
        """Drop what waits, write ``packet``, read a reply of ``reply_length`` bytes.

        Returns what arrived by the packet deadline (all of it, or less once it passed),
        or None when the port took only part of ``packet``.
        """
        poller = self._poller
        if poller is None or poller.poll(0):  # something waits (or cannot tell): drop it
            waiting = self.getBytesAvailable()
            if waiting > 0:
                self.readPort(waiting)
        if write_all(self.ser, self._fd, packet) != len(packet):
            return None
        self.setPacketTimeout(len(packet) + reply_length)
        return read_until(self._fd, poller, reply_length, self._remaining_ms)
