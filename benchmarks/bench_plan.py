"""Benchmark: plan() duration against toppra's time-optimal duration on the same waypoints.

Problem (../shared/reference/anchors.md): 6 joints, 10 waypoints uniform in [-2, 2] rad from
``numpy.random.default_rng(2024)``, |v| <= 2 rad/s, |a| <= 5 rad/s², rest to rest. toppra
0.6 follows its SplineInterpolator path (scipy CubicSpline through the waypoints at uniform
path parameters) with ParametrizeConstAccel on 1000 gridpoints. Both run in this process;
the figures printed are ratios to toppra measured in the same run.

plan() is a heuristic (initial guess + stretching of violating segments, see
trajectory.planning); the optimal knot times are the job of trajectory.retime.

Run: ``python benchmarks/bench_plan.py``
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np

import trajectory as tj

T = TypeVar("T")


def problem() -> tuple[np.ndarray, tj.JointLimits]:
    rng = np.random.default_rng(2024)
    waypoints = rng.uniform(-2.0, 2.0, size=(10, 6))
    limits = tj.JointLimits(np.tile([-np.pi, np.pi], (6, 1)), velocity=2.0, acceleration=5.0)
    return waypoints, limits


def best_of(fn: Callable[[], T], repeat: int = 5) -> tuple[float, T]:
    """Best wall time of ``repeat`` calls, and the last result."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def toppra_duration(waypoints: np.ndarray, gridpoints: int = 1000) -> tuple[float, float]:
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    n_j = waypoints.shape[1]
    ss = np.linspace(0.0, 1.0, waypoints.shape[0])

    def solve() -> float:
        path = ta.SplineInterpolator(ss, waypoints)
        vel = constraint.JointVelocityConstraint(np.tile([-2.0, 2.0], (n_j, 1)))
        acc = constraint.JointAccelerationConstraint(np.tile([-5.0, 5.0], (n_j, 1)))
        grid = np.linspace(0.0, path.duration, gridpoints + 1)
        instance = algo.TOPPRA(
            [vel, acc], path, gridpoints=grid, parametrizer="ParametrizeConstAccel"
        )
        out = instance.compute_trajectory(0.0, 0.0)
        return float(out.duration)

    seconds, duration = best_of(solve, repeat=3)
    return duration, seconds


def main() -> None:
    waypoints, limits = problem()
    top_dur, top_s = toppra_duration(waypoints)
    print("problem: 6 joints, 10 waypoints U[-2,2] (rng 2024), v<=2 rad/s, a<=5 rad/s², rest")
    print(
        f"toppra (SplineInterpolator, ConstAccel, 1000 grid): {top_dur:8.3f} s "
        f"(solve {top_s * 1e3:6.1f} ms)"
    )
    for method in tj.TANGENT_METHODS:
        seconds, traj = best_of(lambda m=method: tj.plan(waypoints, limits, tangents=m))
        ok = tj.check(traj, limits).ok
        ratio = traj.duration / top_dur
        print(
            f"plan(tangents={method!r:14}): {traj.duration:8.3f} s  ratio {ratio:5.3f}"
            f"  (plan {seconds * 1e3:6.2f} ms, {seconds / top_s:5.3f}× toppra's time;"
            f" check ok={ok})"
        )


if __name__ == "__main__":
    main()
