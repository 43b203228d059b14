"""Fixtures the simulator's conformance tests share: the SDK's Protocol 2.0 packet handler
and an opened in-process port to the test module's own ``chain`` fixture."""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

from sim import InProcessPort, SimulatedChain


@pytest.fixture
def port(chain: SimulatedChain) -> InProcessPort:
    """An opened :class:`~sim.InProcessPort` to the module's ``chain``."""
    p = InProcessPort(chain)
    assert p.openPort()
    return p


@pytest.fixture
def ph() -> sdk.Protocol2PacketHandler:
    """The unmodified dynamixel-sdk's Protocol 2.0 packet handler."""
    return sdk.PacketHandler(2.0)
