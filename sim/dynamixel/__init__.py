"""The simulated Dynamixel X series (Protocol 2.0): the device model of one servo family.

- ``servo``: :class:`SimServo`, one servo's control-table memory and instruction semantics;
  ``registers`` its access rules, ``motion`` its control loop, present values and
  hardware errors.
- ``instructions``: :class:`DynamixelFamily`, the :class:`~sim.chain.DeviceFamily` the
  chain talks to: parsing with :mod:`drivers.dynamixel.protocol`, executing each
  instruction, answering through the chain.
"""

from __future__ import annotations

from sim.dynamixel.instructions import DynamixelFamily
from sim.dynamixel.servo import SimServo

#: The device model :func:`sim.chain.family_for` builds for ``[bus] family = "dynamixel"``.
DEVICE_FAMILY = DynamixelFamily

__all__ = [
    "DEVICE_FAMILY",
    "DynamixelFamily",
    "SimServo",
]
