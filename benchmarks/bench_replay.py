"""Benchmark: ``hermite replay RUN.csv``'s pipeline on a one-hour 200 Hz run log, in memory.

Problem: a run log of 3600 s at 200 Hz (720 000 cycles) of 6 joints as ``hermite stream
--log`` writes it: a smooth reference (two sines a joint), commands one period plus a 20 ms
lookahead ahead (every 97th cycle flagged ``clamped``), measured positions lagging 10 ms.

Measured, each in a fresh child process (the peak of one run does not hide another's):

- **ours**: the replay pipeline short of the simulator, streaming the log (never held
  whole): :func:`drivers.run_log.window.scan_run_log`,
  :func:`~drivers.run_log.compare.logged_lookahead`, a
  :class:`~drivers.run_log.window.LogReference` sampled tick by tick on two channels as the
  replay's streamer does, every tick's row handed to a
  :class:`~drivers.run_log.ReplayComparer` reading the log alongside (the comparison and
  the plotted cycles), the summary table, and the thinned tracking plot (when matplotlib is
  installed).
- **anchor, numpy**: ``numpy.loadtxt`` of the numeric columns of the same CSV (the least a
  reader can hold: one float64 a cell of all 35 columns).
- **anchor, scipy**: that loadtxt plus scipy's ``CubicHermiteSpline`` over the reference
  (its ``(4, K-1, J)`` coefficients), evaluated at every cycle time in blocks.

For each: wall and CPU time of a plain run, its max RSS (``getrusage``, includes the
interpreter and the imported libraries), and the tracemalloc peak of a second run (Python
and numpy allocations after the imports, which every task makes first); then ours as a
ratio of each anchor. Target: ours' peak independent of the log's length, under 50 MB.
``--sim-seconds S [S ...]`` also runs the real ``hermite replay RUN.csv -o DIR`` through
the simulator (virtual clock) on an S-second log of each length, max RSS only (a plain
run: tracemalloc would slow the simulator several times), next to loadtxt of the same log:
an hour on the simulator takes ~20 CPU minutes.

Run: ``python benchmarks/bench_replay.py [--seconds 3600] [--sim-seconds S ...]`` (six
child runs, plus two per simulator length; ``--child ours LOG --tracemalloc`` runs one).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

RATE = 200.0
JOINTS = ("base", "shoulder", "elbow", "wrist_pitch", "wrist_roll", "gripper")
LOOKAHEAD = 0.02
ROOT = Path(__file__).resolve().parents[1]


#: Per joint, the centre of the synthetic motion (its swing is ±0.6 rad): inside
#: configs/arm6.toml's position limits (the gripper's are -0.4..1.2 rad).
CENTRE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.4])


def motion(t: np.ndarray) -> np.ndarray:
    """The synthetic reference at times ``t``, ``(M, 6)`` rad."""
    j = np.arange(len(JOINTS))
    swing = 0.4 * np.sin(0.05 * (j + 1) * t[:, None]) + 0.2 * np.cos(0.31 * t[:, None] + j)
    return CENTRE + swing


def write_log(path: Path, seconds: float) -> int:
    """Write the synthetic run log; return its cycle count."""
    n = round(seconds * RATE)
    header = ["cycle", "time", "clock", "flags", "stop"]
    for group in ("cmd", "ref", "meas", "vel", "err"):
        header += [f"{name}:{group}" for name in JOINTS]
    row = "%d,%.6f,%.6f,%s,%s," + ",".join(["%.6f"] * 30) + "\n"
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(header) + "\n")
        for a in range(0, n, 20_000):
            t = np.arange(a, min(a + 20_000, n)) / RATE
            ref, meas = motion(t), motion(t - 0.01)
            cmd = motion(t + 1 / RATE + LOOKAHEAD)
            vel = (motion(t - 0.0095) - motion(t - 0.0105)) / 0.001
            cells = np.hstack([cmd, ref, meas, vel, ref - meas])
            last = n - 1
            lines = [
                row % (a + i, t[i], 50.0 + t[i],
                       "done" if a + i == last else "clamped" if (a + i) % 97 == 0 else "",
                       "completed" if a + i == last else "", *cells[i])
                for i in range(t.size)
            ]  # fmt: skip
            f.writelines(lines)
    return n


def ours(path: Path) -> str:
    """The streaming pipeline; returns its summary line (so that nothing is optimised away)."""
    from drivers.run_log import LogRow, ReplayComparer
    from drivers.run_log.compare import logged_lookahead
    from drivers.run_log.window import LogReference, scan_run_log
    from hermite.replay import format_comparison

    scan = scan_run_log(path, JOINTS)
    lead = logged_lookahead(scan, 1 / RATE)
    reference = LogReference(scan)
    comparer = ReplayComparer(scan)
    cmd, now = reference.sampler(), reference.sampler()  # the replay's streamer, tick by tick
    zero = np.zeros(len(JOINTS))
    for i in range(scan.n_cycles):
        t = i / RATE
        p, _v, _a = cmd.state(t + 1 / RATE + lead)
        q, _v, _a = now.state(t)
        comparer.write(LogRow(i, t, t, p, q, q, zero, ()))
    comparer.close()
    summary = format_comparison(comparer.comparison())
    try:
        from drivers.run_log import plot_run

        figure = plot_run(comparer.recorded_plot(), compare={"replay": comparer.resampled()})
        figure.savefig(path.with_suffix(".png"), dpi=60)
    except ImportError:  # the plot extra is not installed
        pass
    return f"lookahead {lead:.4f} s; {summary.splitlines()[0]}"


def anchor_numpy(path: Path) -> str:
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[0, 1, 2, *range(5, 35)])
    return f"loadtxt {data.shape}"


def anchor_scipy(path: Path) -> str:
    from scipy.interpolate import CubicHermiteSpline

    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[0, 1, 2, *range(5, 35)])
    t, q = data[:, 1], data[:, 9:15]
    v = np.zeros_like(q)
    v[1:-1] = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    spline = CubicHermiteSpline(t, q, v)
    worst = max(float(np.abs(spline(t[a : a + 4096]) - q[a : a + 4096]).max())
                for a in range(0, t.size, 4096))  # fmt: skip
    return f"scipy spline over {t.size} knots, worst {worst:.1e}"


def sim_replay(path: Path) -> str:
    from hermite.__main__ import main

    out = path.parent / "report"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(
            ["replay", str(path), "-c", str(ROOT / "configs" / "arm6.toml"), "-o", str(out)]
        )
    stop = next((x for x in printed.getvalue().splitlines() if "stop: " in x), "")
    return f"hermite replay exit {code}, {stop or 'no stop line printed'}"


#: Modules imported before any measurement, the same for every task.
WARM_UP = (
    "drivers.run_log",
    "hermite.__main__",
    "hermite.replay",
    "sim.arm",
    "trajectory.plot",
    "matplotlib.pyplot",
    "scipy.interpolate",
)
TASKS = {"ours": ours, "numpy": anchor_numpy, "scipy": anchor_scipy, "sim": sim_replay}


def child(task: str, path: Path, trace_memory: bool) -> None:
    """Run one task in this process; print its figures as JSON."""
    import importlib

    for module in WARM_UP:  # imports are not the pipeline's memory: every task has them
        with contextlib.suppress(ImportError):  # the plot extra is not installed
            importlib.import_module(module)
    if trace_memory:
        tracemalloc.start()
    wall, cpu = time.perf_counter(), time.process_time()
    note = TASKS[task](path)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = tracemalloc.get_traced_memory()[1] if trace_memory else 0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    print(json.dumps({"wall": wall, "cpu": cpu, "peak": peak, "rss": rss, "note": note}))


def measure(task: str, path: Path, trace_memory: bool) -> dict[str, float | str]:
    cmd = [sys.executable, __file__, "--child", task, str(path)]
    if trace_memory:
        cmd.append("--tracemalloc")
    done = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=ROOT)
    result: dict[str, float | str] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def report(label: str, seconds: float, path: Path, tasks: list[str], traced: bool = True) -> None:
    n = round(seconds * RATE)
    print(f"{label}: {seconds:.0f} s at {RATE:.0f} Hz = {n} cycles, {len(JOINTS)} joints, "
          f"log {path.stat().st_size / 1e6:.0f} MB; load {os.getloadavg()[0]:.1f}")  # fmt: skip
    rows = {}
    for task in tasks:
        plain = measure(task, path, False)
        traced_run = measure(task, path, True) if traced else {**plain, "peak": math.nan}
        rows[task] = (plain, traced_run)
        print(f"  {task:<6} wall {plain['wall']:7.1f} s  cpu {plain['cpu']:7.1f} s  "
              f"max RSS {float(plain['rss']) / 1e6:7.1f} MB  tracemalloc peak "
              f"{float(traced_run['peak']) / 1e6:7.1f} MB = "
              f"{float(traced_run['peak']) / n:5.0f} B/cycle"
              f"  ({plain['note']})")  # fmt: skip
    for mine_name in [t for t in ("ours", "sim") if t in rows]:
        mine = rows[mine_name]
        for task in (t for t in tasks if t not in ("ours", "sim")):
            other = rows[task]
            print(f"  {mine_name} / {task}: cpu "
                  f"{float(mine[0]['cpu']) / float(other[0]['cpu']):.2f}, "
                  f"max RSS {float(mine[0]['rss']) / float(other[0]['rss']):.2f}, tracemalloc "
                  f"peak {float(mine[1]['peak']) / float(other[1]['peak']):.2f}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3600.0)
    parser.add_argument("--sim-seconds", type=float, nargs="*", default=[])
    parser.add_argument("--child", nargs=2, metavar=("TASK", "LOG"))
    parser.add_argument("--tracemalloc", action="store_true")
    args = parser.parse_args()
    if args.child:
        child(args.child[0], Path(args.child[1]), args.tracemalloc)
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.csv"
        write_log(path, args.seconds)
        report("pipeline", args.seconds, path, ["ours", "numpy", "scipy"])
        for seconds in args.sim_seconds:
            short = Path(tmp) / f"sim{seconds:g}" / "run.csv"
            short.parent.mkdir()
            write_log(short, seconds)
            label = "hermite replay with the simulator"
            report(label, seconds, short, ["sim", "numpy"], traced=False)


if __name__ == "__main__":
    main()
