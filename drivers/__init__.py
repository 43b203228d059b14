"""Hardware I/O: Dynamixel control tables, the bus driver and the streamer.

Public API:

- :class:`ServoBus` (the protocol the streamer talks to), :class:`JointState`,
  :class:`ServoInfo`.
- :class:`DynamixelBus` (dynamixel-sdk, Protocol 2.0) and :func:`scan_bus`;
  :class:`SerialPortHandler`, the ``PortHandler`` that waits on the fd instead of spinning.
- :class:`Streamer`, :class:`StreamResult`, :class:`StopReason`, :class:`CycleInfo`;
  :func:`tolerances_from_config` (a config's path/goal tolerances as streamer options).
- :class:`UnitConverter`, :class:`JointUnits` (rad ↔ ticks, velocity, current).
- Errors: :class:`DriverError`, :class:`BusError` and its family, :class:`StreamRefused`.
- Clocks: :class:`Clock`, :class:`MonotonicClock`, :class:`PacedClock` (a virtual clock
  paced to wall time).
- Control-table data: :data:`MODELS`, :class:`ControlItem`, :class:`ServoModel`,
  :func:`model_by_number`.
"""

from __future__ import annotations

from drivers.bus import JointState, ServoBus, ServoInfo
from drivers.clock import Clock, MonotonicClock, PacedClock
from drivers.control_table import MODELS, ControlItem, ServoModel, model_by_number
from drivers.dynamixel import DynamixelBus, scan_bus
from drivers.errors import (
    BusError,
    BusTimeout,
    ChainMismatch,
    CorruptPacket,
    DriverError,
    HardwareFault,
    PortError,
    SetpointOutOfRange,
    StartMismatch,
    StatusError,
    StreamRefused,
    UnexpectedStatus,
    WatchdogTripped,
    decode_hardware_error,
)
from drivers.port import SerialPortHandler
from drivers.streamer import (
    CycleInfo,
    StopReason,
    Streamer,
    StreamResult,
    tolerances_from_config,
)
from drivers.units import JointUnits, UnitConverter

__all__ = [
    "MODELS",
    "BusError",
    "BusTimeout",
    "ChainMismatch",
    "Clock",
    "ControlItem",
    "CorruptPacket",
    "CycleInfo",
    "DriverError",
    "DynamixelBus",
    "HardwareFault",
    "JointState",
    "JointUnits",
    "MonotonicClock",
    "PacedClock",
    "PortError",
    "SerialPortHandler",
    "ServoBus",
    "ServoInfo",
    "ServoModel",
    "SetpointOutOfRange",
    "StartMismatch",
    "StatusError",
    "StopReason",
    "StreamRefused",
    "StreamResult",
    "Streamer",
    "UnexpectedStatus",
    "UnitConverter",
    "WatchdogTripped",
    "decode_hardware_error",
    "model_by_number",
    "scan_bus",
    "tolerances_from_config",
]
