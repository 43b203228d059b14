"""The simulated chains reproduce a recorded run byte for byte and state for state.

Oracle: ``data/sim_trace_golden.json``, the trace of fixed, seeded instruction sequences as
the simulator produced them before its hot paths were compiled (main at d4a82c6): every
status byte with the time it reached the host, and after each phase every servo's memory
and motor state (``repr`` of the floats, so equal means bit-identical). The sequences mix
the streaming cycle (SYNC WRITE of the goal block + SYNC READ of position and speed) with
random WRITE / READ / REG WRITE / ACTION / RESET / PING on random addresses, torque on and
off, and faults (drops, corruption, overload, stall), for both families.

Regenerate (only when a behaviour change is intended, and say so in the commit)::

    python tests/sim/test_sim_trace_golden.py > tests/sim/data/sim_trace_golden.json
"""

from __future__ import annotations

import json
import random
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from drivers.dynamixel import protocol as dxl
from drivers.feetech import protocol as sts
from sim.chain import SimulatedChain
from sim.clock import VirtualClock
from sim.dynamixel import SimServo
from sim.feetech import StsServo, sts_chain

GOLDEN = Path(__file__).with_name("data") / "sim_trace_golden.json"
SCENARIOS = {
    "feetech": ("", 0),
    "feetech-faults": ("drop=0.05,corrupt=0.01:2,overload=3@0.3,stall=4@0.2-0.5", 1),
    "dynamixel": ("", 2),
    "dynamixel-faults": ("drop=0.05,corrupt=0.01:2,overload=3@0.3,stall=4@0.2-0.5", 3),
}
STEPS = 400
IDS = (1, 2, 3, 4, 5, 6)


def _motor(servo: Any) -> list[str]:
    m = servo.motor
    fields = (m.position, m.velocity, m.torque, m.current, m.temperature, m.duty)
    return [repr(float(x)) for x in fields]


def _snapshot(chain: SimulatedChain) -> list[Any]:
    return [[s.id, bytes(s.memory).hex(), _motor(s)] for s in chain.servos]


def _run(chain: SimulatedChain, packets: Callable[[random.Random], bytes], seed: int) -> Any:
    """Send ``STEPS`` packets at seeded random times; record what came back and the states."""
    rng = random.Random(seed)
    clock = chain.clock
    assert isinstance(clock, VirtualClock)
    out: list[Any] = []
    t = clock.now()
    for step in range(STEPS):
        t += rng.choice((0.4e-3, 1.3e-3, 2.5e-3, 5e-3, 20e-3))
        end = chain.transmit(packets(rng), t)
        due = chain.arrival_time(chain.pending) if chain.pending else None
        t = max(end, due or end)
        clock.sleep_until(t)
        got = chain.receive(chain.pending, t)
        out.append([step, repr(t), got.hex()])
        if step % 50 == 49:
            chain.advance(t)
            out.append(["state", _snapshot(chain)])
    return out


def _sts_packets(rng: random.Random) -> bytes:
    r = rng.random()
    if r < 0.35:
        blocks = {
            i: bytes([rng.randrange(0, 256)])
            + rng.randrange(0, 4096).to_bytes(2, "little")
            + bytes(2)
            + rng.choice((0, 40, 200, 0x8028)).to_bytes(2, "little")
            for i in IDS
        }
        return sts.sync_write(41, 7, blocks)
    if r < 0.6:
        return sts.sync_read(56, rng.choice((2, 4, 6)), list(IDS))
    if r < 0.64:
        return sts.write(rng.choice((*IDS, sts.BROADCAST_ID)), 40, bytes([rng.randrange(2)]))
    if r < 0.8:
        address = rng.randrange(7, 72)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
        return sts.write(rng.choice(IDS), address, data)
    if r < 0.9:
        return sts.read(rng.choice(IDS), rng.randrange(0, 72), rng.randrange(1, 12))
    if r < 0.94:
        data = bytes([rng.randrange(256), rng.randrange(16)])
        return sts.reg_write(rng.choice(IDS), 42, data)
    if r < 0.97:
        return sts.action()
    code = rng.choice((sts.Instruction.PING, sts.Instruction.RESET))
    return sts.build_instruction(rng.choice(IDS), code)


def _dxl_packets(rng: random.Random) -> bytes:
    r = rng.random()
    if r < 0.35:
        goals = {i: rng.randrange(0, 4096).to_bytes(4, "little") for i in IDS}
        params = bytes([116, 0, 4, 0]) + b"".join(bytes([i]) + d for i, d in goals.items())
        return dxl.build_instruction(dxl.BROADCAST_ID, 0x83, params)
    if r < 0.6:
        return dxl.build_instruction(dxl.BROADCAST_ID, 0x82, bytes([128, 0, 8, 0, *IDS]))
    if r < 0.66:
        on = bytes([64, 0, rng.randrange(2)])
        return dxl.build_instruction(rng.choice((*IDS, dxl.BROADCAST_ID)), 0x03, on)
    if r < 0.8:
        address = rng.choice((100, 102, 104, 108, 112, 116, 11, 20, 31, 36, 38))
        data = bytes(rng.randrange(256) for _ in range(rng.choice((1, 2, 4))))
        return dxl.build_instruction(rng.choice(IDS), 0x03, bytes([address, 0]) + data)
    if r < 0.95:
        params = bytes([rng.randrange(0, 150), 0, rng.randrange(1, 16), 0])
        return dxl.build_instruction(rng.choice(IDS), 0x02, params)
    return dxl.build_instruction(rng.choice(IDS), 0x01)


def trace(name: str) -> Any:
    """The recorded run of scenario ``name``."""
    faults, seed = SCENARIOS[name]
    clock = VirtualClock()
    if name.startswith("feetech"):
        servos: list[Any] = [StsServo(i, initial_position=1024.0 + 300 * i) for i in IDS]
        chain = sts_chain(servos, clock=clock, faults=faults, seed=seed)
        chain.transmit(sts.write(sts.BROADCAST_ID, 40, b"\x01"), 0.0)
        return _run(chain, _sts_packets, seed)
    dservos = [SimServo(i, initial_position=1024.0 + 300 * i) for i in IDS]
    chain = SimulatedChain(dservos, clock=clock, faults=faults, seed=seed)
    chain.transmit(dxl.build_instruction(dxl.BROADCAST_ID, 0x03, bytes([64, 0, 1])), 0.0)
    return _run(chain, _dxl_packets, seed)


@pytest.fixture(scope="module")
def golden() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(GOLDEN.read_text())
    return data


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_chain_replays_the_recorded_trace_exactly(name: str, golden: dict[str, Any]) -> None:
    got = json.loads(json.dumps(trace(name)))  # tuples -> lists, as in the file
    want = golden[name]
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g == w, f"{name}: first difference at step {w[0]}"


def test_the_recorded_trace_exercises_replies_and_motion(golden: dict[str, Any]) -> None:
    for name in SCENARIOS:
        replies = [row[2] for row in golden[name] if row[0] != "state"]
        assert sum(1 for r in replies if r) > STEPS // 3, name
        states = [row[1] for row in golden[name] if row[0] == "state"]
        positions = {tuple(s[2][0] for s in state) for state in states}
        assert len(positions) == len(states), f"{name}: the servos never moved"


if __name__ == "__main__":
    json.dump({name: trace(name) for name in SCENARIOS}, sys.stdout, indent=0)
    sys.stdout.write("\n")
