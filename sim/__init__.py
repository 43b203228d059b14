"""The device side: a byte-exact simulated chain of Dynamixel X-series servos.

The real ``dynamixel_sdk`` talks to it unmodified, through :class:`InProcessPort` (virtual
time, deterministic) or a pseudo-terminal (:func:`serve_pty`, real time).

Modules, one concept each: ``clock`` (:class:`VirtualClock`), ``protocol`` (CRC, byte
stuffing, the servo's receive state machine, status packets), ``dynamics`` (profile
generator and closed-loop motor), ``servo`` (:class:`SimServo`: control-table memory,
access rules, instruction semantics, watchdog, hardware errors), ``faults``
(:class:`Faults`), ``chain`` (:class:`SimulatedChain`: the bus, wire time, return delays,
replies on the clock), ``inprocess`` and ``pty`` (transports), ``errors``
(:class:`SimError` and its subclasses); ``arm`` (:class:`SimulatedArm`, :func:`replay`)
and ``pytest_plugin`` compose the simulator with the real driver for users' tests.

The names below load their modules on first use, so that ``import sim`` (which the
``pytest11`` entry point of :mod:`sim.pytest_plugin` does in every pytest run of the
environment) costs nothing: numpy, dynamixel-sdk and the drivers load with the first
simulator class a program touches.

Examples
--------
>>> import dynamixel_sdk as sdk
>>> from sim import InProcessPort, SimServo, SimulatedChain
>>> chain = SimulatedChain([SimServo(i) for i in (1, 2, 3)])
>>> port = InProcessPort(chain)
>>> port.openPort()
True
>>> sorted(sdk.PacketHandler(2.0).broadcastPing(port)[0])
[1, 2, 3]
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sim.arm import (
        SimulatedArm,
        assert_completed,
        assert_stop_reason,
        assert_tracking,
        replay,
    )
    from sim.chain import ChainStats, SimulatedChain
    from sim.clock import VirtualClock
    from sim.dynamics import MotorParams
    from sim.errors import SimError
    from sim.faults import Faults
    from sim.inprocess import InProcessPort
    from sim.pty import PtyServer, ServeProcess, serve_pty, spawn_server
    from sim.servo import SimServo

__all__ = [
    "ChainStats",
    "Faults",
    "InProcessPort",
    "MotorParams",
    "PtyServer",
    "ServeProcess",
    "SimError",
    "SimServo",
    "SimulatedArm",
    "SimulatedChain",
    "VirtualClock",
    "assert_completed",
    "assert_stop_reason",
    "assert_tracking",
    "replay",
    "serve_pty",
    "spawn_server",
]

#: Module of each public name (loaded by :func:`__getattr__` on first access).
_MODULES = {
    "ChainStats": "sim.chain",
    "Faults": "sim.faults",
    "InProcessPort": "sim.inprocess",
    "MotorParams": "sim.dynamics",
    "PtyServer": "sim.pty",
    "ServeProcess": "sim.pty",
    "SimError": "sim.errors",
    "SimServo": "sim.servo",
    "SimulatedArm": "sim.arm",
    "SimulatedChain": "sim.chain",
    "VirtualClock": "sim.clock",
    "assert_completed": "sim.arm",
    "assert_stop_reason": "sim.arm",
    "assert_tracking": "sim.arm",
    "replay": "sim.arm",
    "serve_pty": "sim.pty",
    "spawn_server": "sim.pty",
}


def __getattr__(name: str) -> Any:
    """Import the module of public ``name`` on first use (PEP 562)."""
    module = _MODULES.get(name)
    if module is None:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
