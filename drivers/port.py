"""Serial-port parts every servo family shares: waits on the fd, deadlines, transport errors.

- :func:`adapter_latency_ms`: the USB adapter's latency timer (Linux sysfs).
- :func:`open_serial`: a raw, non-blocking pyserial port in low-latency mode, with a
  ``poll`` object on its descriptor; :func:`read_until` reads ``n`` bytes waiting on that
  descriptor (never spinning) until they are there or a deadline has passed;
  :func:`write_all` writes with one system call where the driver takes the whole packet.
- :func:`open_error`: the :class:`~drivers.errors.PortError` that says why a port did not
  open (missing, permissions, in use, baud rate).
- :data:`TRANSPORT_ERRORS`: what a lost transport raises (pyserial, termios, the OS, a
  closed pipe); drivers turn each into :class:`~drivers.errors.PortError`.
- :class:`Deadline`: the one helper for "retry until this much time has passed" on an
  injected clock; :func:`settle`: what a retry does first (wait, drop a late reply).
- :class:`PolledPort`: the timing half of the SDK port interface (latency allowance,
  packet deadlines on the monotonic clock, fd-waiting ``readPort``, ``writePort``,
  ``closePort``) and the constructor with its timing options, the base of each family's port
  class.

Examples
--------
>>> from drivers.clock import MonotonicClock
>>> d = Deadline(MonotonicClock(), 10.0)
>>> d.expired(), 9.0 < d.remaining() <= 10.0
(False, True)
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import serial

from drivers.errors import PortError
from trajectory.errors import InvalidInput

if TYPE_CHECKING:
    from drivers.clock import Clock

__all__ = [
    "OPEN_ERRORS",
    "SETTLE_TIME",
    "TRANSPORT_ERRORS",
    "Deadline",
    "PolledPort",
    "adapter_latency_ms",
    "open_error",
    "open_serial",
    "read_until",
    "settle",
    "write_all",
]


def _transport_errors() -> tuple[type[BaseException], ...]:
    errors: list[type[BaseException]] = [OSError, EOFError, serial.SerialException]
    with contextlib.suppress(ImportError):  # POSIX only
        import termios

        errors.append(termios.error)
    return tuple(errors)


#: Exceptions meaning the transport failed or vanished (``serial.SerialException``,
#: ``termios.error`` such as ``(5, 'Input/output error')`` from an unplugged adapter,
#: ``OSError``, ``EOFError``).
TRANSPORT_ERRORS: tuple[type[BaseException], ...] = _transport_errors()
#: What opening or reconfiguring a device raises for a port or baud rate it will not take.
OPEN_ERRORS: tuple[type[BaseException], ...] = (*TRANSPORT_ERRORS, ValueError)


class Deadline:
    """A point in time ``seconds`` after now on ``clock``.

    Parameters
    ----------
    clock : Clock
        The time source (a virtual clock in tests).
    seconds : float
        Time allowed, s.
    """

    def __init__(self, clock: Clock, seconds: float) -> None:
        self._clock = clock
        self.at = clock.now() + float(seconds)

    def remaining(self) -> float:
        """Seconds left (negative once passed)."""
        return self.at - self._clock.now()

    def expired(self) -> bool:
        """Whether the deadline has passed."""
        return self.remaining() <= 0.0


def adapter_latency_ms(port_name: str) -> float | None:
    """The USB-serial adapter's latency timer in ms (Linux sysfs), or None if unknown.

    FTDI adapters hold received bytes for up to this long before a USB transfer (16 ms by
    default, 1 ms after ``echo 1 > .../latency_timer``).
    """
    try:
        name = Path(os.path.realpath(port_name)).name
        text = Path(f"/sys/bus/usb-serial/devices/{name}/latency_timer").read_text()
        return float(text.strip())
    except (OSError, ValueError):
        return None


def open_error(port_name: str, exc: BaseException, rate: int) -> PortError:
    """The :class:`PortError` for a port that did not open at ``rate`` baud because of ``exc``."""
    code = getattr(exc, "errno", None)
    if code is None and exc.args and isinstance(exc.args[0], int):
        code = exc.args[0]
    if code == errno.ENOENT:
        return PortError(port_name, "cannot open it (No such file or directory)")
    if code in (errno.EACCES, errno.EPERM):
        return PortError(
            port_name,
            "permission denied",
            hint="add your user to the 'dialout' group (Linux) or check the device mode",
        )
    if code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "lock" in str(exc):
        return PortError(
            port_name,
            "it is in use by another program",
            hint="close the other program (another hermite, a terminal, ModemManager)",
        )
    if code == errno.EINVAL or isinstance(exc, ValueError):
        return PortError(
            port_name,
            f"the adapter refused {rate} baud ({exc})",
            hint="pick a rate that both the adapter and the servos support",
        )
    return PortError(port_name, f"cannot open it ({exc})")


def open_serial(
    port_name: str, baudrate: int, *, exclusive: bool
) -> tuple[Any, select.poll | None]:
    """Open ``port_name`` raw and non-blocking, low latency; return it and a poller on it.

    The poller is None where ``poll`` is missing (then reads do not wait).
    """
    kwargs: dict[str, object] = {}
    if exclusive and os.name == "posix":
        kwargs["exclusive"] = True
    ser = serial.Serial(
        port=port_name, baudrate=baudrate, bytesize=serial.EIGHTBITS, timeout=0, **kwargs
    )
    if sys.platform.startswith("linux"):
        # ASYNC_LOW_LATENCY: ask the driver to hand bytes over at once (not on a pty)
        with contextlib.suppress(OSError, ValueError, AttributeError):
            ser.set_low_latency_mode(True)
    ser.reset_input_buffer()
    poller = None
    if hasattr(select, "poll") and os.name == "posix":
        poller = select.poll()
        poller.register(ser.fileno(), select.POLLIN | select.POLLERR | select.POLLHUP)
    return ser, poller


def read_until(
    fd: int, poller: select.poll | None, length: int, remaining_ms: Callable[[], float]
) -> bytes:
    """Read up to ``length`` bytes from the descriptor ``fd``, waiting on it (``poller``)
    until they arrive or time runs out.

    One ``poll`` and one ``read`` per burst of bytes, so a reply that arrives in one piece
    costs two system calls. Returns early with fewer bytes only when ``remaining_ms()`` (ms
    left) is <= 0; without a poller it reads what is there, without waiting.

    Raises
    ------
    serial.SerialException
        The descriptor reports data but reads none (the device went away).
    """
    data = b""
    while True:
        if poller is not None and not poller.poll(max(remaining_ms(), 0.0)):
            return data  # the deadline passed with nothing more to read
        try:
            chunk = os.read(fd, length - len(data))
        except BlockingIOError:
            chunk = None
        if chunk == b"":  # readable, yet nothing: disconnected (as pyserial reports it)
            raise serial.SerialException("device reports readiness to read but returned no data")
        if chunk:
            data += chunk
        if len(data) >= length or poller is None or remaining_ms() <= 0.0:
            return data


def write_all(ser: Any, fd: int, data: bytes) -> int:
    """Write ``data`` to the descriptor ``fd`` of ``ser``; return how many bytes went out.

    One ``write`` in the common case; a partial write (the driver's buffer full) finishes
    through ``ser.write``, which waits for room.
    """
    try:
        n = os.write(fd, data)
    except BlockingIOError:
        n = 0
    if n < len(data):
        n += int(ser.write(data[n:]))
    return n


#: How long a failed transaction waits before its retry, s: a reply that came too late
#: (the servo or the host was slow) arrives meanwhile and is dropped, so the retry cannot
#: take it for its own. A loaded host delivers such replies within a few ms.
SETTLE_TIME = 0.02


def settle(port: Any, clock: Clock, seconds: float = SETTLE_TIME) -> int:
    """Wait ``seconds`` on ``clock``, then drop the bytes that arrived; return how many.

    Before a retry of a transaction that timed out or came back corrupt (connect,
    configure, close): the late reply of the failed attempt must not be taken as the reply
    to the retry (a READ of the same length from the same servo would be, silently).
    """
    clock.sleep_until(clock.now() + seconds)
    waiting = int(port.getBytesAvailable())
    if waiting > 0:
        port.readPort(waiting)
    return max(waiting, 0)


class PolledPort:
    """The SDK port methods on timing and reading that every family's port shares (a base).

    ``setPacketTimeout(n) = n · t_byte + 2 · latency_ms + margin_ms`` on
    :func:`time.monotonic` in ms; ``readPort(n)`` waits on the descriptor (:func:`read_until`)
    until ``n`` bytes arrived or that deadline passed. The family's port class sets its own
    attributes in :meth:`_init_port`, calls :meth:`_device_opened` once its device is open,
    and sets ``tx_time_per_byte`` (ms) from the baud rate. Names are the SDK's (camelCase),
    as the SDKs call them.

    Parameters
    ----------
    port_name : str
        Device path, e.g. ``/dev/ttyUSB0`` or a pty slave from ``hermite sim serve``.
    latency_ms : float, optional
        Allowance (ms) for the adapter/host latency, counted twice per packet timeout
        (the SDKs hard-code 16). Default: the adapter's sysfs ``latency_timer`` (read again
        after opening in low-latency mode, which sets FTDI adapters to 1 ms), else 1 ms.
        With an FTDI adapter left at 16 ms, replies can wait that long: ``echo 1 >
        /sys/bus/usb-serial/devices/ttyUSB0/latency_timer`` (root) if the mode did not take.
    margin_ms : float
        Constant added to every packet timeout, ms (the SDKs use 2).
    exclusive : bool
        Lock the device so a second program cannot open it concurrently (POSIX).

    Raises
    ------
    trajectory.errors.InvalidInput
        ``latency_ms`` or ``margin_ms`` negative.
    """

    port_name: str
    ser: Any
    is_open: bool
    tx_time_per_byte: float
    packet_start_time: float
    packet_timeout: float

    def __init__(
        self,
        port_name: str,
        *,
        latency_ms: float | None = None,
        margin_ms: float = 2.0,
        exclusive: bool = True,
    ) -> None:
        self._init_port(port_name)
        self._latency_auto = latency_ms is None
        if latency_ms is None:
            latency_ms = adapter_latency_ms(port_name)
        self.latency_ms = 1.0 if latency_ms is None else float(latency_ms)
        if not (self.latency_ms >= 0.0 and margin_ms >= 0.0):
            raise InvalidInput(
                f"latency_ms and margin_ms must be >= 0, got {latency_ms!r}, {margin_ms!r}",
                argument="latency_ms" if not self.latency_ms >= 0.0 else "margin_ms",
            )
        self.margin_ms = float(margin_ms)
        self.exclusive = bool(exclusive)
        self._poller: Any = None
        self._fd = -1

    def _init_port(self, port_name: str) -> None:
        """Set the family's own port attributes, closed (first thing the constructor does)."""
        raise NotImplementedError

    def _device_opened(self, baudrate: int) -> None:
        """Open the device at ``baudrate``; re-read the latency timer if it was not given."""
        self.ser, self._poller = open_serial(self.port_name, baudrate, exclusive=self.exclusive)
        self._fd = int(self.ser.fileno())
        self.is_open = True
        if self._latency_auto:  # ftdi_sio drops its latency timer to 1 ms in low-latency mode
            found = adapter_latency_ms(self.port_name)
            if found is not None:
                self.latency_ms = found

    def closePort(self) -> None:
        """Close the device (safe to call twice)."""
        if self.ser is not None:
            self.ser.close()
        self.is_open = False
        self._poller = None

    def getCurrentTime(self) -> float:
        """Monotonic time in ms."""
        return time.monotonic() * 1000.0

    def setPacketTimeout(self, packet_length: int) -> None:
        """Deadline for a reply of ``packet_length`` bytes: wire time + latency allowance."""
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = (
            self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + self.margin_ms
        )

    def readPort(self, length: int) -> bytes:
        """Read up to ``length`` bytes, waiting on the fd until they arrive or time runs out.

        Returns early with fewer bytes only when the packet deadline has passed.
        """
        return read_until(self._fd, self._poller, length, self._remaining_ms)

    def writePort(self, packet: bytes | Sequence[int]) -> int:
        """Write ``packet`` (bytes or the SDK's list of ints); return how many bytes went."""
        return write_all(self.ser, self._fd, bytes(packet))

    def _remaining_ms(self) -> float:
        return self.packet_start_time + self.packet_timeout - self.getCurrentTime()
