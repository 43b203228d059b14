"""`hermite sim serve` on a real pseudo-terminal, talked to with the unmodified SDK in real time.

No sleeps: the test polls with SDK calls (each bounded by the SDK's own timeout) under a
wall-clock deadline. The stock SDK's packet timeout (its 16 ms latency timer, twice) is
shorter than the stalls a loaded machine gives the server, so a one-shot transaction that
must succeed is tried up to five times (:func:`tests._helpers.retried`), and one that must
time out fails every time; timings are bounded only from the side a stall cannot break.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import dynamixel_sdk as sdk
import pytest

from sim import ServeProcess, spawn_server
from tests._helpers import drain, frozen_heap, retried

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "configs" / "arm6.toml"

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


def start_server(*extra: str) -> ServeProcess:
    return spawn_server(CONFIG, "--return-delay", "0", *extra, timeout=20.0)


def stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait(5)


@pytest.fixture
def server() -> Iterator[ServeProcess]:
    served = start_server()
    try:
        yield served
    finally:
        stop(served.process)


def test_sim_serve_answers_the_sdk_in_real_time(server: ServeProcess) -> None:
    line = server.banner
    prefix = "serving 6 servos on "
    assert line.startswith(prefix), line
    path = line[len(prefix) :]
    assert path == server.path
    assert path.startswith("/dev/pts/")

    port = sdk.PortHandler(path)
    assert port.openPort()
    ph = sdk.PacketHandler(2.0)
    try:
        with frozen_heap():
            _sdk_session(port, ph)
    finally:
        port.closePort()  # the SDK port first, then the server (reference §7, gotcha 9)

    server.process.send_signal(signal.SIGINT)
    assert server.process.wait(10) == 0
    assert server.process.stderr is not None
    err = server.process.stderr.read()
    assert "Traceback" not in err
    assert "stopped:" in err


def _sdk_session(port: sdk.PortHandler, ph: sdk.PacketHandler) -> None:
    """Ping, sync write a goal, poll with sync reads until every servo is there."""
    found, result = retried(
        lambda: ph.broadcastPing(port), lambda r: len(r[0]) == 6, between=lambda: drain(port)
    )
    assert result == sdk.COMM_SUCCESS
    assert sorted(found) == [1, 2, 3, 4, 5, 6]
    assert all(model == 1020 for model, _ in found.values())

    assert ph.write1ByteTxOnly(port, sdk.BROADCAST_ID, 64, 1) == sdk.COMM_SUCCESS
    sw = sdk.GroupSyncWrite(port, ph, 116, 4)
    sr = sdk.GroupSyncRead(port, ph, 132, 4)
    for i in range(1, 7):
        assert sw.addParam(i, list((2048 + 200).to_bytes(4, "little")))
        sr.addParam(i)
    assert sw.txPacket() == sdk.COMM_SUCCESS

    # poll until every servo has moved there, bounded by a wall-clock deadline
    deadline = time.monotonic() + 10.0
    cycles = 0
    t0 = time.monotonic()
    while True:
        cycles += 1
        if sr.txRxPacket() == sdk.COMM_SUCCESS and all(
            abs(sr.getData(i, 132, 4) - 2248) <= 2 for i in range(1, 7)
        ):
            break
        assert time.monotonic() < deadline, "servos did not reach the goal in 10 s"
    elapsed = time.monotonic() - t0
    # a real XM430 needs ~0.15-0.3 s for 200 ticks from rest: the server runs in real time
    # (a stall can only lengthen it: no upper bound but the deadline)
    assert elapsed > 0.08, elapsed
    assert cycles >= 2  # the first poll did not find them there: the motion takes time

    # fast sync read works over the pty too
    assert retried(sr.fastSyncRead, lambda r: r == sdk.COMM_SUCCESS) == sdk.COMM_SUCCESS
    # wire time is emulated: a 6-servo sync read at 1 Mbps takes at least its wire time
    for _ in range(5):  # the first that succeeds (a timed-out one took longer anyway)
        t1 = time.monotonic()
        if sr.txRxPacket() == sdk.COMM_SUCCESS:
            break
    assert time.monotonic() - t1 >= (20 + 6 * 15) * 10e-6


def test_sim_serve_stops_cleanly_on_sigterm(server: ServeProcess) -> None:
    assert server.banner.startswith("serving 6 servos on /dev/")
    server.process.send_signal(signal.SIGTERM)
    assert server.process.wait(10) == 0


def test_sim_serve_applies_faults_from_its_start() -> None:
    served = start_server("--faults", "silent=3@0-600", "--baud", "57600")
    proc = served.process
    try:
        port = sdk.PortHandler(served.path)
        assert port.openPort()
        assert port.setBaudRate(57_600)
        ph = sdk.PacketHandler(2.0)
        try:
            ok = sdk.COMM_SUCCESS
            ping = retried(
                lambda: ph.ping(port, 2), lambda r: r[1] == ok, between=lambda: drain(port)
            )
            assert ping[1] == sdk.COMM_SUCCESS
            # silent from the start: no answer in five tries
            assert [ph.ping(port, 3)[1] for _ in range(5)] == [sdk.COMM_RX_TIMEOUT] * 5
        finally:
            port.closePort()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
    finally:
        stop(proc)


def test_sim_serve_is_silent_at_a_non_standard_host_baud(
    server: ServeProcess, capsys: pytest.CaptureFixture[str]
) -> None:
    # pyserial sets 12345 baud with BOTHER (termios reports no standard speed): the server
    # reads the real rate, so the servos at 1 Mbps do not answer, as on a real bus.
    from hermite import main

    path = server.path
    assert main(["scan", "--port", path, "--baud", "12345"]) == 1
    assert f"no servo answered on {path} at 12345 baud" in capsys.readouterr().out
    # a user's allowance for a loaded machine (the broadcast ping is answered once)
    assert main(["scan", "--port", path, "--baud", "1000000", "--latency-ms", "50"]) == 0
    assert "6 servo(s) on" in capsys.readouterr().out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="termios2 is Linux only")
def test_host_baud_reads_non_standard_rates() -> None:
    import serial

    from sim import PtyServer, SimulatedChain
    from trajectory.config import load_config

    server = PtyServer(SimulatedChain.from_config(load_config(CONFIG)))
    try:
        with serial.Serial(server.path, 12_345) as client:
            assert server._host_baud() == 12_345
            client.baudrate = 57_600
            assert server._host_baud() == 57_600
    finally:
        server.close()


def test_a_client_that_does_not_read_cannot_crash_the_server() -> None:
    # The pty's buffer is a few kB: a client that sends instructions but leaves the
    # replies unread used to kill 'hermite sim serve' with EAGAIN on the next write. Now
    # the server keeps what the pty cannot take yet, up to a bound (beyond it new bytes are
    # dropped, as an adapter's full receive FIFO drops them), and delivers it in order.
    import contextlib
    import select

    from sim import PtyServer, SimulatedChain
    from sim.pty import OUTPUT_LIMIT
    from trajectory.config import load_config

    server = PtyServer(SimulatedChain.from_config(load_config(CONFIG)))
    try:
        sent = bytes(range(256)) * (4 * OUTPUT_LIMIT // 256)
        # What each write keeps is the prefix its drop count leaves. The kernel moves bytes
        # from the master to the slave asynchronously, so room may appear between two writes
        # (more so on a loaded machine): a later write may be kept after an earlier one was
        # dropped. The client must get exactly the kept prefixes, in order.
        kept = bytearray()
        for k in range(0, len(sent), 1000):
            chunk = sent[k : k + 1000]
            before = server.stats.bytes_dropped
            server._write(chunk)  # nobody reads the slave meanwhile
            dropped = server.stats.bytes_dropped - before
            assert 0 <= dropped <= len(chunk)
            kept += chunk[: len(chunk) - dropped]
        assert 0 < len(server._pending) <= OUTPUT_LIMIT
        assert server.stats.bytes_dropped > 0
        assert len(kept) == len(sent) - server.stats.bytes_dropped
        os.set_blocking(server._slave, False)
        got = bytearray()
        expected = len(kept)
        # the client reads what is there, the server writes the rest as room appears (the
        # pty hands bytes to the slave asynchronously: wait for them, bounded, with select)
        while len(got) < expected and select.select([server._slave], [], [], 10.0)[0]:
            with contextlib.suppress(BlockingIOError):
                got += os.read(server._slave, 65536)
            server._write(b"")
        assert not server._pending
        assert len(got) == expected
        assert bytes(got) == bytes(kept)  # in order; what was dropped was each write's newest
        assert bytes(got[:OUTPUT_LIMIT]) == sent[:OUTPUT_LIMIT]  # nothing lost while room
    finally:
        server.close()


def test_handover_percentiles_of_the_server_latency() -> None:
    from sim.pty import PtyStats

    stats = PtyStats()
    assert stats.handover_percentile(99) == 0.0
    stats.handover_late.extend([0.004, 0.001, 0.002, 0.003, 0.0])
    assert (stats.handover_percentile(0), stats.handover_percentile(50)) == (0.0, 0.002)
    assert stats.handover_percentile(100) == 0.004


def test_serve_all_answers_every_pty_from_one_thread() -> None:
    # Two chains, two ptys, one serving thread with one wait: a ping on each pty gets the
    # status of that pty's own servo (not the other's); stopping one server ends the loop
    # and closes both. Each read waits up to 10 s, so a stalled server delays, not fails.
    import select
    import threading

    from drivers.clock import MonotonicClock
    from drivers.dynamixel import protocol as p
    from sim import SimServo, SimulatedChain
    from sim.pty import PtyServer, serve_all

    # the raw descriptors below set no baud rate: the chains keep their 1 Mbps
    chains = [SimulatedChain([SimServo(sid)], clock=MonotonicClock()) for sid in (3, 7)]
    servers = [PtyServer(chain, follow_baud=False) for chain in chains]
    results: list[object] = []
    thread = threading.Thread(target=lambda: results.append(serve_all(servers)), daemon=True)
    thread.start()
    fds = [os.open(srv.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK) for srv in servers]
    try:
        for fd in fds:  # both pings on the wire before either reply is read
            os.write(fd, p.build_instruction(p.BROADCAST_ID, p.Instruction.PING))
        for fd, sid in zip(fds, (3, 7), strict=True):
            want = p.build_status(sid, 0, bytes((0xFC, 0x03, 0x2E)))  # XM430-W350, fw 46
            got = b""
            while len(got) < len(want) and select.select([fd], [], [], 10.0)[0]:
                got += os.read(fd, 64)
            assert got == want
    finally:
        for fd in fds:
            os.close(fd)
        servers[0].stop()
        thread.join(10.0)
    assert not thread.is_alive()
    assert all(srv.closed for srv in servers)
    (stats,) = results
    assert [s.writes for s in stats] == [1, 1]  # type: ignore[attr-defined]
