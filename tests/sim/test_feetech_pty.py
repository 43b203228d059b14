"""`hermite sim serve -c configs/so101.toml` on a real pty: the unmodified scservo_sdk and our
FeetechBus (pyserial, fd waits) talk to the simulated STS3215 chain in real time.

No sleeps: polling goes through SDK calls bounded by their own timeouts, under a wall-clock
deadline. The server shares a loaded machine with the client: a one-shot SDK transaction
that must succeed is tried up to five times (:func:`tests._helpers.retried`), our bus gets
a 50 ms latency allowance, and the test process's heap is frozen out of the garbage
collector while it talks (:func:`tests._helpers.frozen_heap`).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import scservo_sdk as sdk

from drivers.errors import BusTimeout
from drivers.feetech.bus import FeetechBus
from sim import ServeProcess, spawn_server
from tests._helpers import drain, frozen_heap, retried, stop_served
from trajectory.config import load_config

ROOT = Path(__file__).resolve().parents[2]
CONFIG_PATH = ROOT / "configs" / "so101.toml"

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(60)]


@pytest.fixture
def server() -> Iterator[ServeProcess]:
    served = spawn_server(CONFIG_PATH, timeout=20.0)
    try:
        yield served
    finally:
        stop_served(served.process)


def test_the_official_sdk_drives_the_served_chain(server: ServeProcess) -> None:
    assert server.banner.startswith("serving 6 servos on /dev/")
    port = sdk.PortHandler(server.path)
    assert port.openPort()
    ph = sdk.PacketHandler(0)
    try:
        with frozen_heap():
            _drive(port, ph)
    finally:
        port.closePort()


def _drive(port: sdk.PortHandler, ph: sdk.PacketHandler) -> None:
    """Ping, torque on, sync write a goal, poll with sync reads until every servo is there."""
    again = {"between": lambda: drain(port)}  # drop a late reply before the next try
    pings = [
        retried(lambda i=i: _ping(ph, port, i), lambda r: r[1] == 0, **again) for i in range(1, 7)
    ]
    assert [p[:2] for p in pings] == [(777, sdk.COMM_SUCCESS)] * 6
    for i in range(1, 7):
        write = retried(lambda i=i: ph.write1ByteTxRx(port, i, 40, 1), lambda r: r[0] == 0, **again)
        assert write == (sdk.COMM_SUCCESS, 0)
    sw = sdk.GroupSyncWrite(port, ph, 42, 2)
    sr = sdk.GroupSyncRead(port, ph, 56, 4)
    for i in range(1, 7):
        assert sw.addParam(i, [(2048 + 200) & 0xFF, (2048 + 200) >> 8])
        sr.addParam(i)
    assert sw.txPacket() == sdk.COMM_SUCCESS
    deadline = time.monotonic() + 10.0
    while True:
        if sr.txRxPacket() == sdk.COMM_SUCCESS and all(
            abs(sr.getData(i, 56, 2) - 2248) <= 2 for i in range(1, 7)
        ):
            break
        assert time.monotonic() < deadline, "servos did not reach the goal in 10 s"


def _ping(ph: sdk.PacketHandler, port: sdk.PortHandler, sid: int) -> tuple[int, int, int]:
    """``ph.ping``; a reply too short for the model number counts as a timeout. (The stock
    SDK takes a late status packet for the answer to its model-number read, then indexes
    past its empty data: an IndexError inside the SDK.)"""
    try:
        return tuple(ph.ping(port, sid))  # type: ignore[return-value]
    except IndexError:
        return (0, sdk.COMM_RX_CORRUPT, 0)


def test_feetech_bus_streams_over_the_pty(server: ServeProcess) -> None:
    config = load_config(CONFIG_PATH)
    # a pty server shares the CPU with the test and other work: a user's allowance there
    with frozen_heap(), FeetechBus(config, port=server.path, latency_ms=50.0) as bus:
        goal = np.array([0.3, -0.2, 0.2, 0.1, -0.3, 0.5])
        deadline = time.monotonic() + 10.0
        reads = failures = 0
        while True:
            bus.write_positions(goal)
            reads += 1
            try:
                state = bus.read_state()
            except BusTimeout:  # retried, as the streamer does within its cycle
                failures += 1
                continue
            if np.all(np.abs(state.position - goal) < 0.01):
                break
            assert time.monotonic() < deadline, ("not at the goal in 10 s", reads, failures)
        assert state.hardware_error == (0,) * 6
        # most transactions succeed: a timeout needs a stall of 50 ms or more
        assert failures <= reads // 2, (reads, failures)
    server.process.send_signal(signal.SIGINT)
    assert server.process.wait(10) == 0
    assert server.process.stderr is not None
    assert "Traceback" not in server.process.stderr.read()
