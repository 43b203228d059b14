"""A ``dynamixel_sdk.PortHandler`` that waits instead of spinning (on :mod:`drivers.port`).

The stock handler (dynamixel-sdk 4.1.0) opens the port with ``timeout=0`` and the SDK's
``rxPacket`` loops on ``readPort()``, burning a full core while it waits for a reply; its
packet timeout adds a hard-coded ``2 × 16 ms`` latency allowance; it reads the wall clock
(``time.time``), which an NTP step can move; and it refuses any baud rate outside a fixed
list (1.5 M, 4.5 M, ...). :class:`SerialPortHandler` fixes all four and stays a drop-in
``PortHandler`` for every SDK call:

- ``clearPort()`` (which the SDK calls before every packet) drops the bytes received so far
  instead of waiting for the output to drain, so a late reply is never taken for a new one.
- ``readPort(n)`` blocks on the file descriptor (``poll``) until ``n`` bytes arrived or the
  packet deadline passed. Semantics are those of the SDK loop (which keeps reading until
  the length is there or the timeout fires), without the spinning.
- ``getCurrentTime`` is :func:`time.monotonic` in milliseconds.
- ``setPacketTimeout(n) = n · t_byte + 2 · latency_ms + margin_ms``; ``latency_ms`` defaults
  to the USB adapter's ``latency_timer`` (Linux sysfs) when it can be read, else 1 ms.
- ``setBaudRate`` accepts any positive rate; pyserial sets non-standard rates through
  ``BOTHER``/``termios2`` on Linux. A rate the adapter refuses raises :class:`PortError`
  from :meth:`SerialPortHandler.open`.

Examples
--------
>>> port = SerialPortHandler("/dev/ttyUSB-does-not-exist", latency_ms=1.0)
>>> port.getCFlagBaud(4_500_000)   # the stock handler answers -1
4500000
>>> try:
...     port.open(1_000_000)
... except PortError as err:
...     print(str(err).split(";")[0])
port /dev/ttyUSB-does-not-exist: cannot open it (No such file or directory)
"""

from __future__ import annotations

from typing import Any

from dynamixel_sdk import PortHandler

from drivers.errors import PortError
from drivers.port import OPEN_ERRORS, PolledPort, open_error

__all__ = ["SerialPortHandler"]


class SerialPortHandler(PolledPort, PortHandler):
    """Drop-in ``dynamixel_sdk.PortHandler`` with fd waits, a monotonic clock and any baud.

    Parameters
    ----------
    port_name, latency_ms, margin_ms, exclusive
        As :class:`drivers.port.PolledPort`.
    """

    def _init_port(self, port_name: str) -> None:
        PortHandler.__init__(self, port_name)  # the SDK's own attributes
        self.ser: Any = None
        self.is_open: bool = False

    # -- opening -----------------------------------------------------------------------
    def open(self, baudrate: int | None = None) -> None:
        """Open the port at ``baudrate`` (default: the current one), raising on failure.

        Raises
        ------
        PortError
            Naming the port and what to check (permissions, adapter, baud rate).
        """
        rate = self.baudrate if baudrate is None else int(baudrate)
        if rate <= 0:
            raise PortError(self.port_name, f"baud rate must be positive, got {rate}")
        try:
            ok = self.setBaudRate(rate)
        except OPEN_ERRORS as exc:
            raise open_error(self.port_name, exc, rate) from exc
        if not ok:
            raise PortError(self.port_name, f"cannot set {rate} baud")

    def setBaudRate(self, baudrate: int) -> bool:
        """Set any positive baud rate (reopens or reconfigures the port)."""
        baudrate = int(baudrate)
        if baudrate <= 0:
            return False
        self.baudrate = baudrate
        if self.is_open and self.ser is not None:
            self.ser.baudrate = baudrate
            self.tx_time_per_byte = (1000.0 / baudrate) * 10.0
            return True
        return bool(self.setupPort(baudrate))

    def clearPort(self) -> None:
        """Drop the bytes received and not read yet (the SDK calls this before each packet,
        so a late reply to an earlier packet is never taken for the next one's)."""
        if self.ser is not None:
            self.ser.reset_input_buffer()

    def getCFlagBaud(self, baudrate: int) -> int:
        """Accept every positive rate; the adapter itself decides when opening."""
        return int(baudrate) if int(baudrate) > 0 else -1

    def setupPort(self, cflag_baud: int) -> bool:
        """Open the serial device (raw, non-blocking) at ``self.baudrate``."""
        if self.is_open:
            self.closePort()
        self._device_opened(self.baudrate)
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True
