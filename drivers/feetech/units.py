"""Unit conversion between joint space (SI) and Feetech STS register values.

Positions follow the shared convention of :mod:`drivers.units` (step 2048 is servo angle
0 rad, 4096 steps per turn, ``servo_angle = direction * joint_angle + offset``); this module
supplies the STS register units and the values only STS reports. Register values here are
*decoded* integers: the sign-magnitude wire encoding is the codec's business
(:meth:`drivers.feetech.control_table.ControlItem.encode` / ``decode``).

=================  =======================  =========================================
register           one unit                 decoded by
=================  =======================  =========================================
position           2π/4096 rad              :meth:`FeetechUnits.radians`
speed              50 step/s (⚠, see table) :meth:`FeetechUnits.velocity`
acceleration       100 step/s²              :meth:`FeetechUnits.accel_raw` (encode)
present load       0.1 % of full torque     :meth:`FeetechUnits.load` (fraction)
present current    6.5 mA                   :meth:`FeetechUnits.current` (A)
present voltage    0.1 V                    :meth:`FeetechUnits.voltage` (V)
temperature        1 °C                     :meth:`FeetechUnits.temperature` (°C)
=================  =======================  =========================================

Examples
--------
>>> import numpy as np
>>> from drivers.feetech.control_table import MODELS
>>> u = FeetechUnits.for_joints([(MODELS["STS3215"], 0.0, 1), (MODELS["STS3215"], 0.5, -1)])
>>> u.ticks(np.array([0.0, 0.0])).tolist()
[2048, 2374]
>>> u.load(np.array([500, -250])).tolist()      # 50 %, then −25 % seen through direction −1
[0.5, 0.25]
>>> u.voltage(np.array([74, 120])).tolist(), u.temperature(np.array([35, 40])).tolist()
([7.4, 12.0], [35.0, 40.0])
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.feetech.control_table import ServoModel
from drivers.units import TWO_PI, JointUnits, UnitConverter

__all__ = ["FeetechUnits"]


class FeetechUnits(UnitConverter):
    """Vectorized conversions for a chain of STS joints (config order).

    Build it with :meth:`for_joints`; the methods of :class:`drivers.units.UnitConverter`
    (``ticks``, ``radians``, ``tick_limits``, ``velocity``, ``velocity_raw``, ``accel_raw``,
    ``current``) use the STS units.
    """

    def __init__(self, joints: Sequence[JointUnits], models: Sequence[ServoModel]) -> None:
        super().__init__(joints)
        self._load = np.array([m["present_load"].unit for m in models], dtype=float)
        self._volt = np.array([m["present_voltage"].unit for m in models], dtype=float)
        self._speed_max = np.array([m["goal_speed"].max for m in models], dtype=np.int64)
        self._accel_max = np.array([m["acceleration"].max for m in models], dtype=np.int64)
        #: Per joint (center tick, direction, offset, ticks per turn, velocity unit) as
        #: Python floats: the per-cycle conversions of a few joints, without numpy calls.
        self._rows = tuple(
            zip(
                self._center.tolist(),
                self._dir.tolist(),
                self._offset.tolist(),
                self._tpr.tolist(),
                self._vel.tolist(),
                strict=True,
            )
        )

    @classmethod
    def for_joints(cls, joints: Sequence[tuple[ServoModel, float, int]]) -> FeetechUnits:
        """Conversions for ``(model, offset rad, direction)`` per joint."""
        units = [
            JointUnits(
                ticks_per_rev=4096,
                center_tick=2048,
                offset=float(offset),
                direction=int(direction),
                velocity_unit=model["present_speed"].unit,
                current_unit=model["present_current"].unit,
                accel_unit=model["acceleration"].unit,
            )
            for model, offset, direction in joints
        ]
        return cls(units, [m for m, _, _ in joints])

    def goal_encoder(
        self,
        lower: ArrayLike,
        upper: ArrayLike,
        tick_lo: ArrayLike,
        tick_hi: ArrayLike,
    ) -> Callable[[Sequence[float]], list[int] | None]:
        """A function from goals (rad, one per joint) to ticks, for the streaming cycle.

        It returns None when a goal is NaN or outside ``[lower, upper]`` of its joint (the
        caller raises), else :meth:`ticks` of the goals, each clipped to
        ``[tick_lo, tick_hi]``, as a list: the same float arithmetic in the same order, so
        the same ticks, in plain Python (faster than numpy at a few joints).
        """
        rows = tuple(
            (lo, hi, t_lo, t_hi, center, sense, offset, tpr)
            for lo, hi, t_lo, t_hi, (center, sense, offset, tpr, _) in zip(
                np.asarray(lower, dtype=float).tolist(),
                np.asarray(upper, dtype=float).tolist(),
                np.asarray(tick_lo, dtype=np.int64).tolist(),
                np.asarray(tick_hi, dtype=np.int64).tolist(),
                self._rows,
                strict=True,
            )
        )

        def encode(goals: Sequence[float]) -> list[int] | None:
            out = []
            for q, (lo, hi, t_lo, t_hi, center, sense, offset, tpr) in zip(
                goals, rows, strict=True
            ):
                if not lo <= q <= hi:  # NaN fails too
                    return None
                tick = round(center + (sense * q + offset) * tpr / TWO_PI)
                out.append(t_lo if tick < t_lo else t_hi if tick > t_hi else tick)
            return out

        return encode

    def radians_of(self, ticks: Sequence[int]) -> NDArray[np.float64]:
        """:meth:`radians` of a few joints' ticks (a list), in plain Python: bit for bit."""
        rows = self._rows
        return np.array(
            [
                ((t - center) * TWO_PI / tpr - offset) * sense
                for t, (center, sense, offset, tpr, _) in zip(ticks, rows, strict=True)
            ]
        )

    def velocity_of(self, raw: Sequence[int]) -> NDArray[np.float64]:
        """:meth:`velocity` of a few joints' registers (a list), in plain Python: bit for bit."""
        rows = self._rows
        return np.array(
            [v * unit * sense for v, (_, sense, _, _, unit) in zip(raw, rows, strict=True)]
        )

    def goal_speed_raw(self, velocity: ArrayLike) -> NDArray[np.int64]:
        """Speed magnitude (rad/s) -> Goal Speed units, rounded up, at least 1, capped.

        0 would mean "as fast as possible", so a tiny limit still writes 1.
        """
        raw = self.velocity_raw(velocity)
        return np.clip(raw, 1, self._speed_max)

    def acceleration_raw(self, acceleration: ArrayLike) -> NDArray[np.int64]:
        """Acceleration magnitude (rad/s²) -> Acceleration units, rounded up, 1..254.

        The register tops out at 254 (25 400 step/s², 39 rad/s²): a limit above that is
        capped, so the servo accelerates at most that hard.
        """
        return np.clip(self.accel_raw(acceleration), 1, self._accel_max)

    def load(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Decoded Present Load ``(J,)`` -> fraction of full torque, in the joint's sense."""
        return np.asarray(raw, dtype=float) * self._load * self._dir

    def voltage(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Present Voltage ``(J,)`` -> V."""
        return np.asarray(raw, dtype=float) * self._volt

    def temperature(self, raw: ArrayLike) -> NDArray[np.float64]:
        """Present Temperature ``(J,)`` -> °C."""
        return np.asarray(raw, dtype=float)
