"""The Feetech cycle's packets refuse what their bytes cannot say (review findings)."""

from __future__ import annotations

import pytest

from drivers.feetech import protocol as p
from drivers.feetech.control_table import MODELS
from drivers.feetech.cycle import GoalWrite

GOAL = MODELS["STS3215"]["goal_position"]


@pytest.mark.parametrize("tick", [-40000, -32768, 32768, 40000])
def test_a_goal_beyond_the_sign_magnitude_range_is_refused(tick: int) -> None:
    write = GoalWrite(GOAL, GOAL.address, {1: bytes(2), 2: bytes(2)})
    with pytest.raises(ValueError, match="does not fit the sign-magnitude register"):
        write.packet([0, tick])


def test_the_largest_goals_still_go_out_as_the_codec_encodes_them() -> None:
    write = GoalWrite(GOAL, GOAL.address, {1: bytes(2), 2: bytes(2)})
    expected = {1: GOAL.encode(-32767), 2: GOAL.encode(32767)}
    assert write.packet([-32767, 32767]) == p.sync_write(GOAL.address, 2, expected)


def test_an_over_long_field_is_refused_before_it_overwrites_the_next_servo() -> None:
    template = p.SyncWriteTemplate(42, 2, {1: b"\x00\x08", 2: b"\xff\x07"}, 0)
    with pytest.raises(ValueError, match="3 bytes does not fit 2 bytes"):
        template.packet([b"\x00\x08\x05", b"\xff\x07"])
    # the refused call changed nothing: the value path still gives the codec's bytes
    assert template.fill_values([0x0800, 0x07FF]) == p.sync_write(
        42, 2, {1: b"\x00\x08", 2: b"\xff\x07"}
    )
