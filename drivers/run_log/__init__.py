"""The run log: one row per streamer cycle, as a CSV file or in memory, and its analysis.

The streamer hands every cycle to its sinks as one :class:`LogRow`; :class:`RunLogWriter`
writes it to CSV (flushed per row, append-only, so the file is complete up to the last
cycle even when the process dies) and :class:`TraceRecorder` keeps it in memory. Both give
the same :class:`RunTrace`: the recorder at once, :func:`read_run_log` from the file. The
CSV columns are::

    cycle, time, clock, flags, stop, <joint>:cmd..., <joint>:ref..., <joint>:meas...,
    <joint>:vel..., <joint>:err...

(``err = ref - meas``; empty cells where a cycle had no reading; ``flags`` is
``;``-separated, e.g. ``stopping;read_failed``; the last row's ``stop`` is the stop reason).
A cycle belongs to a controlled stop when its flags hold ``stopping``: that flag is the one
fact both sides read.

The comparisons ``hermite replay RUN.csv`` reports live here too:
:func:`reference_trajectory` (the reference a run played, as a trajectory),
:func:`recorded_lookahead` and :func:`compare_traces` (or, while a replay runs, the sink
:class:`ReplayComparer`); :func:`plot_run` draws a trace (matplotlib, the ``plot`` extra,
imported only there).

Memory: a trace is numpy columns plus one small integer a cycle for its flags
(:class:`FlagColumn`). A log too long to hold is read in chunks (:func:`iter_chunks`);
``hermite replay RUN.csv`` never holds it whole (:mod:`drivers.run_log.window`: a scan, the
reference from a window of knots, the comparison reading the log alongside the replay), so
its memory does not depend on the log's length.

Examples
--------
>>> import io, numpy as np
>>> log = io.StringIO(
...     "cycle,time,clock,flags,stop,a:cmd,a:ref,a:meas,a:vel,a:err\\n"
...     "0,0.000000,5.0,,,0.010000,0.000000,0.000000,0.000000,0.000000\\n"
...     "1,0.010000,5.01,read_failed,,0.020000,0.010000,,,\\n"
...     "2,0.020000,5.02,stopping;done,interrupted,0.020000,0.020000,0.018000,0.1,0.002\\n")
>>> trace = read_run_log(log)
>>> trace.joint_names, trace.n_cycles, trace.stop_reason
(('a',), 3, 'interrupted')
>>> trace.measured[:, 0]
array([0.   ,   nan, 0.018])
>>> trace.stopping
array([False, False,  True])
"""

from __future__ import annotations

from drivers.run_log.chunks import LogChunk, is_run_log, iter_chunks, read_run_log
from drivers.run_log.compare import (
    ReplayComparer,
    TraceComparison,
    compare_traces,
    plot_cycles,
    plot_run,
    recorded_lookahead,
    reference_trajectory,
)
from drivers.run_log.rows import LogRow, LogSink, LogWriteFailed, RunLogWriter, TraceRecorder
from drivers.run_log.trace import FlagColumn, RunLogError, RunTrace

__all__ = [
    "FlagColumn",
    "LogChunk",
    "LogRow",
    "LogSink",
    "LogWriteFailed",
    "ReplayComparer",
    "RunLogError",
    "RunLogWriter",
    "RunTrace",
    "TraceComparison",
    "TraceRecorder",
    "compare_traces",
    "is_run_log",
    "iter_chunks",
    "plot_cycles",
    "plot_run",
    "read_run_log",
    "recorded_lookahead",
    "reference_trajectory",
]
