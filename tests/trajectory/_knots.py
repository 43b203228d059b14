"""The knots-mode NLP of a planned move at its feasible guess, as ``retime`` builds it."""

from __future__ import annotations

from typing import Any

import numpy as np

import trajectory as tj
from trajectory.retime import knots as knots_mode


def knots_problem(planned: tj.CubicHermite, limits: tj.JointLimits, continuity: str = "c1") -> Any:
    """The knots-mode problem of ``planned`` (repeated waypoints dropped) at its feasible
    guess, for ``continuity`` ``"c1"`` or ``"c2"``."""
    distinct = np.concatenate(([True], np.diff(planned.times) > 0))
    positions = planned.positions[distinct]

    def build(durations: np.ndarray, velocities: np.ndarray) -> tj.CubicHermite:
        t = np.concatenate(([0.0], np.cumsum(durations)))
        return tj.CubicHermite(t, positions, velocities)

    _guess, problem = knots_mode._feasible_guess(
        planned.times[distinct], positions, planned.velocities[distinct], limits, continuity, build
    )
    return problem
