"""End to end, Feetech only: Streamer → FeetechBus → in-process simulated STS3215 chain.

What both families share is ``tests/drivers/test_streamer_families.py`` (its harness, which
decodes every goal from the wire with the codec's own frame decoder, is
``tests.drivers._streaming``). Here: the STS status bits' own names.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from drivers import CycleInfo, StopReason, Streamer
from tests.drivers._streaming import (
    FEETECH,
    assert_controlled_stop,
    assert_log_complete,
    assert_servos_hold_their_last_goal,
    assert_setpoints_within_limits,
    stream,
)


def test_over_current_is_named_with_the_sts_bit_names(tmp_path: Path) -> None:
    tripped: list[int] = []

    def trip(streamer: Streamer, port: Any, info: CycleInfo) -> None:
        if info.time >= 1.0 and not tripped:
            servo = port.chain.servos[3]
            servo.memory[65] |= 0x08  # what the firmware latches after over-current time
            tripped.append(servo.uid)

    run = stream(FEETECH, FEETECH.sweep(), tmp_path, on_cycle=trip)
    assert run.result.reason is StopReason.HARDWARE_FAULT, run.result.summary()
    assert "wrist_flex: over-current" in run.result.message
    assert_controlled_stop(run)
    assert_setpoints_within_limits(run)
    assert_log_complete(run, StopReason.HARDWARE_FAULT)
    # the bit was set in memory, not by the servo's own protection: the torque cut is the
    # driver's, on that servo only
    assert_servos_hold_their_last_goal(run, torque_off=tuple(tripped))
