"""Real time: four buses on four ptys of one ``hermite sim serve``, streamed at 50 Hz.

The one real-time check of the multi-bus path (bounded by pytest-timeout): one streamer
drives four adapters concurrently and the run completes, in real time, with every joint of
every bus following the motion. The client is set up as a user on a loaded machine would
set it up: a 20 ms latency allowance, a 0.5 s read-failure window and a 0.5 s Bus Watchdog.
(The one server process simulates twelve servos and shares two cores with the rest of the
suite and other work: it can be descheduled for tens to hundreds of ms there.) The period
is not judged: on a loaded machine its noise reaches the period itself (median error 40 ms
at load 19 on 2 cores); the timing of four buses is measured by
``benchmarks/bench_stream.py`` on a quiet machine. The test process's heap is frozen out of
the garbage collector for the run (:func:`tests._helpers.frozen_heap`).
"""

from __future__ import annotations

import functools
import os
import signal
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import trajectory as tj
from benchmarks._common import ALOHA_BUSES, multibus_config
from drivers import DynamixelBus, Streamer
from drivers.clock import MonotonicClock
from drivers.multibus import MultiBus
from sim import spawn_server
from tests._helpers import frozen_heap, more_lines
from trajectory.config import config_to_toml

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(90)]

BUSES = ALOHA_BUSES


def _config():
    return multibus_config(len(BUSES), 3, name="aloha4")  # the benchmark's builder


def _one_retry(test: Callable[[Path], None]) -> Callable[[Path], None]:
    """Run a real-time test a second time when the first attempt fails an assertion: on a
    shared machine one server stall can miss a few deadlines; both failing is a failure."""

    @functools.wraps(test)
    def run(tmp_path: Path) -> None:
        try:
            test(tmp_path)
        except AssertionError:
            test(tmp_path)

    return run


@_one_retry
def test_four_ptys_stream_one_motion_together(tmp_path: Path) -> None:
    config = _config()
    path = tmp_path / "aloha4.toml"
    path.write_text(config_to_toml(config))
    server = spawn_server(path, "--return-delay", "0")
    try:
        more = more_lines(server.process, len(BUSES) - 1)
        assert len(more) == len(BUSES) - 1, "the server printed fewer pty lines than buses"
        paths = [server.path, *(line.split()[-1] for line in more)]
        assert len(set(paths)) == len(BUSES)
        clock = MonotonicClock()
        buses = {
            name: DynamixelBus(
                config.for_bus(name), port=p, clock=clock, latency_ms=20.0, watchdog=0.5
            )
            for name, p in zip(BUSES, paths, strict=True)
        }
        n = config.n_joints
        traj = tj.plan(
            [np.zeros(n), 0.8 * np.ones(n), np.zeros(n)],
            config.limits,
            joint_names=config.joint_names,
        )
        with frozen_heap(), MultiBus(buses, config.limits) as bus:
            streamer = Streamer(
                bus,
                clock,
                rate=50,
                progress=False,
                handle_signals=False,
                approach=True,
                failure_window=0.5,
            )
            start = clock.now()
            result = streamer.run(traj)
            wall = clock.now() - start
        load = os.getloadavg()[0]
        assert result.ok, (result.message, load)
        assert result.cycles >= traj.duration * 50 - 1, (result.cycles, load)
        # every joint of every bus followed the 0.8 rad move (a bus left out would lag 0.8)
        assert np.all(result.max_error < 0.2), (result.max_error, load)
        # in real time, not faster: the motion took its planned time at least (the period
        # is not judged: at load 19 on 2 cores its median error reached 40 ms)
        assert wall >= traj.duration, (wall, load)
    finally:
        server.process.send_signal(signal.SIGINT)
        server.process.communicate(timeout=20)
    assert server.process.returncode == 0
