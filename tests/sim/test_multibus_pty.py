"""Real time: four buses on four ptys of one ``hermite sim serve``, streamed at 50 Hz.

The one real-time check of the multi-bus path (bounded by pytest-timeout): the period
holds with four adapters driven concurrently by one streamer. The client's latency
allowance is 4 ms (not the 1 ms of a tuned adapter): the server shares the machine with
the rest of the suite. On a loaded machine (more runnable processes than cores) the
allowances — latency, the read-failure window, late wake-ups, the period error — grow
with the measured load per core: the server can be descheduled for tens of ms there.
"""

from __future__ import annotations

import functools
import os
import select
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
def test_four_ptys_stream_together_and_the_period_holds(tmp_path: Path) -> None:
    config = _config()
    path = tmp_path / "aloha4.toml"
    path.write_text(config_to_toml(config))
    server = spawn_server(path, "--return-delay", "0")
    try:
        assert server.process.stdout is not None
        paths = [server.path]
        while len(paths) < len(BUSES):
            ready, _, _ = select.select([server.process.stdout], [], [], 20.0)
            assert ready, "the server printed fewer pty lines than buses"
            paths.append(server.process.stdout.readline().split()[-1])
        assert len(set(paths)) == len(BUSES)
        clock = MonotonicClock()
        load = max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
        buses = {
            name: DynamixelBus(config.for_bus(name), port=p, clock=clock, latency_ms=4.0 * load)
            for name, p in zip(BUSES, paths, strict=True)
        }
        n = config.n_joints
        traj = tj.plan(
            [np.zeros(n), 0.8 * np.ones(n), np.zeros(n)],
            config.limits,
            joint_names=config.joint_names,
        )
        with MultiBus(buses, config.limits) as bus:
            streamer = Streamer(
                bus,
                clock,
                rate=50,
                progress=False,
                handle_signals=False,
                approach=True,
                # what this test judges is the period; the 50 ms default failure window is
                # tested on virtual time. Here the four chains share one server process on a
                # shared machine, which can be descheduled for tens of ms (as in
                # benchmarks/bench_stream.py): a gap that long is not what is measured.
                failure_window=0.25 * load,
            )
            result = streamer.run(traj)
        assert result.ok, (result.message, load)
        # the machine running the suite is shared: allow a late wake-up in 30 cycles, but
        # the typical period error must stay far below the 20 ms period
        assert result.missed_deadlines <= max(1, result.cycles // 30) * load, load
        assert result.period_p50 < 0.002 * load, load
    finally:
        server.process.send_signal(signal.SIGINT)
        server.process.communicate(timeout=20)
    assert server.process.returncode == 0
