"""Transactions of the Feetech bus on a port: one instruction, its statuses, all or nothing.

A port is :class:`drivers.feetech.port.FeetechPort` or any object with its ``writePort`` /
``readPort`` / ``setPacketTimeout`` / ``setPacketTimeoutMillis`` / ``isPacketTimeout`` /
``getBytesAvailable`` / ``setBaudRate`` methods (the simulator's in-process port). Bytes that
arrived before a transaction are dropped first (:func:`send`, :func:`request`), so a late
reply is never taken for a new one; the packet timeout counts the instruction, the
expected replies and the port's latency allowance; ``readPort`` waits on the descriptor
(no busy-wait). :func:`collect` checks a reply at fixed offsets first and hands anything
else to the full decoder.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from drivers._bus_common import open_or_adopt, port_label
from drivers._scan_common import scanned_model, switch_rate
from drivers.bus import ServoInfo
from drivers.errors import BusError, BusTimeout, CorruptPacket, PortError, UnexpectedStatus
from drivers.feetech import protocol as p
from drivers.feetech.control_table import model_by_number
from drivers.feetech.port import FeetechPort
from drivers.port import TRANSPORT_ERRORS

__all__ = [
    "collect",
    "exchange",
    "firmware_number",
    "request",
    "scan_feetech",
    "send",
    "wire_cycle_time",
]


def firmware_number(major: int, minor: int) -> int:
    """One integer for ``ServoInfo.firmware``: ``major * 100 + minor`` (3.10 -> 310)."""
    return int(major) * 100 + int(minor)


def wire_cycle_time(
    n_servos: int, baudrate: int, *, read_length: int = 4, return_delay: float = 0.0
) -> float:
    """Wire time (s) of one streaming cycle: SYNC WRITE of the goal blocks + SYNC READ.

    10 bit times per byte; every servo's return delay counts (its status follows the
    previous one). An upper bound on the cycle rate (host and USB latency come on top).

    Examples
    --------
    >>> round(1 / wire_cycle_time(6, 1_000_000))   # 56 + 14 + 60 bytes at 1 Mbps
    769
    """
    n = int(n_servos)
    write = 8 + 8 * n  # FF FF FE LEN 83 41 07 [ID + 7 bytes] ... CHK
    instruction = 8 + n
    replies = n * (6 + read_length)
    return (write + instruction + replies) * 10.0 / float(baudrate) + n * return_delay


def send(port: Any, packet: bytes, op: str, ids: Sequence[int] = ()) -> None:
    """Drop what arrived so far, then write ``packet`` (no reply expected)."""
    _drain(port)
    if port.writePort(packet) != len(packet):
        raise partial_write(op, ids)


def partial_write(op: str, ids: Sequence[int]) -> BusError:
    """The error of a write the port took only part of."""
    return BusError(f"{op}: the port took only part of the packet", ids)


def _drain(port: Any) -> None:
    """Drop bytes that arrived before this transaction (a late reply is never taken as new)."""
    waiting = int(port.getBytesAvailable())
    if waiting > 0:
        port.readPort(waiting)


def request(port: Any, packet: bytes, reply_length: int, op: str, ids: Sequence[int]) -> bytes:
    """Drop what arrived, write ``packet``, wait for a reply of ``reply_length`` bytes.

    The packet timeout counts the instruction and the reply; returns what arrived by then
    (all of it, or less when the deadline passed).
    """
    if isinstance(port, FeetechPort):  # the same steps in one call
        data = port.transact(packet, reply_length)
        if data is None:
            raise partial_write(op, ids)
        return data
    send(port, packet, op, ids)
    port.setPacketTimeout(len(packet) + reply_length)
    return bytes(port.readPort(reply_length))  # waits until all of it is there, or the deadline


def exchange(
    port: Any,
    packet: bytes,
    ids: Sequence[int],
    length: int,
    op: str,
    names_of: Callable[[Sequence[int]], list[str | None]] | None = None,
) -> list[p.Frame]:
    """Write ``packet`` and read one status per ID, in order, each with ``length`` bytes.

    Raises
    ------
    BusTimeout
        Naming the IDs that did not answer (``names_of`` gives their joint names).
    CorruptPacket, UnexpectedStatus
        A bad checksum, a short status, or a status from an ID nobody asked.
    """
    data = request(port, packet, (6 + length) * len(ids), op, ids)
    return collect(port, data, ids, length, op, names_of)


def collect(
    port: Any,
    data: bytes,
    ids: Sequence[int],
    length: int,
    op: str,
    names_of: Callable[[Sequence[int]], list[str | None]] | None = None,
) -> list[p.Frame]:
    """The statuses of ``ids`` (``length`` bytes each) of a reply that began with ``data``.

    The fast check first; else the full decoder, reading the rest until the packet
    deadline. Raises as :func:`exchange`.
    """
    names_of = names_of or _nones
    fast = p.statuses_in_order(data, ids, length)
    if fast is not None:
        return fast
    expected = (6 + length) * len(ids)
    decoder = p.FrameDecoder(status=True)
    frames: list[p.Frame | p.BadChecksum] = decoder.feed(data)
    got = len(data)
    while len(frames) < len(ids):
        chunk = port.readPort(max(1, expected - got))
        if chunk:
            got += len(chunk)
            frames += decoder.feed(chunk)
        elif port.isPacketTimeout():
            break
    out: list[p.Frame] = []
    for k, frame in enumerate(frames[: len(ids)]):
        sid = ids[k]
        if isinstance(frame, p.BadChecksum):
            raise CorruptPacket(
                f"{op}: corrupt status where ID {sid} was due; check cabling and baud rate", [sid]
            )
        if frame.id != sid:
            later = list(ids[k + 1 :])
            if frame.id in later:  # the servos before it stayed silent
                j = k + 1 + later.index(frame.id)
                raise BusTimeout(ids[k:j], joints=names_of(ids[k:j]), operation=op)
            raise UnexpectedStatus(sid, frame.id, operation=op)
        if len(frame.params) != length:
            raise CorruptPacket(
                f"{op}: status from ID {sid} carries {len(frame.params)} bytes, expected {length}",
                [sid],
            )
        out.append(frame)
    if len(out) < len(ids):
        rest = ids[len(out) :]
        raise BusTimeout(rest, joints=names_of(rest), operation=op)
    return out


def scan_feetech(
    port: str | Any,
    baudrates: Iterable[int] = (1_000_000,),
    *,
    latency_ms: float | None = None,
    on_skip: Callable[[int, str], object] | None = None,
    window: float = 0.02,
) -> list[ServoInfo]:
    """Find every STS servo answering a broadcast PING, at each baud rate in turn.

    The arguments and the result are those of :func:`drivers.family.scan` (model and
    firmware read from each servo), and ``window``: seconds to collect ping replies at
    each rate (254 ID slots fit in 20 ms at 1 Mbps).
    """
    rates = list(baudrates)
    handler, owns = open_or_adopt(
        port,
        lambda path: FeetechPort(path, latency_ms=latency_ms),
        rates[0] if rates else 1_000_000,
        example="/dev/ttyACM0",
    )
    label = port_label(port, handler)
    found: list[ServoInfo] = []
    try:
        for rate in rates:
            if not switch_rate(handler, rate, on_skip):
                continue
            for sid in _broadcast_ping(handler, window):
                try:
                    (model,) = exchange(handler, p.read(sid, 3, 2), [sid], 2, "scan")
                    (fw,) = exchange(handler, p.read(sid, 0, 2), [sid], 2, "scan")
                except BusError:
                    continue
                number = int.from_bytes(model.params, "little")
                name = scanned_model(model_by_number, number)
                found.append(ServoInfo(sid, number, name, firmware_number(*fw.params), rate))
    except TRANSPORT_ERRORS as exc:
        raise PortError(label, f"lost during scan ({exc})") from exc
    finally:
        if owns:
            handler.closePort()
    return found


def _nones(ids: Sequence[int]) -> list[str | None]:
    return [None] * len(ids)


def _broadcast_ping(port: Any, window: float) -> list[int]:
    _drain(port)
    port.writePort(p.ping(p.BROADCAST_ID))
    port.setPacketTimeoutMillis(window * 1000.0)
    decoder = p.FrameDecoder(status=True)
    ids: set[int] = set()
    while True:
        chunk = port.readPort(6 * 254)
        if chunk:
            ids.update(f.id for f in decoder.feed(chunk) if isinstance(f, p.Frame))
        elif port.isPacketTimeout():
            return sorted(ids)
