"""Mutation testing of the safety- and optimality-critical modules, one module at a time.

Run from the repository root with the dev extra installed (not in CI: it takes minutes per
module on a 2-core machine)::

    nice -n 10 python tools/mutation.py                  # every module, default budgets
    nice -n 10 python tools/mutation.py limits hermite   # some modules
    python tools/mutation.py --report-only               # the report of the last runs
    nice -n 10 python tools/mutation.py --survivors protocol  # re-test the last survivors

Rules:

- Each module has its own source files, its own test selection (the test files that aim at
  it, so a mutant costs seconds, not the whole suite) and its own time budget in seconds of
  wall time. When the budget is spent the run is interrupted; the mutants not reached are
  reported as ``not checked`` and left out of the score, never counted as killed.
- Each module runs mutmut in its own copy, ``mutants/<module>/`` (gitignored). The copy keeps
  mutmut's cache: a second run re-tests the mutants whose function changed or whose tests
  changed (after an edit of a test file that covers the module, most of them). After an
  interrupted run that left it inconsistent, remove the copy (``rm -r mutants/<module>``).
- mutmut maps every test of the selection to the functions it calls, and runs a mutant
  against only the tests that call the mutated function.
- Score = (killed + timeout) / (killed + timeout + survived + no tests). A timeout is a
  detected mutant (the mutant made the tests loop); ``no tests`` means no selected test
  calls the function, which is a survivor.
- The report lists every survivor as ``file:line`` with the mutated line of the diff. The
  disposition of each (equivalent, or the test that kills it) lives in
  ``benchmarks/results/mutation.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import os
import signal
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Module:
    """One unit of the mutation run.

    Attributes
    ----------
    files : tuple of str
        Source files to mutate, relative to the root (fnmatch patterns allowed).
    tests : tuple of str
        Test files that aim at these sources, relative to the root (glob patterns allowed,
        so that a new ``test_<module>_mutants.py`` joins the selection on its own).
    budget_s : int
        Wall-time budget of the run, in seconds, mutant generation and stats included.
    deselect : tuple of str
        Test node IDs of the selection to leave out (slow ones whose checks other tests of
        the selection make too).
    """

    files: tuple[str, ...]
    tests: tuple[str, ...]
    budget_s: int
    deselect: tuple[str, ...] = ()


MODULES: dict[str, Module] = {
    "limits": Module(
        ("trajectory/limits.py",),
        ("tests/trajectory/test_limits*.py", "tests/trajectory/test_errors_math.py"),
        900,
    ),
    "hermite": Module(
        ("trajectory/hermite.py", "trajectory/hermite_basis.py", "trajectory/hermite_compact.py"),
        ("tests/trajectory/test_hermite*.py", "tests/trajectory/test_motion_contract*.py"),
        # all 1220 mutants with one child at nice 19 beside six other helpers
        5100,
    ),
    # knots-mode time scaling: the knot-time NLP, its barrier solver and their shared
    # element tables and banded solve; the 200-case sweep and the two slowest oracle
    # tests (7-14 s a pass; the mid-size IPOPT comparisons check the same optimum) are left
    # out. 3849 mutants at ~4 a minute under load: run it as `--sample 16` (about an hour)
    "knots": Module(
        (
            "trajectory/retime/knots.py",
            "trajectory/retime/knots_nlp.py",
            "trajectory/retime/knots_ipm.py",
            "trajectory/retime/elements.py",
            "trajectory/retime/banded.py",
        ),
        (
            "tests/trajectory/test_retime_knots*.py",
            "tests/trajectory/test_banded.py",
        ),
        3600,
        deselect=(
            "tests/trajectory/test_retime_knots.py::test_robustness_200_seeded_cases",
            "tests/trajectory/test_retime_knots_barrier.py::test_barrier_reaches_ipopts_optimum",
            "tests/trajectory/test_retime_knots_optimality.py::"
            "test_barrier_converges_to_ipopts_optimum_on_300_waypoints",
        ),
    ),
    "run_log": Module(
        ("drivers/run_log/*",),
        ("tests/drivers/test_run_log*.py",),
        3800,
        # a 10^6-row memory test (minutes per pass); the windowed-reference and chunk
        # tests of the same file check the same answers
        deselect=(
            "tests/drivers/test_run_log_stream.py::"
            "test_the_streaming_pipelines_memory_does_not_grow_with_the_log",
        ),
    ),
    # the path-mode rows and exact check, and the uniform stretch (reach.py is retime_path's);
    # the 200-case seeded sweeps are left out as in retime_path
    "retime": Module(
        (
            "trajectory/retime/rows.py",
            "trajectory/retime/exact.py",
            "trajectory/retime/stretch.py",
        ),
        (
            "tests/trajectory/test_retime_path*.py",
            "tests/trajectory/test_retime_reach*.py",
            "tests/trajectory/test_retime_optimality.py",
            "tests/trajectory/test_retime_stretch*.py",
            "tests/trajectory/test_retime_rows*.py",
            "tests/trajectory/test_retime_exact*.py",
            "tests/trajectory/test_retime_knots.py",
        ),
        2400,
        deselect=(
            "tests/trajectory/test_retime_path.py::test_robustness_200_seeded_cases",
            "tests/trajectory/test_retime_path.py::test_adaptive_grid_robustness_200_seeded_cases",
            "tests/trajectory/test_retime_knots.py::test_robustness_200_seeded_cases",
        ),
    ),
    "retime_path": Module(
        (
            "trajectory/retime/reach.py",
            "trajectory/retime/path.py",
            "trajectory/retime/grid.py",
        ),
        (
            "tests/trajectory/test_retime_path*.py",
            "tests/trajectory/test_retime_reach*.py",
            "tests/trajectory/test_retime_optimality.py",
        ),
        2400,
        deselect=(
            "tests/trajectory/test_retime_path.py::test_robustness_200_seeded_cases",
            "tests/trajectory/test_retime_path.py::test_adaptive_grid_robustness_200_seeded_cases",
        ),
    ),
    "sim_instructions": Module(
        ("sim/dynamixel/instructions.py", "sim/dynamixel/registers.py"),
        (
            "tests/sim/test_conformance*.py",
            "tests/sim/test_faults.py",
            "tests/sim/test_chain.py",
            "tests/drivers/test_dynamixel_bus.py",
            "tests/sim/test_dynamixel*_mutants.py",
        ),
        1800,
    ),
    "streamer": Module(
        ("drivers/streamer.py", "drivers/_run.py"),
        ("tests/drivers/test_streamer*.py",),
        900,
    ),
    # the streamer's own code with the fast virtual-clock tests only (no simulated chain;
    # the two property tests, 70 % of the selection's time, are left out)
    "streamer_core": Module(
        ("drivers/streamer.py", "drivers/stream_checks.py"),
        (
            "tests/drivers/test_streamer_logic.py",
            "tests/drivers/test_streamer_replace.py",
            "tests/drivers/test_streamer_shutdown.py",
            "tests/drivers/test_streamer*_mutants.py",
        ),
        3600,
        deselect=(
            "tests/drivers/test_streamer_replace.py::test_property_replace_stays_within_the_limits",
            "tests/drivers/test_streamer_logic.py::test_property_no_setpoint_leaves_the_limits",
        ),
    ),
    # the run state machine behind the streamer, with streamer_core's selection
    "streamer_run": Module(
        ("drivers/_run.py",),
        (
            "tests/drivers/test_streamer_logic.py",
            "tests/drivers/test_streamer_shutdown.py",
            "tests/drivers/test_streamer*_mutants.py",
        ),
        3600,
        deselect=(
            "tests/drivers/test_streamer_logic.py::test_property_replace_stays_within_the_limits",
            "tests/drivers/test_streamer_logic.py::test_property_no_setpoint_leaves_the_limits",
        ),
    ),
    "protocol": Module(
        ("drivers/dynamixel/protocol.py",),
        (
            "tests/drivers/test_dynamixel_protocol*.py",
            "tests/drivers/test_dynamixel_bus.py",
            "tests/drivers/test_dynamixel_fastpath.py",  # the fast-path codec's own tests
        ),
        900,
    ),
    "feetech_protocol": Module(
        ("drivers/feetech/protocol.py",),
        ("tests/drivers/feetech/test_feetech_protocol*.py",),
        900,
    ),
    # the simulated Feetech servo: its memory, instruction set and device model
    "sim_feetech": Module(
        ("sim/feetech/servo.py", "sim/feetech/instructions.py", "sim/feetech/memory.py"),
        (
            "tests/sim/test_feetech_conformance.py",
            "tests/sim/test_feetech_memory.py",
            "tests/sim/test_sim_trace_golden.py",
            "tests/sim/test_feetech*_mutants.py",
        ),
        3600,
    ),
    # the simulated Dynamixel servo: its control table memory and control loop (the
    # instruction set and register rules are sim_instructions')
    "sim_dynamixel": Module(
        ("sim/dynamixel/servo.py", "sim/dynamixel/motion.py"),
        (
            "tests/sim/test_conformance*.py",
            "tests/sim/test_chain*.py",
            "tests/sim/test_faults*.py",
            "tests/sim/test_sim_trace_golden.py",
            "tests/sim/test_dynamixel*.py",
            "tests/sim/test_dynamics.py",  # the control loop in every mode, reverse, time-based
            "tests/drivers/test_servo_modes.py",  # current-based position (a gripper)
        ),
        3000,
    ),
}

KILLED = ("killed", "timeout")
#: Time the worker gets past its budget to finish the mutants in flight, s.
_GRACE_S = 180
SURVIVED = ("survived", "no tests")


def _mutants_dir(name: str) -> Path:
    return Path("mutants") / name


def _configure(name: str) -> None:
    """Point mutmut's configuration at one module (before mutmut's CLI module is imported)."""
    from mutmut import configuration

    module = MODULES[name]
    base = configuration._load_config()
    tests = sorted({t for pattern in module.tests for t in glob.glob(pattern)})
    if not tests:
        raise SystemExit(f"module {name}: no test file matches {module.tests}")
    mutants_dir = _mutants_dir(name)
    configuration._config = dataclasses.replace(
        base,
        only_mutate=list(module.files),
        pytest_add_cli_args_test_selection=tests,
        pytest_add_cli_args=[
            *base.pytest_add_cli_args,
            *(arg for node in module.deselect for arg in ("--deselect", node)),
        ],
        mutants_dir=mutants_dir,
        resolved_mutated_source_paths=[
            (ROOT / mutants_dir / p).resolve() for p in base.source_paths
        ],
        log_file_path=str(mutants_dir / "mutmut-debug.log"),
    )


def _keep_selection_baseline(name: str) -> None:
    """Let test files join a module's selection without a full re-run.

    mutmut fingerprints the expanded list of test files; any new file (a new
    ``test_*_mutants.py``) would reset every verdict. The list the verdicts were made with
    is kept in ``mutants/<module>/selection.json``; while the current list only adds files
    to it, mutmut is shown that list's fingerprint, so it treats the new files' tests as new
    tests (their stats are collected, and the survivors of the functions they cover are
    re-tested, as mutmut does for new tests). A removed file starts a new baseline.
    """
    import json

    from mutmut import configuration

    cfg = configuration._config
    assert cfg is not None
    path = _mutants_dir(name) / "selection.json"
    current = list(cfg.pytest_add_cli_args_test_selection)
    try:
        baseline = json.loads(path.read_text())
    except (OSError, ValueError):
        baseline = None
    if not isinstance(baseline, list) or not set(baseline) <= set(current):
        baseline = current
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(baseline))
    fingerprint = type(cfg).config_fingerprint
    shown = dataclasses.replace(cfg, pytest_add_cli_args_test_selection=baseline)

    def baseline_fingerprint(self: Any) -> dict[str, str]:
        out = dict(fingerprint(self))
        out["test_selection"] = fingerprint(shown)["test_selection"]
        return out

    type(cfg).config_fingerprint = baseline_fingerprint  # type: ignore[method-assign]


def _atomic_saves() -> None:
    """Make mutmut write its verdict files whole or not at all (a kill cannot tear one)."""
    from mutmut.mutation.data import SourceFileMutationData

    write = SourceFileMutationData.save

    def save(self: SourceFileMutationData) -> None:
        final = self.meta_path
        self.meta_path = final.with_name(final.name + ".tmp")
        try:
            write(self)
        finally:
            self.meta_path = final
        os.replace(final.with_name(final.name + ".tmp"), final)

    SourceFileMutationData.save = save  # type: ignore[method-assign]


def _worker(
    name: str, max_children: int, deadline: float, sample: int = 1, survivors: bool = False
) -> None:
    """Run mutmut on one module; past ``deadline`` (time.monotonic) submit no more mutants.

    With ``sample > 1`` only the mutants :func:`in_sample` are run (the others stay
    "not checked"). With ``survivors``, only the survivors of the last run are re-tested, for
    use after tests were *added* (none edited or removed: then a killed mutant stays killed).
    mutmut drops the verdicts of every mutant whose tests changed; the ones it did not
    re-test get their verdict of the last run back.

    At the deadline the next submission raises KeyboardInterrupt in mutmut's main loop, as
    ^C would: mutmut stops its workers (the mutants in flight get no verdict, they stay
    "not checked") and returns with every verdict so far saved.
    """
    names = tuple(s.key for s in _collect(name)[1]) if survivors else ()
    if survivors and not names:
        return
    before = _verdicts() if survivors else {}
    _configure(name)
    _keep_selection_baseline(name)
    _atomic_saves()
    import mutmut.__main__ as cli

    make_runner = cli.get_mutant_runner

    def runner_with_deadline(n: int) -> Any:
        runner = make_runner(n)
        submit = runner.submit

        def submit_before_deadline(*args: Any, **kwargs: Any) -> Any:
            if time.monotonic() > deadline:
                raise KeyboardInterrupt
            return submit(*args, **kwargs)

        runner.submit = submit_before_deadline  # type: ignore[method-assign]
        return runner

    cli.get_mutant_runner = runner_with_deadline  # type: ignore[assignment]
    if sample > 1:
        collect = cli.collect_source_file_mutation_data

        def collect_sample(*, mutant_names: Any) -> Any:
            mutants, by_path = collect(mutant_names=mutant_names)
            return [m for m in mutants if in_sample(m[1], sample)], by_path

        cli.collect_source_file_mutation_data = collect_sample
    try:
        cli._run(names, max_children)
    finally:
        if survivors:
            _restore_verdicts(before, set(names))


def _verdicts() -> dict[Path, dict[str, int | None]]:
    """Exit code per mutant key, per mutated file, of the configured module's last run."""
    from mutmut.mutation.data import SourceFileMutationData
    from mutmut.utils.file_utils import walk_mutatable_files

    out: dict[Path, dict[str, int | None]] = {}
    for path in walk_mutatable_files():
        data = SourceFileMutationData(path=path)
        data.load()
        out[path] = dict(data.exit_code_by_key)
    return out


def _restore_verdicts(before: dict[Path, dict[str, int | None]], rerun: set[str]) -> None:
    """Give the mutants outside ``rerun`` that now have no verdict their verdict of before."""
    from mutmut.mutation.data import SourceFileMutationData

    for path, codes in before.items():
        data = SourceFileMutationData(path=path)
        data.load()
        lost = {
            key: code
            for key, code in codes.items()
            if key not in rerun and code is not None and data.exit_code_by_key.get(key) is None
        }
        if lost:
            data.exit_code_by_key.update(lost)
            data.save()


def in_sample(key: str, sample: int) -> bool:
    """Whether mutant ``key`` is in the 1-in-``sample`` sample (a fixed hash of its name, so
    the same mutants on every run and machine)."""
    return zlib.crc32(key.encode()) % sample == 0


def _run_module(name: str, max_children: int, sample: int = 1, survivors: bool = False) -> float:
    """Run one module in a child process within its budget; return the wall time in s."""
    budget = MODULES[name].budget_s
    deadline = time.monotonic() + budget  # CLOCK_MONOTONIC: the same clock in the child
    cmd = [sys.executable, __file__, "--worker", name, "--max-children", str(max_children)]
    cmd += ["--deadline", repr(deadline), "--sample", str(sample)]
    cmd += ["--survivors"] if survivors else []
    print(f"== {name}: budget {budget} s, tests {MODULES[name].tests}", flush=True)
    start = time.monotonic()
    log = (ROOT / _mutants_dir(name)).with_suffix(".log")
    log.parent.mkdir(exist_ok=True)
    with log.open("w") as out:
        proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
        try:
            proc.wait(timeout=budget + _GRACE_S)
        except subprocess.TimeoutExpired:
            # The worker stops itself at the deadline; this is the backstop. Verdict files
            # are written atomically, so a kill loses only the mutants in flight.
            print(f"   {name} overran its budget by {_GRACE_S} s, killing it", flush=True)
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    elapsed = time.monotonic() - start
    print(f"   {name}: exit {proc.returncode} after {elapsed:.0f} s (log {log.relative_to(ROOT)})")
    return elapsed


@dataclass
class Survivor:
    """One mutant the tests did not kill."""

    key: str
    location: str
    status: str
    change: str


def _mutated_line(diff: str) -> str:
    minus = [
        ln[1:].strip()
        for ln in diff.splitlines()
        if ln.startswith("-") and not ln.startswith("---")
    ]
    plus = [
        ln[1:].strip()
        for ln in diff.splitlines()
        if ln.startswith("+") and not ln.startswith("+++")
    ]
    return f"{' / '.join(minus)}  ->  {' / '.join(plus)}"


def _collect(name: str, sample: int = 1) -> tuple[dict[str, int], list[Survivor]]:
    """Counts per status and the survivors of one module's last run (in this process); with
    ``sample > 1`` of the mutants :func:`in_sample` only."""
    _configure(name)
    from mutmut.mutation.data import SourceFileMutationData
    from mutmut.mutation.diff_apply import get_diff_for_mutant
    from mutmut.stats import status_by_exit_code
    from mutmut.utils.file_utils import walk_mutatable_files

    counts: dict[str, int] = {}
    survivors: list[Survivor] = []
    os.chdir(ROOT)
    for path in walk_mutatable_files():
        data = SourceFileMutationData(path=path)
        data.load()
        for key, code in data.exit_code_by_key.items():
            if not in_sample(key, sample):
                continue
            status = status_by_exit_code[code]
            counts[status] = counts.get(status, 0) + 1
            if status in SURVIVED:
                span = data.source_span_by_key.get(key)
                line = span.start_line if span else 0
                try:
                    change = _mutated_line(get_diff_for_mutant(key, path=path))
                except Exception as exc:  # the report must not die on one unreadable mutant
                    change = f"(diff unavailable: {type(exc).__name__})"
                survivors.append(Survivor(key, f"{path}:{line}", status, change))
    return counts, survivors


def _report_one(name: str, sample: int = 1) -> str:
    """The report section of one module, computed in a child process (clean mutmut state)."""
    cmd = [sys.executable, __file__, "--collect", name, "--sample", str(sample)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    return proc.stdout if proc.returncode == 0 else f"## {name}\n\n(report failed)\n{proc.stderr}"


def _print_collect(name: str, sample: int = 1) -> None:
    counts, survivors = _collect(name, sample)
    killed = sum(counts.get(s, 0) for s in KILLED)
    survived = sum(counts.get(s, 0) for s in SURVIVED)
    checked = killed + survived
    score = 100.0 * killed / checked if checked else float("nan")
    other = {s: n for s, n in counts.items() if s not in KILLED + SURVIVED}
    print(
        f"| {name} | {sum(counts.values())} | {counts.get('killed', 0)} | "
        f"{counts.get('timeout', 0)} | {survived} | {other or ''} | {score:.1f}% |"
    )
    for s in sorted(
        survivors, key=lambda s: (s.location.split(":")[0], int(s.location.split(":")[1]))
    ):
        print(f"|   | `{s.location}` {s.status}: `{s.change}` ({s.key}) |")


def report(names: list[str], sample: int = 1) -> str:
    """The markdown table of the named modules' last runs, survivors listed under each (of
    the 1-in-``sample`` sample only, with ``sample > 1``)."""
    lines = [
        "| module | mutants | killed | timeout | survived | other | score |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in names:
        lines.append(_report_one(name, sample).rstrip("\n"))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("modules", nargs="*", metavar="MODULE", help=f"of {', '.join(MODULES)}")
    parser.add_argument("--max-children", type=int, default=2, help="parallel mutants (default 2)")
    parser.add_argument("--report-only", action="store_true", help="print the last runs' report")
    parser.add_argument(
        "--sample",
        type=int,
        default=1,
        metavar="N",
        help="run only a fixed 1-in-N sample of the mutants (the rest stay 'not checked')",
    )
    parser.add_argument(
        "--survivors",
        action="store_true",
        help="re-test only the last run's survivors (after adding tests; others keep theirs)",
    )
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--collect", help=argparse.SUPPRESS)
    parser.add_argument("--deadline", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    os.chdir(ROOT)
    if args.worker:
        _worker(args.worker, args.max_children, args.deadline, args.sample, args.survivors)
        return 0
    if args.collect:
        _print_collect(args.collect, args.sample)
        return 0
    names = args.modules or list(MODULES)
    unknown = sorted(set(names) - set(MODULES))
    if unknown:
        parser.error(f"unknown module(s) {unknown}; choose from {', '.join(MODULES)}")
    if not args.report_only:
        for name in names:
            _run_module(name, args.max_children, args.sample, args.survivors)
    print(report(names, args.sample))
    return 0


if __name__ == "__main__":
    sys.exit(main())
