"""The simulated Feetech STS servos: the device model of one servo family.

- ``servo``: :class:`StsServo`, one servo's memory, EEPROM lock, motion and protections.
- ``instructions``: :class:`FeetechFamily`, the :class:`~sim.chain.DeviceFamily` the chain
  talks to (parsing with :mod:`drivers.feetech.protocol`); :class:`StsDevices`, the same
  semantics without a chain; :func:`sts_chain`, a simulated chain of STS servos.
"""

from __future__ import annotations

from sim.feetech.instructions import FeetechFamily, StsDevices, sts_chain
from sim.feetech.servo import StsServo, sts_motor_params

#: The device model :func:`sim.chain.family_for` builds for ``[bus] family = "feetech"``.
DEVICE_FAMILY = FeetechFamily

__all__ = [
    "DEVICE_FAMILY",
    "FeetechFamily",
    "StsDevices",
    "StsServo",
    "sts_chain",
    "sts_motor_params",
]
