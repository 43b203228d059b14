"""Benchmark: time scaling (``trajectory.retime``) against toppra, in one run.

Problems (../shared/reference/anchors.md): 6 joints, 10 waypoints drawn in [-2, 2] rad with
``numpy.random.default_rng(2024)``, |q̇| ≤ 2 rad/s, |q̈| ≤ 5 rad/s², rest to rest; and a 7-joint,
30-waypoint case (rng 2025, same limits). The path is toppra's ``SplineInterpolator`` (scipy's
not-a-knot cubic spline on s ∈ [0, 1]); ours is the identical piecewise cubic as a CubicHermite.

Mode 2 (path) against toppra 0.6 at 100, 500 and 1000 grid points: duration, solve time (best
of 5, after one warm-up call that also builds our cached problem), and the dense maxima of
|q̇|/v and |q̈|/a (20 001 samples) of toppra's default output (``ParametrizeSpline``), of its
``ParametrizeConstAccel`` output and of ours; and our duration against toppra's made feasible
(its ConstAccel output stretched uniformly until it respects the limits); the same with
``grid="adaptive"`` (grid denser where the path bends). Mode 2 with a jerk
limit of 50 and 20 rad/s³ at 500 grid points. Mode 1 (knots; c1 from a monotone plan, c2 from
a c2 plan; with and without a jerk limit of 50 rad/s³): duration and solve time against
``plan()``'s. Ratios < 1: ours is shorter / faster. Targets (issue 5): mode 2 duration ≤
toppra + 0.01% and time ≤ 1.0× toppra at 500 grid points; mode 2 with jerk ≤ 0.5 s at 500;
mode 1 ≤ 0.2 s for 30 waypoints × 7 joints.

Issue 13 (same run): a 7-joint arm with Franka-like limits (position, velocity, acceleration
per joint), waypoints drawn in 80% of each joint's range with ``default_rng(13)``, monotone
tangents from ``plan()``; 10, 40 and 200 waypoints at N = 500, 1000 and 3000 grid points.
toppra 0.6 (seidel, ``ParametrizeConstAccel``, ``compute_trajectory`` on its ``SimplePath`` of
the same cubic path, a uniform grid of N points, best of 5) against ours
(``retime(mode="path", gridpoints=N)``: warm = best of 5, cold = the first call of that shape
with a fresh solver cache): time ratios, duration ratio, dense v/a maxima of both (20 001
samples, per-joint limits) and our duration against the converged one (the same path at
20 000 points); then the automatic grid (``gridpoints`` not given). Knots mode on a 6-joint
move of 100, 1000, 3000 and 10 000 waypoints, each in a fresh process: time, peak memory (RSS)
and the solver's steps.
Targets (issue 13): warm ≤ 0.5× toppra, cold ≤ 1.0× toppra, automatic grid within 0.3% of
converged, no overshoot (≤ 0.1%); knots 1000 waypoints ≤ 2 s, 10 000 ≤ 30 s and ≤ 1 GB (or
refused before allocating).

Run: ``python benchmarks/bench_timescale.py`` (a few minutes); ``--only issue13`` runs the
issue-13 tables alone, ``--only path`` the issue-13 path-mode table alone (with the first call
in a fresh process as well), ``--only knots13`` the knots-mode table alone. The machine may be
shared: compare ratios measured in the same run.
"""

from __future__ import annotations

import logging
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import toppra as ta
import toppra.algorithm as talgo
import toppra.constraint as tcon
from scipy.interpolate import CubicSpline

import trajectory as tj

V_MAX = 2.0
A_MAX = 5.0
JERK = 50.0
GRIDS = (100, 500, 1000)
REPEAT = 7


class Timing:
    """Best wall (``perf_counter``) and CPU (``process_time``) seconds over some calls."""

    def __init__(self) -> None:
        self.wall = self.cpu = float("inf")

    def run(self, fn: Callable[[], Any]) -> Any:
        wall, cpu = time.perf_counter(), time.process_time()
        out = fn()
        self.wall = min(self.wall, time.perf_counter() - wall)
        self.cpu = min(self.cpu, time.process_time() - cpu)
        return out


def best_of(fn: Callable[[], Any], repeat: int = REPEAT) -> tuple[float, Any]:
    fn()  # warm-up (builds and caches our casadi problem for this shape)
    timing = Timing()
    out = None
    for _ in range(repeat):
        out = timing.run(fn)
    return timing.wall, out


def timed_pair(
    a: Callable[[], Any], b: Callable[[], Any], repeat: int = REPEAT
) -> tuple[Timing, Any, Timing, Any]:
    """Best times of ``a`` and ``b`` measured alternately, after one warm-up call each (the
    machine is shared: a load spike then hits both sides alike)."""
    a()
    b()
    time_a, time_b = Timing(), Timing()
    out_a = out_b = None
    for _ in range(repeat):
        out_a = time_a.run(a)
        out_b = time_b.run(b)
    return time_a, out_a, time_b, out_b


def best_of_pair(
    a: Callable[[], Any], b: Callable[[], Any], repeat: int = REPEAT
) -> tuple[float, Any, float, Any]:
    """:func:`timed_pair`'s best wall times."""
    time_a, out_a, time_b, out_b = timed_pair(a, b, repeat)
    return time_a.wall, out_a, time_b.wall, out_b


def load() -> str:
    """The 1-minute load average (the machine may be shared)."""
    return f"{os.getloadavg()[0]:.1f}"


def dense(vel: Callable[[np.ndarray], np.ndarray], acc: Callable[[np.ndarray], np.ndarray],
          t0: float, t1: float) -> tuple[float, float]:  # fmt: skip
    t = np.linspace(t0, t1, 20001)
    return float(np.max(np.abs(vel(t))) / V_MAX), float(np.max(np.abs(acc(t))) / A_MAX)


def toppra_dense(traj: Any) -> tuple[float, float]:
    return dense(lambda t: traj(t, 1), lambda t: traj(t, 2), 0.0, traj.duration)


def problem(n_j: int, n_k: int, seed: int) -> tuple[np.ndarray, np.ndarray, tj.CubicHermite]:
    rng = np.random.default_rng(seed)
    wp = rng.uniform(-2.0, 2.0, (n_k, n_j))
    ss = np.linspace(0.0, 1.0, n_k)
    spline = CubicSpline(ss, wp)
    return ss, wp, tj.CubicHermite(ss, wp, spline(ss, 1))


def toppra_solve(ss: np.ndarray, wp: np.ndarray, n: int, parametrizer: str) -> Any:
    n_j = wp.shape[1]
    path = ta.SplineInterpolator(ss, wp)
    vlim = np.c_[-np.full(n_j, V_MAX), np.full(n_j, V_MAX)]
    alim = np.c_[-np.full(n_j, A_MAX), np.full(n_j, A_MAX)]
    instance = talgo.TOPPRA(
        [tcon.JointVelocityConstraint(vlim), tcon.JointAccelerationConstraint(alim)],
        path,
        gridpoints=np.linspace(0.0, 1.0, n),
        parametrizer=parametrizer,
    )
    return instance.compute_trajectory(0.0, 0.0)


def row(*cells: object) -> str:
    return " | ".join(str(c) for c in cells)


def bench_path(label: str, n_j: int, n_k: int, seed: int) -> None:
    ss, wp, path = problem(n_j, n_k, seed)
    limits = tj.JointLimits(np.tile([-4.0, 4.0], (n_j, 1)), V_MAX, A_MAX)
    print(f"\n## {label}: mode 2 (path) vs toppra {getattr(ta, '__version__', '')}")
    print(
        row(
            "grid",
            "ours grid",
            "toppra dur s",
            "toppra ms",
            "toppra(Spline) v/a",
            "toppra(ConstAccel) v/a",
            "ours dur s",
            "ours ms",
            "ours v/a",
            "dur ratio",
            "vs toppra made feasible",
            "time ratio",
        )
    )
    for grid in ("uniform", "adaptive"):
        for n in GRIDS:
            t_top, top, t_our, ours = best_of_pair(
                lambda n=n: toppra_solve(ss, wp, n, "ParametrizeSpline"),
                lambda n=n, grid=grid: tj.retime(path, limits, "path", gridpoints=n, grid=grid),
            )
            top_ca = toppra_solve(ss, wp, n, "ParametrizeConstAccel")
            rv_s, ra_s = toppra_dense(top)
            rv_c, ra_c = toppra_dense(top_ca)
            # toppra made feasible: its ConstAccel output stretched uniformly until it respects
            # the limits (velocity scales 1/c, acceleration 1/c²) - the like-for-like duration.
            fair = top_ca.duration * max(1.0, rv_c, float(np.sqrt(ra_c)))
            m = ours.trajectory
            rv_o, ra_o = dense(m.velocity, m.acceleration, m.start_time, m.end_time)
            print(
                row(
                    n, grid, f"{top.duration:.4f}", f"{t_top * 1e3:.1f}", f"{rv_s:.4f}/{ra_s:.4f}",
                    f"{rv_c:.4f}/{ra_c:.4f}", f"{ours.duration:.4f}", f"{t_our * 1e3:.1f}",
                    f"{rv_o:.4f}/{ra_o:.4f}", f"{ours.duration / top.duration:.5f}",
                    f"{ours.duration / fair:.5f}", f"{t_our / t_top:.2f}",
                )
            )  # fmt: skip
    print(f"\n{label}: mode 2 with a jerk limit (500 grid points)")
    print(row("jerk rad/s³", "duration s", "vs no jerk", "solve s", "iterations", "stretch"))
    free = tj.retime(path, limits, "path", gridpoints=500)
    for jerk in (JERK, 20.0):
        jl = tj.JointLimits(limits.position, V_MAX, A_MAX, jerk=jerk)
        t_j, res = best_of(lambda jl=jl: tj.retime(path, jl, "path", gridpoints=500, jerk=True), 3)
        print(
            row(
                f"{jerk:g}",
                f"{res.duration:.4f}",
                f"{res.duration / free.duration:.4f}",
                f"{t_j:.3f}",
                res.stats.iterations,
                f"{res.stats.stretch:.5f}",
            )
        )


def bench_knots(label: str, n_j: int, n_k: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    wp = rng.uniform(-2.0, 2.0, (n_k, n_j))
    print(f"\n{label}: mode 1 (knots) vs plan()")
    print(row("continuity", "jerk", "plan dur s", "ours dur s", "ratio", "solve s", "status"))
    for continuity, method in (("c1", "monotone"), ("c2", "c2")):
        for jerk in (None, JERK):
            limits = tj.JointLimits(np.tile([-4.0, 4.0], (n_j, 1)), V_MAX, A_MAX, jerk=jerk)
            planned = tj.plan(wp, limits, tangents=method)

            def run(planned: tj.CubicHermite = planned, limits: tj.JointLimits = limits,
                    continuity: str = continuity, jerk: float | None = jerk) -> Any:  # fmt: skip
                return tj.retime(
                    planned, limits, "knots", continuity=continuity, jerk=jerk is not None
                )

            t_k, res = best_of(run, 3)
            assert tj.check(res.trajectory, limits).ok
            print(
                row(
                    continuity,
                    "-" if jerk is None else f"{jerk:g}",
                    f"{planned.duration:.4f}",
                    f"{res.duration:.4f}",
                    f"{res.duration / planned.duration:.4f}",
                    f"{t_k:.3f}",
                    res.stats.status,
                )
            )


FRANKA_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
FRANKA_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
FRANKA_VEL = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
FRANKA_ACC = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
ISSUE_GRIDS = (500, 1000, 3000)
CONVERGED = 20_000


def franka_path(n_k: int, seed: int = 13) -> tuple[tj.CubicHermite, tj.JointLimits]:
    rng = np.random.default_rng(seed)
    mid, half = 0.5 * (FRANKA_LOWER + FRANKA_UPPER), 0.5 * (FRANKA_UPPER - FRANKA_LOWER)
    wp = mid + 0.8 * half * rng.uniform(-1.0, 1.0, (n_k, 7))
    limits = tj.JointLimits(np.c_[FRANKA_LOWER, FRANKA_UPPER], FRANKA_VEL, FRANKA_ACC)
    return tj.plan(wp, limits, tangents="monotone"), limits


def toppra_simple(traj: tj.CubicHermite, limits: tj.JointLimits, n: int) -> Any:
    path = ta.SimplePath(traj.times, traj.positions, traj.velocities)
    vel, acc = limits.velocity, limits.acceleration
    instance = talgo.TOPPRA(
        [
            tcon.JointVelocityConstraint(np.c_[-vel, vel]),
            tcon.JointAccelerationConstraint(np.c_[-acc, acc]),
        ],
        path,
        gridpoints=np.linspace(traj.times[0], traj.times[-1], n),
        parametrizer="ParametrizeConstAccel",
    )
    return instance.compute_trajectory(0.0, 0.0)


def dense_ratio(vel: Callable[[np.ndarray], np.ndarray], acc: Callable[[np.ndarray], np.ndarray],
                t0: float, t1: float, limits: tj.JointLimits) -> tuple[float, float]:  # fmt: skip
    t = np.linspace(t0, t1, 20001)
    return (
        float(np.max(np.abs(vel(t)) / limits.velocity)),
        float(np.max(np.abs(acc(t)) / limits.acceleration)),
    )


def bench_issue13_path() -> None:
    print("\n## Issue 13: 7 joints, Franka-like limits, monotone tangents (seed 13), path mode")
    print(
        "(warm: best of 5, toppra and ours alternately; cold: our first call of that shape, "
        "fresh solver cache; wall = perf_counter, CPU = process_time; load = 1-min average)"
    )
    print(
        row(
            "path", "N", "load", "toppra ms wall/CPU", "warm ms wall/CPU", "cold ms wall/CPU",
            "warm/tp wall/CPU", "cold/tp wall/CPU", "cold/warm CPU", "dur ours/tp",
            "toppra v/a", "ours v/a", "ours/converged",
        )
    )  # fmt: skip
    defaults = []
    for n_k in (10, 40, 200):
        traj, limits = franka_path(n_k)
        converged = tj.retime(traj, limits, "path", gridpoints=CONVERGED).duration
        for n in ISSUE_GRIDS:
            cold = Timing()
            cold.run(lambda n=n, t=traj, lim=limits: retime_fresh(t, lim, n))
            t_top, top, t_our, ours = timed_pair(
                lambda n=n, traj=traj, limits=limits: toppra_simple(traj, limits, n),
                lambda n=n, traj=traj, limits=limits: tj.retime(traj, limits, "path", gridpoints=n),
                repeat=5,
            )
            m = ours.trajectory
            rv_t, ra_t = dense_ratio(
                lambda t, top=top: top(t, 1),
                lambda t, top=top: top(t, 2),
                0.0,
                top.duration,
                limits,
            )
            rv_o, ra_o = dense_ratio(m.velocity, m.acceleration, m.start_time, m.end_time, limits)
            print(
                row(
                    f"7j x {n_k}", n, load(), f"{t_top.wall * 1e3:.1f}/{t_top.cpu * 1e3:.1f}",
                    f"{t_our.wall * 1e3:.1f}/{t_our.cpu * 1e3:.1f}",
                    f"{cold.wall * 1e3:.1f}/{cold.cpu * 1e3:.1f}",
                    f"{t_our.wall / t_top.wall:.2f}/{t_our.cpu / t_top.cpu:.2f}",
                    f"{cold.wall / t_top.wall:.2f}/{cold.cpu / t_top.cpu:.2f}",
                    f"{cold.cpu / t_our.cpu:.2f}", f"{ours.duration / top.duration:.4f}",
                    f"{rv_t:.4f}/{ra_t:.4f}", f"{rv_o:.4f}/{ra_o:.4f}",
                    f"{ours.duration / converged:.5f}",
                )
            )  # fmt: skip
        t_def, res = best_of(lambda traj=traj, limits=limits: tj.retime(traj, limits, "path"), 3)
        defaults.append((n_k, res, t_def, converged))
    print("\nIssue 13: the automatic grid (gridpoints not given) against the converged duration")
    print(row("path", "grid points", "duration s", "converged s", "ratio", "ours ms", "status"))
    for n_k, res, t_def, converged in defaults:
        print(
            row(
                f"7j x {n_k}", res.trajectory.grid.size, f"{res.duration:.4f}",
                f"{converged:.4f}", f"{res.duration / converged:.5f}", f"{t_def * 1e3:.1f}",
                res.stats.status,
            )
        )  # fmt: skip


PATH_FIRST_CHILD = """
import sys, time
sys.path.insert(0, sys.argv[3])
import bench_timescale as bench
import trajectory as tj
traj, limits = bench.franka_path(int(sys.argv[1]))
cpu = time.process_time()
tj.retime(traj, limits, "path", gridpoints=int(sys.argv[2]))  # imports trajectory.retime too
print(time.process_time() - cpu)
"""


def path_first_in_process(n_k: int, n: int) -> float:
    """CPU seconds of the first ``retime(mode="path")`` call in a fresh process (the lazy
    import of ``trajectory.retime`` included; numpy, toppra and the package root imported
    before), median of 3 processes."""
    here = os.path.dirname(os.path.abspath(__file__))
    runs = []
    for _ in range(3):
        proc = subprocess.run(
            [sys.executable, "-c", PATH_FIRST_CHILD, str(n_k), str(n), here],
            capture_output=True, text=True, timeout=600, check=True,
        )  # fmt: skip
        runs.append(float(proc.stdout.strip().splitlines()[-1]))
    return sorted(runs)[1]


def bench_path_first() -> None:
    print("\n## Issue 13: path mode, the first call in a fresh process (CPU; toppra warm, CPU)")
    print(f"(load {' '.join(f'{x:.2f}' for x in os.getloadavg())} at start)")
    print(row("path", "N", "toppra ms", "first call ms", "first / toppra"))
    for n_k in (10, 40, 200):
        traj, limits = franka_path(n_k)
        for n in ISSUE_GRIDS:
            toppra_simple(traj, limits, n)  # warm-up
            top_cpu = Timing()
            for _ in range(5):
                top_cpu.run(lambda n=n, t=traj, lim=limits: toppra_simple(t, lim, n))
            first = path_first_in_process(n_k, n)
            print(row(f"7j x {n_k}", n, f"{top_cpu.cpu * 1e3:.1f}", f"{first * 1e3:.1f}",
                      f"{first / top_cpu.cpu:.2f}"))  # fmt: skip
    print(f"(load {' '.join(f'{x:.2f}' for x in os.getloadavg())} at end)")


def retime_fresh(traj: tj.CubicHermite, limits: tj.JointLimits, n: int) -> Any:
    """``retime(mode="path")`` with a fresh solver cache (nothing built for any shape)."""
    return tj.retime(traj, limits, "path", gridpoints=n, cache=tj_cache())


def tj_cache() -> Any:
    from trajectory.retime import SolverCache

    return SolverCache()


KNOTS_CHILD = """
import sys, time
import numpy as np
import trajectory as tj
n_k = int(sys.argv[1])
rng = np.random.default_rng(5)
wp = np.clip(np.cumsum(rng.uniform(-0.3, 0.3, (n_k, 6)), axis=0), -2.5, 2.5)
limits = tj.JointLimits(np.tile([-3.0, 3.0], (6, 1)), 2.0, 5.0)
planned = tj.plan(wp, limits)
start, cpu = time.perf_counter(), time.process_time()
try:
    res = tj.retime(planned, limits, "knots")
    what = (f"{res.stats.solver}: {res.stats.status} ({res.stats.iterations} it); "
            f"{res.duration / planned.duration:.4f} of plan()")
except tj.InvalidInput as exc:
    what = "refused: " + str(exc)[:70] + "..."
took, cpu = time.perf_counter() - start, time.process_time() - cpu
# VmHWM: this process's own peak (ru_maxrss keeps the parent's peak across fork + exec)
with open("/proc/self/status") as status:
    peak = next(int(line.split()[1]) for line in status if line.startswith("VmHWM")) / 1024
print(f"{took:.2f}|{cpu:.2f}|{peak:.0f}|{what}")
"""


def bench_issue13_knots() -> None:
    print("\n## Issue 13: knots mode (c1) on a 6-joint move, each size in a fresh process")
    load = " ".join(f"{x:.2f}" for x in __import__("os").getloadavg())
    print(f"(load {load}; the first call in each process: nothing is cached)")
    print(row("waypoints", "wall s", "CPU s", "peak RSS MB", "outcome"))
    for n_k in (100, 1000, 3000, 10_000):
        proc = subprocess.run(
            [sys.executable, "-c", KNOTS_CHILD, str(n_k)],
            capture_output=True,
            text=True,
            timeout=1800,
            check=False,
        )
        if proc.returncode != 0:
            print(row(n_k, "-", "-", "-", f"failed: {proc.stderr.strip().splitlines()[-1:]}"))
            continue
        took, cpu, peak, what = proc.stdout.strip().split("|", 3)
        print(row(n_k, took, cpu, peak, what))


KNOTS_COLD_CHILD = """
import json, sys, time
cpu = time.process_time()
import casadi  # noqa: F401 (imports are timed apart: they are not a shape's construction)
import numpy as np
import trajectory as tj
import trajectory.retime.knots, trajectory.retime.path  # noqa: F401
imports = time.process_time() - cpu
mode, n_j, n_k = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
wp = np.random.default_rng(2024).uniform(-2.0, 2.0, (n_k, n_j))
jerk = 50.0 if mode.endswith("+jerk") else None
limits = tj.JointLimits(np.tile([-4.0, 4.0], (n_j, 1)), 2.0, 5.0, jerk=jerk)
if mode.startswith("path"):
    planned = tj.plan(wp, limits, tangents="monotone" if jerk is None else "c2")
    def call():
        return tj.retime(planned, limits, "path")
else:
    cont = mode[:2]
    planned = tj.plan(wp, limits, tangents="monotone" if cont == "c1" else "c2")
    def call():
        return tj.retime(planned, limits, "knots", continuity=cont, jerk=jerk is not None)
cpu = time.process_time()
first = call()
first_cpu = time.process_time() - cpu
warm = []
for _ in range(5):
    cpu = time.process_time()
    again = call()
    warm.append(time.process_time() - cpu)
assert again.duration == first.duration
print(json.dumps({"imports": imports, "first": first_cpu, "warm": float(np.median(warm)),
                  "solver": first.stats.solver}))
"""


def bench_knots_cold() -> None:
    """First call of a shape against a warm call, CPU (``process_time``), each run in a fresh
    process (nothing built, casadi and ``trajectory.retime`` imported first: their import is
    shown apart), for knots mode c1, c2 and c2 with a jerk limit (50 rad/s³) and path mode
    without and with that jerk limit: waypoints ``default_rng(2024)`` in [-2, 2] rad, ±4 rad,
    2 rad/s, 5 rad/s², c1 and path from monotone tangents, c2 and path+jerk from C2 ones.
    first / warm is the median over 3 processes of each process's first call / median of its 5
    warm calls. Target (issue 13): ≤ 2."""
    import json
    import statistics

    print("\n## Issue 13: cold start, first call / warm call (CPU), 3 fresh processes each")
    print(f"(load {' '.join(f'{x:.2f}' for x in os.getloadavg())} at start)")
    print(row("mode", "joints x waypoints", "imports ms", "first ms", "warm ms", "first / warm",
              "solver"))  # fmt: skip
    cases = [(m, 6, 10) for m in ("c1", "c2", "c2+jerk")]
    cases += [(m, 7, 40) for m in ("c1", "c2", "c2+jerk")]
    cases += [(m, 6, 100) for m in ("c1", "c2", "c2+jerk")] + [("path", 7, 40)]
    cases += [("path+jerk", 6, 10)]
    for mode, n_j, n_k in cases:
        runs = []
        for _ in range(3):
            proc = subprocess.run(
                [sys.executable, "-c", KNOTS_COLD_CHILD, mode, str(n_j), str(n_k)],
                capture_output=True, text=True, timeout=600, check=False,
            )  # fmt: skip
            if proc.returncode != 0:
                print(row(mode, f"{n_j} x {n_k}", f"failed: {proc.stderr.strip()[-200:]}"))
                break
            runs.append(json.loads(proc.stdout))
        else:

            def median(key: str) -> float:
                return statistics.median(r[key] for r in runs) * 1e3  # noqa: B023

            ratio = statistics.median(r["first"] / r["warm"] for r in runs)
            print(row(mode, f"{n_j} x {n_k}", f"{median('imports'):.0f}", f"{median('first'):.1f}",
                      f"{median('warm'):.1f}", f"{ratio:.2f}", runs[0]["solver"]))  # fmt: skip
    print(f"(load {' '.join(f'{x:.2f}' for x in os.getloadavg())} at end)")


def main() -> None:
    if "--only" in sys.argv and "knots-cold" in sys.argv:
        bench_knots_cold()  # first / warm call per shape, fresh processes (no toppra)
        return
    logging.getLogger("toppra").setLevel(logging.ERROR)
    only_issue13 = "--only" in sys.argv and "issue13" in sys.argv
    if "--only" in sys.argv and "path" in sys.argv:
        print(f"(machine load at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
        bench_issue13_path()  # the issue-13 path-mode table alone, then first calls
        bench_path_first()
        return
    if "--only" in sys.argv and "knots13" in sys.argv:
        bench_issue13_knots()  # the knots-mode table alone (no toppra)
        return
    print("Time scaling benchmark (best of 7 after a warm-up; ratios ours/toppra, < 1 is better)")
    print(f"(machine load at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    if not only_issue13:
        bench_path("anchors: 6 joints, 10 waypoints", 6, 10, 2024)
        bench_path("7 joints, 30 waypoints", 7, 30, 2025)
        bench_knots("anchors: 6 joints, 10 waypoints", 6, 10, 2024)
        bench_knots("7 joints, 30 waypoints", 7, 30, 2025)
    bench_issue13_path()
    bench_issue13_knots()
    bench_knots_cold()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\n(this process's peak RSS: {peak:.0f} MB)")


if __name__ == "__main__":
    main()
