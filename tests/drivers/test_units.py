"""Unit conversions and the error tree of drivers (no I/O)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers import MODELS, PacedClock
from drivers.errors import (
    BusError,
    BusTimeout,
    ChainMismatch,
    DriverError,
    HardwareFault,
    PortError,
    StatusError,
    StreamRefused,
    UnexpectedStatus,
    WatchdogTripped,
    decode_hardware_error,
)
from drivers.units import JointUnits, UnitConverter, to_signed, to_unsigned
from tests._helpers import mounted_limits


def test_tick_2048_is_zero_rad_and_4096_ticks_per_turn() -> None:
    u = UnitConverter([JointUnits()])
    assert u.ticks(np.array([0.0])).tolist() == [2048]
    assert u.ticks(np.array([math.pi / 2])).tolist() == [3072]
    assert u.ticks(np.array([-math.pi])).tolist() == [0]


def test_offset_and_direction_follow_the_config_convention() -> None:
    # servo_angle = direction * joint_angle + offset
    u = UnitConverter([JointUnits(direction=-1, offset=0.3)])
    q = np.array([0.5])
    servo_angle = -1 * 0.5 + 0.3
    assert u.ticks_float(q)[0] == pytest.approx(2048 + servo_angle * 4096 / (2 * math.pi))
    assert u.radians(u.ticks_float(q))[0] == pytest.approx(0.5)


@given(
    q=st.floats(-3.0, 3.0),
    offset=st.floats(-0.2, 0.2),
    direction=st.sampled_from([1, -1]),
)
def test_round_trip_within_half_a_tick(q: float, offset: float, direction: int) -> None:
    u = UnitConverter([JointUnits(offset=offset, direction=direction)])
    back = u.radians(u.ticks(np.array([q])))[0]
    assert abs(back - q) <= 0.5 * 2 * math.pi / 4096 + 1e-12


@given(**mounted_limits(lo=(-2.5, 0.0), width=2.5, offset=0.3))
def test_tick_limits_decode_inside_the_joint_limits(
    lo: float, width: float, offset: float, direction: int
) -> None:
    u = UnitConverter([JointUnits(offset=offset, direction=direction)])
    hi = lo + width
    tlo, thi = u.tick_limits(np.array([lo]), np.array([hi]))
    assert tlo[0] <= thi[0]
    ends = u.radians(np.array([[tlo[0]], [thi[0]]]).reshape(2, 1))
    assert np.all(ends >= lo - 1e-9)
    assert np.all(ends <= hi + 1e-9)


def test_velocity_and_current_units_come_from_the_control_table() -> None:
    xm = JointUnits.from_model(MODELS["XM430-W350"], direction=-1)
    xl = JointUnits.from_model(MODELS["XL430-W250"])
    u = UnitConverter([xm, xl])
    v = u.velocity(np.array([100, 100]))
    assert v[0] == pytest.approx(-100 * 0.229 * 2 * math.pi / 60)
    assert v[1] == pytest.approx(100 * 0.229 * 2 * math.pi / 60)
    c = u.current(np.array([100, 100]))
    assert c[0] == pytest.approx(-0.269)
    assert math.isnan(c[1])  # XL430 reports load, not current


def test_signed_helpers() -> None:
    assert to_signed(0xFF, 8) == -1
    assert to_signed(0x7F, 8) == 127
    assert to_unsigned(-1, 32) == 0xFFFFFFFF
    assert to_signed(to_unsigned(-123456, 32), 32) == -123456


def test_joint_units_rejects_bad_direction() -> None:
    with pytest.raises(ValueError, match="direction"):
        JointUnits(direction=0)


# ----------------------------------------------------------------------------- errors
def test_error_tree_and_builtins() -> None:
    for err in (
        PortError("/dev/x", "gone"),
        BusTimeout([1]),
        UnexpectedStatus(1, 2),
        StatusError(3, 7),
        ChainMismatch([1], []),
        HardwareFault([(2, "shoulder", 0x20)]),
        WatchdogTripped([4]),
    ):
        assert isinstance(err, BusError)
        assert isinstance(err, ConnectionError)
        assert isinstance(err, DriverError)
    assert isinstance(BusTimeout([1]), TimeoutError)
    assert isinstance(StreamRefused("x"), ValueError)


def test_messages_name_ids_joints_and_what_to_check() -> None:
    err = ChainMismatch(
        [3, 5], [(2, "XM430-W350", "XL430-W250")], joints={2: "shoulder", 3: "elbow"}
    )
    text = str(err)
    assert "ID 3 (elbow)" in text
    assert "ID 5" in text
    assert "ID 2 (shoulder) is XL430-W250, config says XM430-W350" in text
    assert "hermite scan" in text
    assert err.ids == (3, 5, 2)
    assert "dialout" in str(PortError("/dev/ttyUSB0", "permission denied"))
    hw = HardwareFault([(2, "shoulder", 0x24)])
    assert hw.faults["shoulder"] == ("overheating", "overload")
    assert "ID 2 (shoulder)" in str(hw)
    assert "reboot" in str(hw)
    assert "access error" in str(StatusError(4, 7, joint="wrist"))


def test_decode_hardware_error_names() -> None:
    assert decode_hardware_error(0) == ()
    assert decode_hardware_error(0x01) == ("input voltage",)
    assert decode_hardware_error(0x10 | 0x08) == ("motor encoder", "electrical shock")


# ----------------------------------------------------------------------------- clocks
class _Manual:
    def __init__(self, t: float) -> None:
        self.t = t
        self.waits: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep_until(self, deadline: float) -> None:
        self.waits.append(deadline)
        self.t = max(self.t, deadline)


def test_paced_clock_follows_the_inner_clock_at_wall_pace() -> None:
    inner, wall = _Manual(5.0), _Manual(100.0)
    paced = PacedClock(inner, wall=wall)
    paced.sleep_until(5.25)
    assert wall.waits == [100.25]  # waited on the wall clock for the same 0.25 s
    assert paced.now() == 5.25
    inner.t = 5.4  # the simulated wire advanced the inner clock meanwhile
    paced.sleep_until(5.5)
    assert wall.waits[-1] == pytest.approx(100.5)
    assert paced.now() == 5.5


def test_paced_clock_wall_now_is_real_time_on_the_inner_timeline() -> None:
    inner, wall = _Manual(5.0), _Manual(100.0)
    paced = PacedClock(inner, wall=wall)
    inner.t, wall.t = 5.2, 100.3  # connecting took 0.2 s virtual, 0.3 s wall: not counted
    assert paced.wall_now() == 5.2  # before the first sleep: the inner time
    paced.sleep_until(5.2)  # the pacing starts here
    assert wall.waits == [100.3]
    wall.t += 0.004  # 4 ms of real work
    assert paced.wall_now() == pytest.approx(5.204)
    assert paced.now() == 5.2  # the virtual clock does not see it
    paced.sleep_until(5.21)
    assert wall.waits[-1] == pytest.approx(100.31)
    wall.t = 100.3125  # woke 2.5 ms late
    assert paced.wall_timeline.now() - 5.21 == pytest.approx(0.0025)


def test_progress_bar_close_draws_the_latest_state_then_ends_the_line() -> None:
    import io

    from drivers.progress import ProgressBar

    out = io.StringIO()
    bar = ProgressBar(0.5, stream=out, enabled=True, width=10, every=10)
    for k in range(1, 15):  # drawn at update 10 (0.10 s); the last update is throttled
        bar.update(k * 0.01 if k < 14 else 0.5, 0.002)
    bar.close()
    text = out.getvalue()
    assert text.endswith("\n")
    assert text.rstrip("\n").rsplit("\r", 1)[-1] == bar.render(0.5, 0.002)
    assert "0.5/0.5 s" in bar.render(0.5, 0.002)
    bar.close()  # closing twice adds nothing
    assert out.getvalue() == text


def test_progress_bar_draws_short_runs_and_stays_silent_when_disabled() -> None:
    import io

    from drivers.progress import ProgressBar

    out = io.StringIO()
    bar = ProgressBar(1.0, stream=out, enabled=True, every=10)
    bar.update(0.01, 0.0)  # fewer updates than one redraw
    bar.close()
    assert out.getvalue() == "\r" + bar.render(0.01, 0.0) + "\n"
    quiet = io.StringIO()
    off = ProgressBar(1.0, stream=quiet, enabled=False)
    off.update(1.0, 0.0)
    off.close()
    assert quiet.getvalue() == ""
