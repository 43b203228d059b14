"""Real-time pseudo-terminal transport: any dynamixel-sdk program can open the slave path.

:class:`PtyServer` opens a pty, hands instruction bytes read from the master side to the
chain as they arrive, and writes each status packet back when its last byte would have
crossed the wire (wire time, return delay and fault latency are emulated on the chain's
clock, which must be real time — ``drivers.clock.MonotonicClock``). Status packets that
follow each other within ``hand_over`` (default 1 ms, a USB adapter's latency timer set to
1 ms) go to the client in one write when the last of them is complete: no byte reaches the
client before its wire time, and the server wakes once per burst, not once per packet. The
servos' dynamics are brought up to date with every instruction and, while the line is idle,
every :data:`_POLL` s. On Linux the serving thread runs with a 1 µs timer slack
(:data:`TIMER_SLACK`, restored when it returns) so a timed wake-up for a status packet is
not deferred by the kernel's default 50 µs. It follows the baud
rate the client sets on the slave (``termios`` input speed), so ``setBaudRate`` on the
client behaves as on a USB adapter. The server keeps its own slave descriptor open so a
client may close and reopen the port. Several servers (one chain and one pty per bus) can be
served from one thread with one wait (:func:`serve_all`): no thread hand-offs, and the
servers answer in the order their ptys became readable.

Shutdown order (reference §7, gotcha 9): a client should close its SDK port *before* the
server stops; the server closes its slave descriptor before the master.

Examples
--------
>>> import threading, dynamixel_sdk as sdk
>>> from drivers.clock import MonotonicClock
>>> from sim import SimServo, SimulatedChain
>>> chain = SimulatedChain([SimServo(1)], clock=MonotonicClock())
>>> server = PtyServer(chain)
>>> server.path.startswith("/dev/")
True
>>> thread = threading.Thread(target=server.serve_forever, daemon=True)
>>> thread.start()
>>> port = sdk.PortHandler(server.path)
>>> port.openPort()
True
>>> sdk.PacketHandler(2.0).ping(port, 1)
(1020, 0, 0)
>>> port.closePort()
>>> server.stop(); thread.join(5.0)
>>> server.closed
True
"""

from __future__ import annotations

import array
import contextlib
import math
import os
import select
import subprocess
import sys
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from sim.errors import PtyError, SimConfigError

if TYPE_CHECKING:
    from sim.chain import SimulatedChain

__all__ = [
    "OUTPUT_LIMIT",
    "PtyServer",
    "PtyStats",
    "ServeProcess",
    "serve_all",
    "serve_pty",
    "spawn_server",
]

_POLL = 0.05  # s: longest sleep, so stop requests are seen promptly
#: Timer slack of the serving thread, ns (Linux ``PR_SET_TIMERSLACK``; the default is 50 µs).
TIMER_SLACK = 1000
_PR_SET_TIMERSLACK, _PR_GET_TIMERSLACK = 29, 30
#: Writes whose hand-over lateness :class:`PtyStats` keeps (the most recent ones).
HANDOVER_SAMPLES = 100_000
#: Status bytes the server keeps for a client that is not reading (the pty itself holds only
#: a few kB); beyond this, new bytes are dropped, as a USB adapter's full receive FIFO does.
OUTPUT_LIMIT = 65536


def _termios_bauds() -> dict[int, int]:
    table = {}
    for bps in (
        9600,
        19200,
        38400,
        57600,
        115200,
        230400,
        460800,
        500000,
        576000,
        921600,
        1000000,
        1152000,
        1500000,
        2000000,
        2500000,
        3000000,
        3500000,
        4000000,
    ):
        const = getattr(termios, f"B{bps}", None)
        if const is not None:
            table[int(const)] = bps
    return table


_BAUDS = _termios_bauds()
_BOTHER = 0o010000  # Linux: "other" speed, the real rate is in struct termios2
_TCGETS2 = 0x802C542A  # Linux ioctl reading struct termios2 (as pyserial uses it)


def _custom_speed(fd: int) -> int | None:
    """The output speed of a Linux tty set to a non-standard rate (``BOTHER``), else None."""
    if not sys.platform.startswith("linux"):
        return None
    import fcntl

    buf = array.array("i", [0] * 64)
    try:
        fcntl.ioctl(fd, _TCGETS2, buf)
    except OSError:
        return None
    speed = int(buf[10])  # c_ospeed, after c_iflag..c_lflag, c_line + c_cc[19], c_ispeed
    return speed if speed > 0 else None


def _set_timer_slack(ns: int) -> int | None:
    """Set the calling thread's timer slack to ``ns``; return the previous one (None when
    the platform has no such setting or refuses it)."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    zero = ctypes.c_ulong(0)
    old = int(prctl(_PR_GET_TIMERSLACK, zero, zero, zero, zero))
    if old <= 0 or prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), zero, zero, zero) != 0:
        return None
    return old


@dataclass
class PtyStats:
    """What the server did: chunks read, packets written, CPU seconds of its thread.

    ``bytes_dropped`` counts status bytes lost because the client left more than
    :data:`OUTPUT_LIMIT` unread. ``handover_late`` keeps, for the last
    :data:`HANDOVER_SAMPLES` writes, how long after its wire time the last byte of each
    write went to the client, s: the server's own latency, which a benchmark over the pty
    measures on top of the wire (a real servo has none beyond its return delay).
    """

    reads: int = 0
    writes: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    bytes_dropped: int = 0
    cpu_time: float = 0.0
    wall_time: float = 0.0
    handover_late: deque[float] = field(default_factory=lambda: deque(maxlen=HANDOVER_SAMPLES))

    def handover_percentile(self, q: float) -> float:
        """The ``q``-th percentile (0-100) of :attr:`handover_late`, s (0 with no samples)."""
        values = sorted(self.handover_late)
        if not values:
            return 0.0
        return values[min(len(values) - 1, round(q / 100.0 * (len(values) - 1)))]


class PtyServer:
    """Serve ``chain`` on a new pseudo-terminal in real time.

    Parameters
    ----------
    chain : SimulatedChain
        The chain; its clock must be real time (seconds, monotonic).
    follow_baud : bool, optional
        Track the baud rate the client sets on the slave (default True).
    hand_over : float, optional
        Status packets complete within this many seconds of the first pending one are
        written in one piece when the last of them is complete (default 1 ms; 0: each
        packet on its own).
    """

    def __init__(
        self, chain: SimulatedChain, *, follow_baud: bool = True, hand_over: float = 1e-3
    ) -> None:
        if not hand_over >= 0.0:
            raise SimConfigError(
                f"hand_over must be >= 0 seconds, got {hand_over!r}", argument="hand_over"
            )
        self.chain = chain
        self.follow_baud = follow_baud
        self.hand_over = float(hand_over)
        self.stats = PtyStats()
        self._stop = threading.Event()
        self.closed = False
        self._pending = bytearray()  # status bytes the pty has not taken yet
        self._advanced = -math.inf  # when the dynamics were last brought up to date
        try:
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            self.path = os.ttyname(self._slave)
        except OSError as exc:
            raise PtyError(f"cannot open a pseudo-terminal for the simulated chain: {exc}") from exc

    def stop(self) -> None:
        """Ask :meth:`serve_forever` to return (thread-safe, also from a signal handler)."""
        self._stop.set()

    def _write(self, data: bytes) -> None:
        """Queue ``data`` for the client and write as much as the pty takes now.

        A client that does not read fills the pty (a few kB): what it cannot take waits,
        up to :data:`OUTPUT_LIMIT` bytes; beyond that new bytes are dropped (counted in
        ``stats.bytes_dropped``), as a USB adapter whose receive FIFO is full drops them.
        """
        room = OUTPUT_LIMIT - len(self._pending)
        if len(data) > room:
            self.stats.bytes_dropped += len(data) - max(room, 0)
            data = data[: max(room, 0)]
        self._pending += data
        while self._pending:
            try:
                n = os.write(self._master, self._pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # the pty is gone: nobody can read these any more
                self.stats.bytes_dropped += len(self._pending)
                self._pending.clear()
                return
            if n <= 0:
                return
            del self._pending[:n]

    def _host_baud(self) -> int | None:
        """The baud rate the client set on the slave; a non-standard one (pyserial sets
        e.g. 12345 baud with ``BOTHER``) is read exactly, so servos at another rate stay
        silent as on a real bus. None when it cannot be read."""
        try:
            speed = int(termios.tcgetattr(self._slave)[4])
        except termios.error:
            return None
        if speed == _BOTHER:
            return _custom_speed(self._slave)
        return _BAUDS.get(speed)

    def serve_forever(self) -> PtyStats:
        """Answer the client until :meth:`stop`; then close the pty and return the stats."""
        return serve_all([self])[0]

    def _timeout(self, now: float) -> float:
        """Seconds until this server has status bytes to hand over (at most :data:`_POLL`)."""
        due = self.chain.next_packet_arrival(self.hand_over)
        return _POLL if due is None else min(_POLL, max(0.0, due - now))

    def _service(self, readable: bool, writable: bool) -> None:
        """One turn of the serving loop after the wait: take the client's bytes, hand over
        the status bytes that are due, keep the dynamics current while idle."""
        chain, stats, clock = self.chain, self.stats, self.chain.clock
        if writable:
            self._write(b"")  # the client read some: send what was waiting
        now = clock.now()
        if now - self._advanced >= _POLL:  # keep the dynamics current while idle
            chain.advance(now)
            self._advanced = now
        if readable:
            try:
                data = os.read(self._master, 65536)
            except BlockingIOError:
                data = b""
            except OSError:  # EIO: no client has the slave open (we hold one)
                data = b""
            if data:
                if self.follow_baud:
                    baud = self._host_baud()
                    if baud is not None and baud != chain.baudrate:
                        chain.set_host_baudrate(baud)
                stats.reads += 1
                stats.bytes_in += len(data)
                chain.transmit(data, now)
                self._advanced = now
        n = chain.available(now)
        if n:
            due_at = chain.arrival_time(n)
            out = chain.receive(n, now)
            self._write(out)
            if due_at is not None:
                stats.handover_late.append(clock.now() - due_at)
            stats.writes += 1
            stats.bytes_out += len(out)

    def close(self) -> None:
        """Close the slave descriptor, then the master."""
        if self.closed:
            return
        self.closed = True
        for fd in (self._slave, self._master):
            with contextlib.suppress(OSError):
                os.close(fd)


def serve_all(servers: Sequence[PtyServer]) -> list[PtyStats]:
    """Serve every server's chain from the calling thread, one wait for all of them.

    One ``select`` waits on every pty and on the earliest status hand-over due among the
    chains, so several buses cost one thread and no hand-offs between threads. Returns
    when any server is stopped (:meth:`PtyServer.stop`), after closing all of them. The
    loop's CPU time is shared out evenly among the servers' stats.

    Parameters
    ----------
    servers : sequence of PtyServer
        At least one; each serves its own chain on its own pty.

    Returns
    -------
    list of PtyStats
        Each server's, in order.
    """
    if not servers:
        raise SimConfigError("serve_all needs at least one PtyServer", argument="servers")
    cpu0, wall0 = time.thread_time(), time.monotonic()
    masters = [srv._master for srv in servers]
    stops = [srv._stop for srv in servers]
    for srv in servers:
        srv._advanced = srv.chain.clock.now()
    slack = _set_timer_slack(TIMER_SLACK)
    try:
        while not any(stop.is_set() for stop in stops):
            deadlines = []  # each on its own chain's clock
            waits = []
            for srv in servers:
                now = srv.chain.clock.now()
                waits.append(srv._timeout(now))
                deadlines.append(now + waits[-1])
            timeout = min(waits)
            waiting = [srv._master for srv in servers if srv._pending]
            readable, writable, _ = select.select(masters, waiting, [], timeout)
            timed_out = not readable and not writable
            # a server whose pty is quiet and whose own wait has not run out has nothing
            # to do (its status bytes are not due yet: no partial hand-over for it)
            for srv, wait, deadline in zip(servers, waits, deadlines, strict=True):
                r, w = srv._master in readable, srv._master in writable
                if r or w or (timed_out and wait == timeout):
                    srv._service(r, w)
                elif srv.chain.clock.now() >= deadline:
                    srv._service(False, False)
    finally:
        if slack is not None:
            _set_timer_slack(slack)
        cpu, wall = time.thread_time() - cpu0, time.monotonic() - wall0
        for srv in servers:
            srv.stats.cpu_time += cpu / len(servers)
            srv.stats.wall_time += wall
            srv.close()
    return [srv.stats for srv in servers]


def serve_pty(
    chain: SimulatedChain,
    *,
    on_ready: Callable[[str], None] | None = None,
    server: PtyServer | None = None,
) -> PtyStats:
    """Serve ``chain`` on a pty in the calling thread until the server is stopped.

    Parameters
    ----------
    chain : SimulatedChain
        The chain (with a real-time clock).
    on_ready : callable, optional
        Called with the slave path once the pty is open, before serving.
    server : PtyServer, optional
        A server built beforehand (to keep a handle for :meth:`PtyServer.stop`).

    Returns
    -------
    PtyStats
    """
    srv = server if server is not None else PtyServer(chain)
    if on_ready is not None:
        on_ready(srv.path)
    return srv.serve_forever()


@dataclass(frozen=True)
class ServeProcess:
    """A ``hermite sim serve`` subprocess started by :func:`spawn_server`.

    Attributes
    ----------
    process : subprocess.Popen
        The server (text ``stdout`` and ``stderr`` pipes). Stop it with SIGINT or SIGTERM
        (exit status 0, summary on ``stderr``) after closing the client's port.
    path : str
        The pty slave path to open, e.g. ``/dev/pts/3``.
    banner : str
        The first line it printed, e.g. ``serving 6 servos on /dev/pts/3``.
    """

    process: subprocess.Popen[str]
    path: str
    banner: str


def spawn_server(config: str | os.PathLike[str], *args: str, timeout: float = 20.0) -> ServeProcess:
    """Start ``hermite sim serve --config CONFIG ARGS...`` and wait for its first line.

    Parameters
    ----------
    config : path-like
        Robot config (TOML) the server simulates.
    *args : str
        More ``hermite sim serve`` arguments, e.g. ``"--return-delay", "0"``.
    timeout : float
        Wall-clock seconds to wait for the ``serving N servos on PATH`` line.

    Returns
    -------
    ServeProcess
        The running process, its pty path and that line.

    Raises
    ------
    PtyError
        The server printed nothing within ``timeout`` or something else first (it is killed;
        the message quotes its first line and the end of its stderr).
    """
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "hermite", "sim", "serve", "--config", str(config)]
    proc = subprocess.Popen(
        [*cmd, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    if proc.stdout is None:  # pragma: no cover - stdout=PIPE always gives one
        raise PtyError("hermite sim serve: no stdout pipe")
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    line = proc.stdout.readline().strip() if ready else ""
    if not line.startswith("serving ") or " servos on " not in line:
        proc.kill()
        _, err = proc.communicate()
        tail = err.strip().splitlines()[-1] if err.strip() else "(nothing)"
        if not ready:
            said = f"printed nothing in {timeout:g} s"
        elif line:
            said = f"printed {line!r} first"
        else:
            said = f"exited with status {proc.returncode} before printing"
        raise PtyError(
            f"hermite sim serve --config {Path(config)} did not start: it {said}; stderr: {tail}"
        )
    return ServeProcess(proc, line.split()[-1], line)
