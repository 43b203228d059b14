"""Hardware I/O: Dynamixel control tables, the bus driver and the streamer.

Public API (D extends this with the bus, the streamer and the errors).
"""

from __future__ import annotations

from drivers.control_table import MODELS, ControlItem, ServoModel, model_by_number

__all__ = [
    "MODELS",
    "ControlItem",
    "ServoModel",
    "model_by_number",
]
