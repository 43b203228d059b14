"""Benchmark: smooth replay of a recording (trajectory.fit) against point-by-point replay.

Problem: a 60 s teleoperation-like recording of the 6 joints of ``configs/arm6.toml`` at
30 Hz: per joint a sum of three sines (0.05–0.4 Hz, amplitudes giving about ±0.8 rad, within
the position limits) plus Gaussian sensor noise of 0.002 rad (about one tick of a 4096-tick
servo), from ``numpy.random.default_rng(14)``. Fitted with a tolerance of 0.005 rad against
the config's limits.

Reported: samples before and waypoints after, the worst deviation from any recorded sample
(rad, on the path), the time to fit (wall and CPU, best of 3; target <= 0.5 s; on a shared
machine the CPU time is the fairer figure), and the RMS jerk over
joints and time (exact: jerk is constant on each cubic segment) of

- point-by-point replay: a cubic through every recorded sample at its recorded time
  (Catmull–Rom tangents, the usual smooth interpolation of a waypoint stream; a linear or
  step replay is rougher still), and
- the fitted trajectory, at the same duration (its time scale is printed: 1.000 means the
  recording's timing was kept).

So that the fit time is not a figure of one problem, two recordings of another character
are fitted too (same tolerance, same report of waypoints, deviation and fit time):

- ``7 joints 60 Hz``: the 7 joints of ``configs/vx300s.toml`` for 60 s at 60 Hz, slower
  sines (0.03–0.25 Hz) and drifting noise (white noise low-passed with a 0.1 s time
  constant, 0.002 rad, plus 0.0005 rad white), seed 15: more samples per segment.
- ``pick and place``: ``configs/arm6.toml`` for 60 s at 30 Hz, ten 3 s holds at random
  poses joined by 3 s smoothstep moves, white noise 0.002 rad, seed 16: dwell segments.

Run: ``python benchmarks/bench_fit.py``
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

import trajectory as tj
from trajectory.config import load_config
from trajectory.fit import RecordingFit, fit_recording

ROOT = Path(__file__).resolve().parents[1]
RATE = 30.0
DURATION = 60.0
NOISE = 0.002
TOLERANCE = 0.005


def recording(n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(14)
    t = np.arange(0.0, DURATION, 1.0 / RATE)
    freq = rng.uniform(0.05, 0.4, (3, n_joints))
    amp = rng.uniform(0.15, 0.3, (3, n_joints))
    phase = rng.uniform(0.0, 2 * np.pi, (3, n_joints))
    clean = sum(amp[i] * np.sin(2 * np.pi * freq[i] * t[:, None] + phase[i]) for i in range(3))
    return t, clean + rng.normal(0.0, NOISE, clean.shape)


def drifting_7j(n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """60 s at 60 Hz: slow sines with drifting sensor noise (see the module docstring)."""
    rng = np.random.default_rng(15)
    t = np.arange(0.0, DURATION, 1.0 / 60.0)
    freq = rng.uniform(0.03, 0.25, (3, n_joints))
    amp = rng.uniform(0.1, 0.25, (3, n_joints))
    phase = rng.uniform(0.0, 2 * np.pi, (3, n_joints))
    clean = sum(amp[i] * np.sin(2 * np.pi * freq[i] * t[:, None] + phase[i]) for i in range(3))
    white = rng.normal(0.0, 1.0, clean.shape)
    drift = np.zeros_like(white)
    for k in range(1, t.size):  # first-order low-pass, time constant 0.1 s
        drift[k] = np.exp(-1.0 / 6.0) * drift[k - 1] + white[k]
    drift *= NOISE / drift.std()
    return t, clean + drift + rng.normal(0.0, 0.0005, clean.shape)


def pick_and_place(n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """60 s at 30 Hz: 3 s holds joined by 3 s smoothstep moves, white noise."""
    rng = np.random.default_rng(16)
    t = np.arange(0.0, DURATION, 1.0 / RATE)
    poses = rng.uniform(-0.6, 0.6, (11, n_joints))
    cycle, phase = np.divmod(t, 6.0)
    u = np.clip(phase - 3.0, 0.0, 3.0)[:, None] / 3.0  # 0 while holding, then 0 -> 1
    start, end = poses[cycle.astype(int)], poses[cycle.astype(int) + 1]
    clean = start + (end - start) * u * u * (3 - 2 * u)
    return t, clean + rng.normal(0.0, NOISE, clean.shape)


def timed_fit(
    t: np.ndarray, y: np.ndarray, limits: tj.JointLimits, names: tuple[str, ...]
) -> tuple[RecordingFit, float, float]:
    """The fit and its wall and CPU time, s, best of 3."""
    best = cpu = float("inf")
    fits = []
    for _ in range(3):
        start, start_cpu = time.perf_counter(), time.process_time()
        fits.append(fit_recording(t, y, TOLERANCE, limits, joint_names=names))
        best = min(best, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return fits[-1], best, cpu


def other_recordings() -> None:
    """The fit of the two recordings of another character (see the module docstring)."""
    for label, config_name, make in (
        ("7 joints 60 Hz", "vx300s.toml", drifting_7j),
        ("pick and place", "arm6.toml", pick_and_place),
    ):
        config = load_config(ROOT / "configs" / config_name)
        limits = config.limits
        t, y = make(config.n_joints)
        y = y + (limits.lower + limits.upper) / 2
        fit, best, cpu = timed_fit(t, y, limits, config.joint_names)
        ok = tj.check(fit.trajectory, limits).ok
        print(f"{label:<16} {fit.n_samples} samples -> {fit.knots.size} waypoints "
              f"({fit.reduction:.1f}x fewer), worst deviation {fit.worst_deviation:.5f} rad, "
              f"fit {best:.3f} s wall, {cpu:.3f} s CPU, limits {'OK' if ok else 'VIOLATED'}, "
              f"scale {fit.time_scale:.3f}")  # fmt: skip


def jerk_rms(traj: tj.CubicHermite) -> float:
    """RMS over joints and time of the (per-segment constant) jerk, rad/s³."""
    durations = np.diff(traj.times)
    keep = durations > 0
    mid = traj.times[:-1][keep] + durations[keep] / 2
    jerk = traj.jerk(mid)  # (segments, joints)
    return float(
        np.sqrt((jerk**2 * durations[keep][:, None]).sum() / (traj.duration * jerk.shape[1]))
    )


def main() -> None:
    config = load_config(ROOT / "configs" / "arm6.toml")
    limits = config.limits
    # the gripper's range is [-0.4, 1.2]: centre the recording in every joint's range
    t, y = recording(config.n_joints)
    y = y + (limits.lower + limits.upper) / 2

    fit, best, cpu = timed_fit(t, y, limits, config.joint_names)
    ours = fit.trajectory
    report = tj.check(ours, limits)

    velocities = tj.tangents(t, y, "catmull-rom")
    replay = tj.CubicHermite(t, y, velocities, joint_names=config.joint_names)
    replay_report = tj.check(replay, limits)
    # our trajectory at the replay's duration (the same motion if the timing was kept)
    scale = replay.duration / ours.duration
    same = tj.CubicHermite(
        ours.start_time + (ours.times - ours.start_time) * scale,
        ours.positions,
        np.asarray(ours.velocities) / scale,
        joint_names=ours.joint_names,
    )

    print(f"recording        {DURATION:.0f} s, {config.n_joints} joints, {RATE:.0f} Hz, "
          f"noise {NOISE} rad (seed 14), tolerance {TOLERANCE} rad")  # fmt: skip
    print(f"waypoints        {fit.n_samples} samples -> {fit.knots.size} waypoints "
          f"({fit.reduction:.1f}x fewer)")  # fmt: skip
    print(f"worst deviation  {fit.worst_deviation:.5f} rad (per joint: "
          + ", ".join(f"{d:.4f}" for d in fit.deviation) + ")")  # fmt: skip
    load = os.getloadavg()[0]
    print(f"fit time         {best:.3f} s wall, {cpu:.3f} s CPU, best of 3 (target <= 0.5 s; "
          f"load {load:.1f})")  # fmt: skip
    print(f"timing           uniform scale {fit.time_scale:.3f}, {fit.stretched} segment(s) "
          f"of adjacent samples lengthened alone: {t[-1] - t[0]:.3f} s recorded -> "
          f"{ours.duration:.3f} s")  # fmt: skip
    print(f"limits           fitted: {'OK' if report.ok else 'VIOLATED'} (worst "
          f"{report.worst().quantity.value} {report.worst().ratio:.3f}); point-by-point: "
          f"{'OK' if replay_report.ok else 'VIOLATED'} (worst "
          f"{replay_report.worst().quantity.value} {replay_report.worst().ratio:.3f})")  # fmt: skip
    print(f"jerk RMS         point-by-point {jerk_rms(replay):.2f} rad/s³, fitted "
          f"{jerk_rms(same):.3f} rad/s³ at the same {replay.duration:.2f} s "
          f"({jerk_rms(replay) / jerk_rms(same):.0f}x smoother)")  # fmt: skip
    other_recordings()


if __name__ == "__main__":
    main()
