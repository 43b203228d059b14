"""Helpers shared by test files (``from tests._helpers import ...``; the test folders are
packages): for the retime tests the seeded hard cases, the limits without jerk, dense-sample
limit ratios and the strategies of a generated case; for the import-cost tests, which
top-level packages a statement loads in a fresh interpreter; for the pty tests, stopping a
served simulator."""

from __future__ import annotations

import ast
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

import trajectory as tj

#: Hypothesis strategies of a generated retime case: seed, joints and plan()'s tangent method.
CASE = {
    "seed": st.integers(0, 2**31 - 1),
    "n_j": st.integers(1, 4),
    "method": st.sampled_from(["monotone", "catmull-rom", "c2"]),
}


def no_jerk(limits: tj.JointLimits) -> tj.JointLimits:
    """``limits`` without the jerk limit."""
    return tj.JointLimits(limits.position, limits.velocity, limits.acceleration)


def dense_ratios(motion: tj.Motion, limits: tj.JointLimits, n: int = 20001) -> dict[str, float]:
    """Worst |value| / limit over ``n`` even samples: velocity, acceleration (and jerk)."""
    t = np.linspace(motion.start_time, motion.end_time, n)
    out = {
        "velocity": float(np.max(np.abs(motion.velocity(t)) / limits.velocity)),
        "acceleration": float(np.max(np.abs(motion.acceleration(t)) / limits.acceleration)),
    }
    if limits.jerk is not None:
        out["jerk"] = float(np.max(np.abs(motion.jerk(t)) / limits.jerk))
    return out


def make_case(seed: int) -> tuple[np.ndarray, tj.JointLimits]:
    """Seeded random waypoints: plain, near-duplicate, U-turn, straight stretch, still joint."""
    rng = np.random.default_rng(seed)
    kind = seed % 5
    n_j = int(rng.integers(1, 4))
    n_k = int(rng.integers(3, 7))
    wp = rng.uniform(-1.5, 1.5, (n_k, n_j))
    if kind == 1:  # near-duplicate waypoints
        k = int(rng.integers(0, n_k - 1))
        wp[k + 1] = wp[k] + rng.normal(0.0, 1e-7, n_j)
    elif kind == 2:  # U-turn: back to the start
        wp[-1] = wp[0]
        wp[n_k // 2] = np.clip(wp[0] + np.sign(rng.normal(size=n_j)), -1.9, 1.9)
    elif kind == 3:  # long straight stretch
        a, b = rng.uniform(-1.5, 1.5, (2, n_j))
        wp = a + np.linspace(0.0, 1.0, n_k)[:, None] * (b - a)
        wp[1:-1] += rng.normal(0.0, 1e-3, (n_k - 2, n_j))
    elif kind == 4:  # one joint still
        wp[:, 0] = wp[0, 0]
    limits = tj.JointLimits(
        np.tile([-2.0, 2.0], (n_j, 1)),
        rng.uniform(0.5, 3.0, n_j),
        rng.uniform(1.0, 10.0, n_j),
        jerk=rng.uniform(5.0, 80.0, n_j),
    )
    return wp, limits


def packages_loaded_by(statements: str, packages: tuple[str, ...]) -> list[str]:
    """Modules of ``packages`` that ``statements`` import, run in a fresh interpreter.

    Run from the repository root; sorted module names (``[]``: none of them was loaded).
    """
    code = (
        "import sys\n"
        f"{statements}\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {packages!r}))\n"
    )
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return list(ast.literal_eval(proc.stdout.strip()))


def stop_served(process: subprocess.Popen[bytes] | subprocess.Popen[str]) -> None:
    """Stop a ``hermite sim serve`` process as Ctrl-C would (SIGINT), kill it after 10 s."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
