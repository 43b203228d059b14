"""Benchmark: CubicHermite evaluation against scipy's CubicHermiteSpline, in one run.

Workload (../shared/reference/anchors.md): 6 joints, 1000 segments, 10⁶ sample times,
position + velocity; sorted times, the same times in random order, and per-tick sampling
(our ``sampler().state(t)``, position + velocity + acceleration, against one scalar scipy
call for position only). Each figure is printed beside scipy's, measured in the same run,
as a ratio (< 1: we are faster). Targets: vectorized ratio <= 1.0, per tick <= 5 µs.

Run: ``python benchmarks/bench_eval.py`` (about 15 s).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from trajectory import CubicHermite

N_JOINTS = 6
N_SEGMENTS = 1000
N_SAMPLES = 1_000_000
N_TICKS = 20_000


def best_of(fn: Callable[[], object], repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def per_call(fn: Callable[[float], object], ticks: list[float], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for t in ticks:
            fn(t)
        best = min(best, (time.perf_counter() - start) / len(ticks))
    return best


def main() -> None:
    rng = np.random.default_rng(0)
    times = np.concatenate(([0.0], np.cumsum(rng.uniform(0.05, 0.15, N_SEGMENTS))))
    positions = rng.uniform(-2.0, 2.0, (N_SEGMENTS + 1, N_JOINTS))
    velocities = rng.uniform(-1.0, 1.0, (N_SEGMENTS + 1, N_JOINTS))
    ours = CubicHermite(times, positions, velocities)
    ref = CubicHermiteSpline(times, positions, velocities)
    sorted_t = np.sort(rng.uniform(times[0], times[-1], N_SAMPLES))
    random_t = rng.permutation(sorted_t)

    err = max(
        float(np.abs(ours.position(random_t[:10_000]) - ref(random_t[:10_000])).max()),
        float(np.abs(ours.velocity(random_t[:10_000]) - ref(random_t[:10_000], 1)).max()),
    )
    print(
        f"{N_JOINTS} joints, {N_SEGMENTS} segments, {N_SAMPLES:.0e} samples; "
        f"max |ours - scipy| = {err:.1e}"
    )
    print(f"{'case':<34} {'ours':>12} {'scipy':>12} {'ratio':>7}")

    for label, t in (
        ("sorted, position + velocity", sorted_t),
        ("random order, position + velocity", random_t),
    ):
        mine = best_of(lambda t=t: (ours.position(t), ours.velocity(t)))
        theirs = best_of(lambda t=t: (ref(t), ref(t, 1)))
        print(
            f"{label:<34} {mine * 1e3:9.1f} ms {theirs * 1e3:9.1f} ms {mine / theirs:7.3f}"
            f"   ({mine / N_SAMPLES * 1e9:.0f} vs {theirs / N_SAMPLES * 1e9:.0f} ns/sample)"
        )
    fused = best_of(lambda: ours.state(sorted_t))
    theirs = best_of(lambda: (ref(sorted_t), ref(sorted_t, 1), ref(sorted_t, 2)))
    print(
        f"{'sorted, state() p+v+a fused':<34} {fused * 1e3:9.1f} ms {theirs * 1e3:9.1f} ms "
        f"{fused / theirs:7.3f}   (scipy: 3 calls)"
    )

    ticks = np.linspace(times[0], times[-1], N_TICKS).tolist()

    mine_state = per_call(ours.sampler().state, ticks)
    mine_pos = per_call(ours.sampler().position, ticks)
    theirs_tick = per_call(ref, ticks[:5000])
    print(
        f"{'per tick: sampler.state (p, v, a)':<34} {mine_state * 1e6:9.2f} µs "
        f"{theirs_tick * 1e6:9.2f} µs {mine_state / theirs_tick:7.3f}   (scipy: scalar p)"
    )
    print(
        f"{'per tick: sampler.position':<34} {mine_pos * 1e6:9.2f} µs "
        f"{theirs_tick * 1e6:9.2f} µs {mine_pos / theirs_tick:7.3f}"
    )
    print("targets: vectorized ratio <= 1.0; per tick <= 5 µs")


if __name__ == "__main__":
    main()
