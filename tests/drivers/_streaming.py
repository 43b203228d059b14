"""End-to-end streaming harness for both servo families (``from tests.drivers._streaming``).

Streamer → the family's bus (the real dynamixel-sdk, or our Feetech driver over pyserial's
interface) → an in-process simulated chain, on the chain's virtual clock (no sleeps). A run
records what actually crossed the wire (every goal decoded from the instruction bytes, one
entry per sync write), what the streamer commanded (its trace), the CSV log, and every
servo's torque, goal and watchdog registers read from the simulated memory just before and
just after the bus closed. The assertions use those records, not the driver's own view.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drivers import CycleInfo, DynamixelBus, StopReason, Streamer, StreamResult
from drivers.feetech import protocol as fp
from drivers.feetech.bus import FeetechBus
from drivers.feetech.control_table import MODELS
from sim import Faults, InProcessPort, SimulatedChain
from trajectory import CubicHermite, JointLimits, plan
from trajectory.config import RobotConfig, load_config
from trajectory.waypoints import read_waypoints

ROOT = Path(__file__).resolve().parents[2]
RATE = 100.0
PERIOD = 1.0 / RATE
_STS_GOAL = MODELS["STS3215"]["goal_position"]


class Wire:
    """Every goal position written to the servos, decoded from the bytes on the wire."""

    def __init__(self) -> None:
        self.goals: list[tuple[int, int]] = []  # (id, ticks), every write
        self.packets: list[dict[int, int]] = []  # id -> ticks, one per sync write

    def _record(self, goals: dict[int, int]) -> None:
        if goals:
            self.packets.append(goals)
            self.goals += list(goals.items())


class DynamixelWire(Wire):
    """Goals from Protocol 2.0 instruction bytes (sync write, or a write at address 116)."""

    def __init__(self, port: Any) -> None:
        super().__init__()
        original = port.writePort

        def spy(packet: Any) -> int:
            self._decode(bytes(packet))
            return int(original(packet))

        port.writePort = spy

    def _decode(self, pkt: bytes) -> None:
        inst, params = pkt[7], pkt[8:-2]
        addr = int.from_bytes(params[0:2], "little")
        if inst == 0x83:  # sync write
            n = int.from_bytes(params[2:4], "little")
            body = params[4:]
            goals = {}
            for k in range(0, len(body), n + 1):
                sid, data = body[k], body[k + 1 : k + 1 + n]
                goal_off = 116 - addr
                if 0 <= goal_off <= n - 4:
                    goals[sid] = int.from_bytes(
                        data[goal_off : goal_off + 4], "little", signed=True
                    )
            self._record(goals)
        elif inst == 0x03 and addr == 116:
            self.goals.append((pkt[4], int.from_bytes(params[2:6], "little", signed=True)))


class FeetechWire(Wire):
    """Goals written to STS servos (the codec's frame decoder, sign-magnitude)."""

    def __init__(self, port: Any) -> None:
        super().__init__()
        self._decoder = fp.FrameDecoder(status=False)
        original = port.writePort

        def spy(packet: Any) -> int:
            for frame in self._decoder.feed(bytes(packet)):
                if isinstance(frame, fp.Frame):
                    self._frame(frame)
            return int(original(packet))

        port.writePort = spy

    def _frame(self, f: fp.Frame) -> None:
        if f.instruction == fp.Instruction.SYNC_WRITE:
            address, n, body = f.params[0], f.params[1], f.params[2:]
            off = _STS_GOAL.address - address
            goals = {}
            for k in range(0, len(body), n + 1):
                if 0 <= off <= n - 2:
                    goals[body[k]] = _STS_GOAL.decode(body[k + 1 + off : k + 3 + off])
            self._record(goals)
        elif f.instruction == fp.Instruction.WRITE and f.params[0] <= _STS_GOAL.address:
            off = _STS_GOAL.address - f.params[0]
            data = f.params[1:]
            if len(data) >= off + 2:
                self.goals.append((f.id, _STS_GOAL.decode(data[off : off + 2])))


@dataclass(frozen=True)
class Family:
    """What differs between the families in these tests (the rest is the same test)."""

    name: str
    config: RobotConfig
    moves: str
    sweep_to: tuple[float, ...]
    bus: type[Any]
    wire: type[DynamixelWire] | type[FeetechWire]
    #: register that makes the servo switch its own torque off on a hardware error
    protection: str
    #: the Bus Watchdog register (None: the family has none)
    watchdog: str | None
    path_tolerance: float
    #: joint labels the messages use: the silent ID 3, the overloaded ID 2
    silent_label: str
    overload_joint: str

    @property
    def limits(self) -> JointLimits:
        return self.config.limits

    def pick_and_place(self) -> CubicHermite:
        wp = read_waypoints(ROOT / "configs" / "moves" / self.moves)
        return plan(wp.positions, self.limits, joint_names=self.config.joint_names)

    def sweep(self) -> CubicHermite:
        """A 2.5 s move of every joint, fast enough that a stop has something to brake."""
        a = np.zeros(len(self.sweep_to))
        return plan(
            np.vstack([a, self.sweep_to, a]), self.limits, joint_names=self.config.joint_names
        )


DYNAMIXEL = Family(
    name="dynamixel",
    config=load_config(ROOT / "configs" / "arm6.toml"),
    moves="pick_and_place.csv",
    sweep_to=(1.5, 1.0, -1.2, 1.2, 1.8, 0.9),
    bus=DynamixelBus,
    wire=DynamixelWire,
    protection="shutdown",
    watchdog="bus_watchdog",
    path_tolerance=0.15,
    silent_label="ID 3 (elbow)",
    overload_joint="shoulder",
)
FEETECH = Family(
    name="feetech",
    config=load_config(ROOT / "configs" / "so101.toml"),
    moves="so101.csv",
    sweep_to=(1.2, 1.0, -1.0, 1.0, 1.5, 1.2),
    bus=FeetechBus,
    wire=FeetechWire,
    protection="unload_condition",
    watchdog=None,
    path_tolerance=0.25,
    silent_label="ID 3 (elbow_flex)",
    overload_joint="shoulder_lift",
)
FAMILIES = (DYNAMIXEL, FEETECH)


@dataclass
class Run:
    family: Family
    result: StreamResult
    chain: SimulatedChain
    bus: Any
    wire: Wire
    rows: list[dict[str, str]]
    #: per servo ID: {"torque_enable", "goal_position"[, watchdog]} before / after close
    before_close: dict[int, dict[str, int]] = field(default_factory=dict)
    after_close: dict[int, dict[str, int]] = field(default_factory=dict)

    def commands(self) -> NDArray[np.float64]:
        """The goal the streamer sent each cycle ``(cycles, J)``, from its trace."""
        assert self.result.trace is not None
        return np.asarray(self.result.trace.command, dtype=float)

    def clocks(self) -> NDArray[np.float64]:
        return np.array([float(r["clock"]) for r in self.rows])

    def flags(self, k: int) -> list[str]:
        return self.rows[k]["flags"].split(";") if self.rows[k]["flags"] else []


def registers(family: Family, chain: SimulatedChain) -> dict[int, dict[str, int]]:
    """Torque, goal (and watchdog) of every simulated servo, from its memory."""
    chain.advance()
    names = ["torque_enable", "goal_position"] + ([family.watchdog] if family.watchdog else [])
    return {s.uid: {n: int(s.get(n)) for n in names} for s in chain.servos}


def stream(
    family: Family,
    traj: CubicHermite,
    tmp_path: Path,
    *,
    faults: str = "",
    seed: int = 0,
    clock_wrap: Callable[[Any], Any] | None = None,
    on_cycle: Callable[[Streamer, Any, CycleInfo], None] | None = None,
    bus_kw: dict[str, Any] | None = None,
    protections: bool = True,
    **kw: Any,
) -> Run:
    """Play ``traj`` on a simulated chain of ``family``; ``protections=False`` clears every
    servo's own hardware-error shutdown (so what happens on a fault is the driver's doing)."""
    chain = SimulatedChain.from_config(
        family.config,
        faults=Faults.parse(faults) if faults else None,
        seed=seed,
        initial_positions=traj.position(traj.start_time).tolist(),
    )
    port = InProcessPort(chain)
    wire = family.wire(port)
    log = tmp_path / "run.csv"
    clock = clock_wrap(chain.clock) if clock_wrap else chain.clock
    with family.bus(family.config, port=port, clock=chain.clock, **(bus_kw or {})) as bus:
        if not protections:
            for servo in chain.servos:
                servo.set(family.protection, 0)
        streamer = Streamer(bus, clock, rate=RATE, log=log, record=True, **kw)
        cb = (lambda info: on_cycle(streamer, port, info)) if on_cycle else None
        result = streamer.run(traj, on_cycle=cb)
        before = registers(family, chain)
    after = registers(family, chain)
    with log.open(newline="") as f:
        rows = list(csv.DictReader(f))
    return Run(family, result, chain, bus, wire, rows, before, after)


# ------------------------------------------------------------------------- assertions
def assert_setpoints_within_limits(run: Run) -> None:
    """Every goal on the wire within the tick limits, and every sync write's step from the
    one before within the velocity limit (plus a tick of rounding); the streamer's commands
    within the position limits and the per-cycle step."""
    limits = run.family.limits
    ids = run.family.config.ids
    lo, hi = run.bus.tick_limits
    index = {sid: k for k, sid in enumerate(ids)}
    assert run.wire.goals, "no goal reached the wire"
    for sid, ticks in run.wire.goals:
        k = index[sid]
        assert lo[k] <= ticks <= hi[k], (sid, ticks)
    per_rad = 4096 / (2 * math.pi)
    step_ticks = limits.velocity * PERIOD * per_rad + 1.0
    for prev, pkt in zip(run.wire.packets, run.wire.packets[1:], strict=False):
        for sid, ticks in pkt.items():
            if sid in prev:
                assert abs(ticks - prev[sid]) <= step_ticks[index[sid]], (sid, prev[sid], ticks)
    q = run.commands()
    assert np.all(q >= limits.lower - 1e-12)
    assert np.all(q <= limits.upper + 1e-12)
    assert np.all(np.abs(np.diff(q, axis=0)) <= limits.velocity * PERIOD + 1e-9)


def assert_log_complete(run: Run, reason: StopReason) -> None:
    assert len(run.rows) == run.result.cycles
    assert [int(r["cycle"]) for r in run.rows] == list(range(run.result.cycles))
    assert [r["stop"] for r in run.rows[:-1]] == [""] * (len(run.rows) - 1)
    assert run.rows[-1]["stop"] == reason.value
    for name in run.family.config.joint_names:
        assert all(r[f"{name}:cmd"] != "" for r in run.rows)


def assert_controlled_stop(run: Run) -> None:
    """The stop brakes, within the acceleration limits, over as many cycles as braking from
    the commanded velocity at its start needs (an independent count), then holds.

    From the first 'stopping' row on, every row is stopping; the commanded velocity never
    grows in magnitude nor reverses; the second differences of the commands are within
    the acceleration limits from two cycles before the stop to the end.
    """
    limits = run.family.limits
    k0 = next(k for k in range(len(run.rows)) if "stopping" in run.flags(k))
    assert all("stopping" in run.flags(k) for k in range(k0, len(run.rows)))
    q = run.commands()
    assert k0 >= 3, "the stop began before the motion did"
    v_in = (q[k0 - 1] - q[k0 - 2]) / PERIOD
    assert float(np.max(np.abs(v_in) / limits.velocity)) > 0.05, "nothing to brake"
    t_brake = float(np.max(np.abs(v_in) / limits.acceleration))
    n_stop = len(run.rows) - k0
    assert n_stop >= max(3, math.floor(t_brake / PERIOD)), (n_stop, t_brake)
    acc = np.abs(np.diff(q[k0 - 2 :], n=2, axis=0)) / PERIOD**2
    assert np.all(acc <= limits.acceleration * (1 + 1e-6)), acc.max(axis=0)
    v = np.diff(q[k0 - 2 :], axis=0) / PERIOD
    tol = limits.acceleration * PERIOD * 1e-6 + 1e-9
    assert np.all(np.abs(v[1:]) <= np.abs(v[:-1]) + tol), "the stop sped a joint up"
    assert np.all(v[1:] * v[:-1] >= -tol * np.abs(v[:-1])), "the stop reversed a joint"
    assert np.allclose(q[-1], q[-2], atol=1e-12)


def assert_servos_hold_their_last_goal(run: Run, torque_off: tuple[int, ...] = ()) -> None:
    """From the simulated memory: before close, every servo's goal is the last one on the
    wire and its torque is on, except ``torque_off`` (IDs); after close (torque_off), every
    torque is off, the goal untouched and the watchdog back at 0."""
    last: dict[int, int] = {}
    for sid, ticks in run.wire.goals:
        last[sid] = ticks
    for sid, regs in run.before_close.items():
        assert regs["goal_position"] == last[sid], (sid, regs, last[sid])
        assert regs["torque_enable"] == (0 if sid in torque_off else 1), (sid, regs)
    for sid, regs in run.after_close.items():
        assert regs["torque_enable"] == 0, (sid, regs)
        assert regs["goal_position"] == run.before_close[sid]["goal_position"], sid
        if run.family.watchdog:
            assert regs[run.family.watchdog] == 0, (sid, regs)
