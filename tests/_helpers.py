"""Helpers shared by test files (``from tests._helpers import ...``; the test folders are
packages): for the retime tests the seeded hard cases, the limits without jerk, dense-sample
limit ratios and the strategies of a generated case; for the import-cost tests, which
top-level packages a statement loads in a fresh interpreter; for the pty tests, stopping a
served simulator, a real-time client's heap kept out of the garbage collector, and SDK
calls retried; for config and unit tests, a joint table and the strategies of a joint's
limits and mounting; for stream reports, a made-up :class:`~drivers.stream_result.StreamResult`."""

from __future__ import annotations

import ast
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from hypothesis import strategies as st

import trajectory as tj
from drivers._heap import frozen_heap as frozen_heap  # re-exported for the pty tests
from drivers.stream_result import StopReason, StreamResult

T = TypeVar("T")

#: Hypothesis strategies of a generated retime case: seed, joints and plan()'s tangent method.
CASE = {
    "seed": st.integers(0, 2**31 - 1),
    "n_j": st.integers(1, 4),
    "method": st.sampled_from(["monotone", "catmull-rom", "c2"]),
}


def no_jerk(limits: tj.JointLimits) -> tj.JointLimits:
    """``limits`` without the jerk limit."""
    return tj.JointLimits(limits.position, limits.velocity, limits.acceleration)


def _clear_of(t: np.ndarray, knots: np.ndarray, width: float) -> np.ndarray:
    """Mask of the times ``t`` farther than ``width`` from every one of the sorted ``knots``."""
    if knots.size == 0:
        return np.ones(t.shape, dtype=bool)
    i = np.clip(np.searchsorted(knots, t), 1, knots.size - 1)
    near = np.minimum(np.abs(t - knots[i - 1]), np.abs(t - knots[i]))
    return np.asarray(near > width)


def dense_ratios(motion: tj.Motion, limits: tj.JointLimits, n: int = 20001) -> dict[str, float]:
    """Worst |value| / limit at ``n`` even times: velocity, acceleration (and jerk).

    The derivatives come from central differences of the motion's *positions*, not from its
    own derivative code (an independent oracle): a difference quotient is the derivative at
    some point of its stencil (the mean value theorem; a mean of it across a step), so it
    never exceeds the true maximum beyond rounding (about 1e-10, 1e-5 and 1e-4 in the
    limits' units for the three steps below) and comes within the stencil's width of it.
    Stencils stay inside the motion. A PathMotion is continuous across its grid times only
    to its solver's tolerance (a 1e-6 rad/s step in velocity is a spike of 0.05 rad/s² in a
    second difference 2e-5 s wide), so acceleration and jerk are taken inside its grid
    intervals; jerk also away from a CubicHermite's knots (where acceleration may step).
    """
    t0, t1 = motion.start_time, motion.end_time
    grid = np.asarray(motion.grid_times) if isinstance(motion, tj.PathMotion) else np.zeros(0)
    knots = np.asarray(motion.times) if isinstance(motion, tj.CubicHermite) else grid

    def positions(h: float, offsets: tuple[float, ...]) -> tuple[np.ndarray, list[np.ndarray]]:
        t = np.linspace(t0 + 2 * h, t1 - 2 * h, n) if t1 - t0 > 4 * h else np.array([t0])
        return t, [motion.position(t + k * h) for k in offsets]

    h1, h2, h3 = 1e-5, 2e-5, 2e-4  # s: rounding against truncation at each order
    _, (pp, pm) = positions(h1, (1.0, -1.0))
    vel = (pp - pm) / (2 * h1)
    t, (pp, p0, pm) = positions(h2, (1.0, 0.0, -1.0))
    acc = ((pp - 2 * p0 + pm) / h2**2)[_clear_of(t, grid, 1.5 * h2)]
    out = {
        "velocity": float(np.max(np.abs(vel) / limits.velocity)),
        "acceleration": float(np.max(np.abs(acc) / limits.acceleration)) if acc.size else 0.0,
    }
    if limits.jerk is not None:
        t, (p2, p1, m1, m2) = positions(h3, (2.0, 1.0, -1.0, -2.0))
        jerk = ((p2 - 2 * p1 + 2 * m1 - m2) / (2 * h3**3))[_clear_of(t, knots, 2.5 * h3)]
        out["jerk"] = float(np.max(np.abs(jerk) / limits.jerk)) if jerk.size else 0.0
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


def more_lines(process: subprocess.Popen[str], n: int, timeout: float = 20.0) -> list[str]:
    """The next ``n`` lines a ``hermite sim serve`` printed (fewer if it printed no more
    within ``timeout`` s), stripped. Read in a helper thread: ``select`` on the pipe would
    miss lines that the first ``readline`` already took into the stream's buffer (two pty
    lines printed at once arrive in one read)."""
    import threading

    assert process.stdout is not None
    stream = process.stdout
    lines: list[str] = []

    def read() -> None:
        for _ in range(n):
            line = stream.readline()
            if not line:
                return
            lines.append(line.strip())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    return list(lines)


def retried(
    call: Callable[[], T],
    ok: Callable[[T], bool],
    attempts: int = 5,
    *,
    between: Callable[[], object] | None = None,
) -> T:
    """``call()`` again (at most ``attempts`` times) until ``ok`` of its result; the last
    result. For one-shot SDK transactions over a pty on a loaded machine: the stock SDK's
    packet timeout (tens of ms) is shorter than a server's scheduling stall there.

    ``between()`` runs before each retry: pass ``lambda: drain(port)`` so the late reply
    to the attempt that timed out is not taken for the next one's (the stock SDKs take it).
    """
    result = call()
    for _ in range(attempts - 1):
        if ok(result):
            break
        if between is not None:
            between()
        result = call()
    return result


def drain(port: object, quiet: float = 0.05, most: int = 20) -> None:
    """Drop what reaches a stock SDK port until it has been quiet for ``quiet`` s (a
    bounded wait on its descriptor, at most ``most`` times): a late status packet."""
    import select

    ser = port.ser  # type: ignore[attr-defined]
    for _ in range(most):
        ser.reset_input_buffer()
        if not select.select([ser.fileno()], [], [], quiet)[0]:
            return


def joint_table(name: str = "a", **keys: object) -> dict[str, object]:
    """A ``[[joints]]`` table (XM430-W350, ID 1, ±1 rad, 2 rad/s, 5 rad/s²) with ``keys``
    added or replaced, for configs built with ``trajectory.config.parse_config``."""
    table: dict[str, object] = {
        "name": name,
        "id": 1,
        "model": "XM430-W350",
        "min": -1.0,
        "max": 1.0,
        "max_velocity": 2.0,
        "max_acceleration": 5.0,
    }
    return {**table, **keys}


def mounted_limits(
    lo: tuple[float, float], width: float, offset: float
) -> dict[str, st.SearchStrategy[Any]]:
    """Hypothesis strategies of one joint's limits and mounting, for ``@given(**...)``:
    ``lo`` (rad) within ``lo``, ``width`` (rad) in ``[0.01, width]`` (so ``max = lo +
    width``), ``offset`` (rad) within ``±offset`` and ``direction`` ±1."""
    return {
        "lo": st.floats(*lo),
        "width": st.floats(0.01, width),
        "offset": st.floats(-offset, offset),
        "direction": st.sampled_from([1, -1]),
    }


def stream_result(names: tuple[str, ...] = ("a", "b"), **fields: Any) -> StreamResult:
    """A :class:`StreamResult` of joints ``names``: 1000 cycles at 50 Hz, completed, no timing
    error, missed deadline or failure, 1 mrad RMS error (2 mrad max), with ``fields``
    replaced (a stopped run's message names joint 'a')."""
    n = len(names)
    reason = fields.get("reason", StopReason.COMPLETED)
    cycles = fields.get("cycles", 1000)
    made: dict[str, Any] = {
        "reason": reason,
        "message": "" if reason is StopReason.COMPLETED else "joint 'a' is off its path",
        "joint_names": names,
        "cycles": cycles,
        "duration": cycles / 50.0,
        "rms_error": np.full(n, 0.001),
        "max_error": np.full(n, 0.002),
        "path_margin": np.full(n, 0.1),
        "final_error": np.zeros(n),
        "period_p50": 0.0,
        "period_p99": 0.0,
        "period_max": 0.0,
        "missed_deadlines": 0,
        "overruns": 0,
        "retries": 0,
        "read_failures": 0,
        "cpu_time": 0.0,
        "rate": 50.0,
    }
    return StreamResult(**{**made, **fields})
