"""Finding servos and sizing a cycle: :func:`scan_bus`, :func:`wire_cycle_time`.

Both speak Protocol 2.0 through dynamixel-sdk; a transport error while scanning is a
:class:`~drivers.errors.PortError`, never a traceback.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable
from typing import Any

from dynamixel_sdk import PacketHandler

from drivers._scan_common import scanned_model, switch_rate
from drivers.bus import ServoInfo
from drivers.dynamixel.models import model_by_number
from drivers.dynamixel.port import SerialPortHandler
from drivers.errors import PortError
from drivers.port import TRANSPORT_ERRORS

__all__ = ["scan_bus", "wire_cycle_time"]


def wire_cycle_time(
    n_servos: int,
    baudrate: int,
    *,
    fast: bool = True,
    read_length: int = 10,
    return_delay: float = 0.0,
) -> float:
    """Wire time (s) of one streaming cycle: sync write of goals + (fast) sync read.

    Reference §5: 10 bit-times per byte; every servo's return delay with Sync Read, one
    with Fast Sync Read. An upper bound on the cycle rate (host and USB latency come on top).

    Parameters
    ----------
    n_servos : int
    baudrate : int
        bit/s.
    fast : bool
        Fast Sync Read (one reply frame) instead of Sync Read.
    read_length : int
        Bytes read per servo (10 = current + velocity + position, what ``read_state`` reads).
    return_delay : float
        Return Delay Time per servo, s.

    Examples
    --------
    >>> round(1 / wire_cycle_time(6, 1_000_000, fast=False, read_length=4))  # ref §5: 649 Hz
    649
    >>> round(1 / wire_cycle_time(6, 1_000_000, fast=True, read_length=4))   # 833 Hz
    833
    """
    n = int(n_servos)
    write = 14 + 5 * n
    instruction = 14 + n
    reply = 8 + n * (read_length + 4) if fast else n * (11 + read_length)
    delays = return_delay if fast else n * return_delay
    return (write + instruction + reply) * 10.0 / float(baudrate) + delays


def scan_bus(
    port: str | Any,
    baudrates: Iterable[int] = (1_000_000,),
    *,
    latency_ms: float | None = None,
    on_skip: Callable[[int, str], object] | None = None,
) -> list[ServoInfo]:
    """Find every servo answering a broadcast ping, at each baud rate in turn.

    The arguments and the result are those of :func:`drivers.family.scan`; ``port`` may
    be a ready ``dynamixel_sdk.PortHandler``.

    Raises
    ------
    PortError
        The port cannot be opened, is lost, or refused every rate.
    """
    ph = PacketHandler(2.0)
    owns = isinstance(port, (str, os.PathLike))
    handler: Any = SerialPortHandler(os.fspath(port), latency_ms=latency_ms) if owns else port
    label = os.fspath(port) if owns else str(getattr(port, "port_name", "port"))
    found: list[ServoInfo] = []
    refused: list[int] = []
    rates = list(baudrates)
    try:
        for k, rate in enumerate(rates):
            if owns and k == 0:
                handler.open(rate)
            else:
                if not switch_rate(handler, rate, on_skip):
                    refused.append(rate)
                    continue
            data, _result = _handler_call(ph.broadcastPing, handler, label)
            for sid, (number, firmware) in sorted(data.items()):
                name = scanned_model(model_by_number, int(number))
                found.append(ServoInfo(int(sid), int(number), name, int(firmware), int(rate)))
        if rates and len(refused) == len(rates):
            raise PortError(label, f"cannot set {', '.join(map(str, refused))} baud")
    except BaseException:
        if owns and getattr(handler, "is_open", False):
            with contextlib.suppress(*TRANSPORT_ERRORS):  # the first error is the one to tell
                handler.closePort()
        raise
    if owns and getattr(handler, "is_open", False):
        try:
            handler.closePort()
        except TRANSPORT_ERRORS as exc:
            raise PortError(label, f"closing it failed ({exc})") from exc
    return found


def _handler_call(fn: Callable[..., Any], handler: Any, label: str) -> Any:
    """Call an SDK function on ``handler``, turning serial failures into PortError."""
    try:
        return fn(handler)
    except TRANSPORT_ERRORS as exc:
        handler.is_using = False
        raise PortError(label, f"lost during scan ({exc})") from exc
