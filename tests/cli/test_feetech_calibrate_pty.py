"""`hermite calibrate` against `hermite sim serve --hand ...` on a real pty, in real time.

The server's scripted hand moves every SO-101 joint through a range (wrist_roll's across the
encoder's 0/4095 wrap) and back; `hermite calibrate` follows it for a few seconds and writes a
new config. Oracles: the hand's ranges (steps) and the homing offsets read back with the
official SDK; then the new config connects and reads each joint inside its new limits.

On a loaded machine (the server and the command share it with other work) the command gets
a user's allowances: a 50 ms latency allowance, and a 15 s sweep that sees each joint's
turning points twice (a stall that skips the reads at one of them does not shrink the range);
the SDK reads are tried up to five times, and the test process's heap is frozen out of the
garbage collector while the command runs in it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import scservo_sdk as sdk

from drivers.errors import BusTimeout
from drivers.feetech.bus import FeetechBus
from hermite import main
from sim import ServeProcess, spawn_server
from tests._helpers import drain, frozen_heap, retried, stop_served
from trajectory.config import load_config

ROOT = Path(__file__).resolve().parents[2]
CONFIG_PATH = ROOT / "configs" / "so101.toml"
STEP = 2 * math.pi / 4096
RANGES = [(900, 3100), (1200, 2900), (1100, 2700), (1300, 2800), (3300, 4996), (1900, 3300)]

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(150)]


@pytest.fixture
def server() -> Iterator[ServeProcess]:
    # there and back every 7 s for 63 s: a 15 s sweep sees each turning point twice whenever
    # it starts (a loaded machine may take seconds to start the command)
    spec = ",".join(
        f"{i + 1}:{lo}-{hi}@{7 * k}-{7 * (k + 1)}"
        for i, (lo, hi) in enumerate(RANGES)
        for k in range(9)
    )
    served = spawn_server(CONFIG_PATH, "--hand", spec, timeout=20.0)
    try:
        yield served
    finally:
        stop_served(served.process)


def test_calibrate_follows_the_hand_and_writes_a_config_that_connects(
    server: ServeProcess, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "so101_calibrated.toml"
    args = ["calibrate", "-c", str(CONFIG_PATH), "--port", server.path, "-o", str(out)]
    with frozen_heap():
        code = main([*args, "--duration", "15", "--latency-ms", "50"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert f"wrote {out}" in printed.out
    new = load_config(out)
    old = load_config(CONFIG_PATH)
    for j, k, (lo, hi) in zip(new.joints, old.joints, RANGES, strict=True):
        assert j.max - j.min == pytest.approx((hi - lo) * STEP, abs=0.02)
        assert (j.name, j.id, j.max_velocity, j.torque_limit) == (
            k.name,
            k.id,
            k.max_velocity,
            k.torque_limit,
        )
    port = sdk.PortHandler(server.path)
    assert port.openPort()
    ph = sdk.PacketHandler(0)
    again = {"between": lambda: drain(port)}  # drop a late reply before the next try
    try:
        reads = [
            retried(lambda i=i: ph.read2ByteTxRx(port, i, 31), lambda r: r[1] == 0, **again)
            for i in range(1, 7)
        ]
        assert [r[1] for r in reads] == [sdk.COMM_SUCCESS] * 6
        homing = [sdk.SCS_TOHOST(r[0], 11) for r in reads]
    finally:
        port.closePort()
    for h, (lo, hi) in zip(homing, RANGES, strict=True):
        present_mid = ((lo + hi) / 2 - h) % 4096
        assert abs(present_mid - 2048) <= 8  # the middle of each range reads 0 rad
    with FeetechBus(new, port=server.path, latency_ms=50.0) as bus:
        for attempt in range(5):  # the hand keeps the joints inside their swept ranges
            try:
                state = bus.read_state()
                break
            except BusTimeout:
                assert attempt < 4, "no read-back in five tries"
        lower = np.array([j.min for j in new.joints])
        upper = np.array([j.max for j in new.joints])
        assert np.all(state.position >= lower - 0.02)
        assert np.all(state.position <= upper + 0.02)
