"""The table of issue 12's shutdown scenarios, every cell computed from a real run.

``nice -n -10 python -m tests.cli.pty_table`` from the checkout (as root, for the tmpfs;
``SCENARIOS="signal_rows|fault_rows"`` runs only those groups of rows) runs each scenario
against ``hermite sim serve`` on a pty (arm6 and the pick-and-place move unless the row says
so; :func:`tests.cli.pty_runs.stream_and_signal` with its tolerant timing options), reads
every servo back through the SDK afterwards and prints one markdown row per scenario: the
command, its exit status, the stop reason it printed, torque / watchdog / hardware error of
every servo, the log's last row, whether stderr holds a traceback, stderr's last line, and
whether all that is what README's "Streaming safety" and ``hermite stream --help`` promise
(``yes``, with the extra checks made, or ``NO:`` and what differs).

Extra checks, each from data the run left behind: the command never asks a joint for more
than its acceleration limit (from the log's commands, the servos taken to be at rest after
a gap of :data:`drivers.streamer.SERVOS_AT_REST_AFTER`); a refused ``--log`` leaves the
file's bytes as they were; ``--plot`` without ``--log`` leaves its temporary directory
(``TMPDIR``) empty. The full disk is a real 64 kB tmpfs when ``mount`` is allowed, else a
64 kB file size limit on the streamer (``RLIMIT_FSIZE``: the same failed write, EFBIG
instead of ENOSPC); the row says which.
"""

from __future__ import annotations

import contextlib
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim import ServeProcess, spawn_server
from tests.cli.pty_runs import (
    CONFIG,
    MOVE,
    ROOT,
    TOLERANT,
    Outcome,
    Servo,
    read_servos,
    stream_and_signal,
)

SO101 = ROOT / "configs" / "so101.toml"
SO101_MOVE = ROOT / "configs" / "moves" / "so101.csv"
#: Slack on the acceleration check, rad/s per cycle: the log's commands have 6 decimals.
ROUNDING = 3e-4


@dataclass
class Expect:
    """What the documentation promises for one scenario."""

    code: int
    stop: str  # the reason printed (ABORTED: <stop>: ...), or "completed"
    torque: int | None  # every servo's torque afterwards; None: the server is gone
    last_stop: str | None = None  # the log's last row's stop; None: not checked
    flags: tuple[str, ...] = ()  # among the last row's flags
    late: bool = False  # LATE printed (a completed run that missed > 1 % of deadlines)
    accel: bool = True  # the commands stay within the acceleration limits
    rejoin: bool = False  # the log shows a rejoin after the stall


@dataclass
class Row:
    """One line of the table."""

    scenario: str
    command: str
    code: int | None
    stop: str
    servos: str
    last_row: str
    traceback: bool
    stderr_last: str
    problems: list[str] = field(default_factory=list)
    checks: list[str] = field(default_factory=list)

    def markdown(self) -> str:
        verdict = "NO: " + "; ".join(self.problems) if self.problems else "yes"
        if self.checks:
            verdict += " (" + "; ".join(self.checks) + ")"
        cells = [
            self.scenario,
            f"`{self.command}`",
            str(self.code),
            self.stop,
            self.servos,
            self.last_row,
            "yes" if self.traceback else "no",
            self.stderr_last,
            verdict,
        ]
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


HEADER = (
    "| scenario | command | exit | stop reason | servos afterwards (torque / watchdog / hw "
    "error, per ID) | last log row (stop, flags) | traceback | stderr's last line | as "
    "documented |\n|---|---|---|---|---|---|---|---|---|"
)


def shown(cmd: list[str], tmp: Path, port: str | None = None) -> str:
    """``cmd`` as a user would type it: ``hermite``, paths relative to the checkout or the
    run's folder, the pty as ``PTY``, :data:`TOLERANT` as ``[tolerant]``."""
    text = " ".join(cmd[2:] if cmd[:2] == [sys.executable, "-m"] else cmd)
    text = text.replace(" ".join(TOLERANT), "[tolerant]")
    if port:
        text = text.replace(port, "PTY")
    return text.replace(f"{ROOT}/", "").replace(f"{tmp}/", "").replace(f"{tmp.parent}/", "")


def printed_stop(stdout: str) -> str:
    """The stop reason as printed: ``ABORTED: <reason>``, ``LATE: ...`` or the summary's."""
    lines = stdout.splitlines()
    for line in lines:
        if line.startswith("ABORTED: "):
            return line.removeprefix("ABORTED: ")
    stop = next((x.removeprefix("stop: ") for x in lines if x.startswith("stop: ")), "")
    late = next((x for x in lines if x.startswith("LATE: ")), "")
    if late:
        m = re.search(r"(\d+) deadlines missed in (\d+) cycles", late)
        return f"{stop}, LATE ({m.group(1)} missed in {m.group(2)})" if m else f"{stop}, LATE"
    return stop or "(none printed)"


def servo_cells(servos: list[Servo], watchdog: bool = True) -> str:
    if not servos:
        return "server gone"
    torque = "".join(str(s.torque) for s in servos)
    dog = "".join(str(s.watchdog) for s in servos) if watchdog else "none (STS)"
    return f"{torque} / {dog} / {''.join(str(s.hardware_error) for s in servos)}"


def last_line(text: str) -> str:
    lines = [x for x in text.strip().splitlines() if x.strip()]
    return lines[-1].strip() if lines else "(empty)"


@dataclass
class Steps:
    """What :func:`acceleration_check` found in a log."""

    worst: float  # the largest velocity step / (max acceleration × period)
    where: str  # its cycle
    rejoins: int  # rows flagged rejoin
    stall_rejoined: bool  # the longest gap (> 0.25 s) was followed by a rejoin
    unseen: int  # servos found stopped at their previous goal, then a command at speed


def acceleration_check(rows: list[dict[str, str]], config: Path) -> Steps:
    """The velocity steps of the commands in a log, against the config's acceleration limits.

    Each command's velocity is its step from the previous one over the period. It may
    differ from the velocity before by one acceleration-limited step (the documented
    contract: the timeline waits for a late cycle, the commands stay continuous), and from
    rest on a row flagged ``rejoin`` (a missed-deadline gap the streamer counted). A row's
    wall clock is taken after its read, so a gap of
    :data:`~drivers.streamer.SERVOS_AT_REST_AFTER` + 2 periods before row ``k`` may have
    been before goal ``k`` or goal ``k + 1``: either may start from rest. Independently
    of the flags, the longest gap (a 0.3 s stall) must be followed by a rejoin, and
    ``unseen`` counts the stalls after which the read found the servos stopped at their
    previous goal and the next command went on at speed (:func:`_stall_before`): gaps that
    began after the streamer's lateness check.
    """
    from drivers.streamer import SERVOS_AT_REST_AFTER
    from trajectory.config import load_config

    robot = load_config(config)
    names = robot.joint_names
    if len(rows) < 3:
        return Steps(0.0, "", 0, False, 0)

    def column(suffix: str) -> np.ndarray:
        cells = [[r[f"{n}:{suffix}"] or "nan" for n in names] for r in rows]
        return np.array(cells, dtype=float)

    q, meas, speed = column("cmd"), column("meas"), column("vel")
    clock = np.array([float(r["clock"]) for r in rows])
    rejoin = ["rejoin" in r["flags"].split(";") for r in rows] + [False]
    period = float(np.median(np.diff([float(r["time"]) for r in rows])))
    bound = np.asarray(robot.limits.acceleration) * period + ROUNDING
    v = np.vstack([np.zeros(len(names)), np.diff(q, axis=0) / period])  # v[k]: command k's
    gaps = np.diff(clock)
    either, unseen = set(), 0
    for k in np.flatnonzero(gaps >= SERVOS_AT_REST_AFTER + 2 * period) + 1:
        either.update((k, k + 1))
        if _stall_before(k, q, meas, speed, v[k - 1], 2 * bound) == k and not rejoin[k]:
            unseen += 1
    longest = int(np.argmax(gaps)) + 1
    rejoined = bool(gaps[longest - 1] > 0.25 and (rejoin[longest] or rejoin[longest + 1]))
    worst, where = 0.0, ""
    rest = np.zeros(len(names))
    for k in range(2, len(rows)):
        before = [rest] if rejoin[k] else [v[k - 1], rest] if k in either else [v[k - 1]]
        ratio = min(float(np.max(np.abs(v[k] - b) / bound)) for b in before)
        if ratio > worst:
            worst, where = ratio, f"cycle {rows[k]['cycle']}"
    return Steps(worst, where, sum(rejoin), rejoined, unseen)


def _stall_before(
    k: int,
    q: np.ndarray,
    meas: np.ndarray,
    speed: np.ndarray,
    moving: np.ndarray,
    least: np.ndarray,
) -> int | None:
    """The first command after a stall between rows ``k - 1`` and ``k``: ``k`` when read
    ``k`` found the joints that were moving (``|moving| > least``, rad/s) stopped at the
    previous goal (the stall came before goal ``k`` was written), ``k + 1`` when it found
    them moving, or stopped at goal ``k`` (the stall came after that write); None when read
    ``k`` failed (either)."""
    joints = np.abs(moving) > least
    if not np.any(joints):
        return k + 1  # nothing was moving: from rest and going on are the same step
    if np.any(np.isnan(meas[k])) or np.any(np.isnan(speed[k])):
        return None
    stopped = bool(np.all(np.abs(speed[k][joints]) < 0.5 * np.abs(moving[joints])))
    if not stopped:
        return k + 1
    to_previous = float(np.max(np.abs(meas[k] - q[k - 1])[joints]))
    to_this = float(np.max(np.abs(meas[k] - q[k])[joints]))
    return k if to_previous < to_this else k + 1


def judge(row: Row, o: Outcome, expect: Expect, config: Path) -> None:
    """Fill ``row.problems`` (departures from ``expect``) and ``row.checks``."""
    p = row.problems
    if o.code != expect.code:
        p.append(f"exit {o.code}, documented {expect.code}")
    if not row.stop.startswith(expect.stop):
        p.append(f"stop {row.stop!r}, documented {expect.stop!r}")
    if expect.late != ("LATE" in row.stop):
        p.append("LATE " + ("missing" if expect.late else "printed"))
    if row.traceback:
        p.append("a traceback")
    if expect.torque is None:
        if o.servos:
            p.append("the server survived")
    else:
        if any(s.torque != expect.torque for s in o.servos) or not o.servos:
            p.append(f"torque {servo_cells(o.servos)}, documented {expect.torque}")
        if any(s.watchdog or s.hardware_error for s in o.servos):
            p.append("a watchdog left on or a hardware error")
    if expect.last_stop is not None:
        stop, flags = o.last_row.get("stop"), set(o.last_row.get("flags", "").split(";"))
        if stop != expect.last_stop or not flags >= set(expect.flags):
            p.append(f"last row {stop!r} {sorted(flags)}")
    if expect.accel and o.rows:
        steps = acceleration_check(o.rows, config)
        row.checks.append(f"velocity steps at most {steps.worst:.2f} of a·T")
        if steps.worst > 1.0:
            p.append(f"a velocity step {steps.worst:.2f} × a·T at {steps.where}")
        if steps.unseen:
            row.checks.append(f"{steps.unseen} stall(s) after the lateness check")
        if expect.rejoin:
            row.checks.append(f"{steps.rejoins} rejoin(s) from rest")
            if not steps.stall_rejoined:
                p.append("no rejoin after the 0.3 s stall")


def stream_row(
    name: str, tmp: Path, expect: Expect, action: str, **kwargs: object
) -> tuple[Row, Outcome]:
    """Run :func:`stream_and_signal` (``kwargs``) in a fresh folder under ``tmp``; its row."""
    directory = tmp / re.sub(r"\W+", "_", name)
    shutil.rmtree(directory, ignore_errors=True)  # a retried scenario starts afresh
    directory.mkdir()
    o = stream_and_signal(directory, **kwargs)  # type: ignore[arg-type]
    config = Path(str(kwargs.get("config", CONFIG)))
    port = o.command[o.command.index("--port") + 1]
    last = (
        f"{o.last_row.get('stop') or '(none)'}, {o.last_row.get('flags') or '(none)'}"
        if o.last_row
        else "(no rows)"
    )
    row = Row(
        name,
        shown(o.command, directory, port) + action,
        o.code,
        printed_stop(o.stdout),
        servo_cells(o.servos, watchdog=config != SO101),
        last,
        "Traceback" in o.stderr,
        last_line(o.stderr),
    )
    judge(row, o, expect, config)
    keep = os.environ.get("PTY_TABLE_KEEP")  # a folder: the runs not as documented go there
    if keep and row.problems:
        shutil.copytree(directory, Path(keep) / directory.name, dirs_exist_ok=True)
    return row, o


def _pause(process: subprocess.Popen[str], seconds: float) -> None:
    process.send_signal(signal.SIGSTOP)
    time.sleep(seconds)  # a tool, not a test: the freeze is real time
    process.send_signal(signal.SIGCONT)


def _kill(_: subprocess.Popen[str], served: ServeProcess) -> None:
    served.process.kill()
    served.process.wait(5)


def signal_rows(tmp: Path) -> Iterator[Row]:
    done = Expect(1, "interrupted", 0, "interrupted", ("stopping", "done"))
    for sig in ("SIGTERM", "SIGHUP", "SIGQUIT", "SIGINT"):
        signum = getattr(signal, sig)
        yield stream_row(sig, tmp, done, f"; {sig} at 3.4 s", signals=(signum,))[0]
    for sig in ("SIGINT", "SIGTERM"):
        yield twice_row(tmp, getattr(signal, sig))
    hold = Expect(1, "interrupted", 1, "interrupted", ("stopping", "done"))
    yield stream_row(
        "SIGTERM, --hold", tmp, hold, "; SIGTERM at 3.4 s",
        signals=(signal.SIGTERM,), extra=("--hold",),
    )[0]  # fmt: skip


def twice_row(tmp: Path, signum: signal.Signals) -> Row:
    """The same signal twice, the second during the controlled stop: a quarter of arm6's
    accelerations makes that stop last 0.6 s from 7.2 s in (as the real-time test does).
    A starved streamer may finish its stop before the second signal lands (exit 1, the
    stop done): that run says nothing of a second signal, and is tried again (3 at most)."""
    from tests.cli.pty_runs import EndedEarly

    forced = Expect(128 + signum, "interrupted", 1, "interrupted", ("forced",), accel=False)
    for attempt in range(1, 4):
        try:
            row, o = stream_row(
                f"{signum.name} twice", tmp, forced,
                f"; {signum.name} at 7.2 s, again while stopping",
                signals=(signum, signum), at=7.2, config=slow_config(tmp),
            )  # fmt: skip
        except EndedEarly as exc:
            if attempt == 3:
                raise
            print(f"<!-- {signum.name} twice, attempt {attempt}: {exc} -->", flush=True)
            continue
        lost = o.code == 1 and o.last_row.get("flags", "").endswith("done")
        if not lost or attempt == 3:
            row.checks.append(f"attempt {attempt} of 3")
            return row
        print(f"<!-- {signum.name} twice, attempt {attempt}: the stop was over first -->")
    raise AssertionError("unreachable")


def slow_config(tmp: Path) -> Path:
    slow = tmp / "arm6_slow_stop.toml"
    if not slow.exists():
        slow.write_text(
            re.sub(
                r"^max_acceleration = ([0-9.]+)$",
                lambda m: f"max_acceleration = {float(m.group(1)) / 4:g}",
                CONFIG.read_text(),
                flags=re.MULTILINE,
            )
        )
    return slow


def fault_rows(tmp: Path) -> Iterator[Row]:
    late = Expect(1, "completed", 0, "completed", ("done",), late=True)
    yield stream_row(
        "server frozen 0.3 s", tmp, late, "; server SIGSTOP 0.3 s at 3.4 s",
        signals=(), act=lambda p, s: _pause(s.process, 0.3),
    )[0]  # fmt: skip
    comm = Expect(1, "communication", 0, "communication", ("stopping", "done"))
    yield stream_row(
        "server frozen 2 s", tmp, comm, "; server SIGSTOP 2 s at 3.4 s",
        signals=(), act=lambda p, s: _pause(s.process, 2.0), extra=("--failure-window", "1.5"),
    )[0]  # fmt: skip
    lost = Expect(1, "port_lost", None, "port_lost", ("port_lost",))
    yield stream_row(
        "server killed (adapter unplugged)", tmp, lost, "; server SIGKILL at 3.4 s",
        signals=(), act=_kill,
    )[0]  # fmt: skip
    stall = Expect(1, "completed", 0, "completed", ("done",), late=True, rejoin=True)
    yield stream_row(
        "streamer stalled 0.3 s, --watchdog 0", tmp, stall, "; streamer SIGSTOP 0.3 s at 3.4 s",
        signals=(), act=lambda p, s: _pause(p, 0.3), extra=("--watchdog", "0"),
    )[0]  # fmt: skip
    yield disk_full_row(tmp)


@contextlib.contextmanager
def small_disk(tmp: Path) -> Iterator[tuple[Path, str, Callable[[], None] | None]]:
    """(folder for the log, what it is, preexec for the streamer): a 64 kB tmpfs, else a
    64 kB file size limit."""
    folder = tmp / "full"
    folder.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True
    )
    if mounted.returncode == 0:
        try:
            yield folder, "64 kB tmpfs", None
        finally:
            subprocess.run(["umount", str(folder)], check=True)
        return

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of death
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))

    yield folder, "RLIMIT_FSIZE 64 kB (mount refused)", limit


def disk_full_row(tmp: Path) -> Row:
    with small_disk(tmp) as (folder, what, preexec):
        log = folder / "run.csv"
        expect = Expect(1, "log_failed", 0)
        row, o = stream_row(
            f"disk full ({what})", tmp, expect, " (the log fills the disk)",
            signals=(), log=log, preexec=preexec,
        )  # fmt: skip
        data = log.read_bytes() if log.exists() else b""
    if str(log) not in row.stop:
        row.problems.append("the message does not name the log")
    cut = bool(data) and not data.endswith(b"\n")
    rows = data.count(b"\n") - 1
    row.checks.append(
        f"log {len(data)} bytes, {rows} complete rows" + (", then a cut row" if cut else "")
    )
    if cut:
        row.problems.append("the log ends mid-row")
    row.last_row = f"{row.last_row} (cycle {o.last_row.get('cycle')}: the last row the disk took)"
    return row


def on_server(
    name: str, tmp: Path, argv: list[str], expect_code: int, *, env: dict[str, str] | None = None
) -> tuple[Row, subprocess.CompletedProcess[str], list[Servo]]:
    """Run ``hermite ARGV`` (``PTY`` replaced by a fresh server's pty) to the end; its row
    (no log row) and the servos read back."""
    served = spawn_server(CONFIG, "--return-delay", "0", timeout=20.0)
    try:
        cmd = [sys.executable, "-m", "hermite", *(served.path if a == "PTY" else a for a in argv)]
        done = subprocess.run(
            cmd, capture_output=True, text=True, timeout=150, env={**os.environ, **(env or {})}
        )
        servos = read_servos(served.path, [1, 2, 3, 4, 5, 6])
    finally:
        served.process.send_signal(signal.SIGTERM)
        served.process.wait(10)
    row = Row(
        name,
        shown(cmd, tmp, served.path),
        done.returncode,
        printed_stop(done.stdout) if expect_code != 2 else "refused",
        servo_cells(servos),
        "—",
        "Traceback" in done.stderr,
        last_line(done.stderr),
    )
    if done.returncode != expect_code:
        row.problems.append(f"exit {done.returncode}, documented {expect_code}")
    if row.traceback:
        row.problems.append("a traceback")
    if any(s.torque or s.watchdog or s.hardware_error for s in servos):
        row.problems.append("servos left with torque, watchdog or an error")
    return row, done, servos


def input_rows(tmp: Path) -> Iterator[Row]:
    here = tmp / "inputs"
    here.mkdir()
    traj = here / "pnp.json"
    config = here / "arm6.toml"
    move = here / "pick_and_place.csv"
    shutil.copy(CONFIG, config)
    shutil.copy(MOVE, move)
    plan = [sys.executable, "-m", "hermite", "plan", str(move), "-c", str(config), "-o", str(traj)]
    subprocess.run(plan, check=True, capture_output=True)
    stream = ["stream", str(traj), "-c", str(config), "--port", "PTY", "--no-progress"]
    for what, target in (("trajectory", traj), ("config", config), ("waypoint file", move)):
        before = target.read_bytes()
        row, _, _ = on_server(f"--log names the {what}", here, [*stream, "--log", str(target)], 2)
        same = target.read_bytes() == before
        row.checks.append(
            f"{target.name}: {len(before)} bytes, " + ("unchanged" if same else "CHANGED")
        )
        if not same:
            row.problems.append("the file was changed")
        yield row
    for option, value, reason in (
        ("--lookahead", "100", "lookahead 100 s is more than"),
        ("--failure-window", "inf", "failure_window must be > 0 s and finite"),
    ):
        row, _, _ = on_server(f"{option} {value}", here, [*stream, option, value], 2)
        if reason not in row.stderr_last:
            row.problems.append("the reason is not given")
        yield row
    yield plot_row(here, stream)


def plot_row(here: Path, stream: list[str]) -> Row:
    scratch = here / "tmpdir"
    scratch.mkdir()
    plot = here / "run.png"
    row, _, _ = on_server(
        "--plot without --log", here, [*stream, *TOLERANT, "--plot", str(plot)], 0,
        env={"TMPDIR": str(scratch)},
    )  # fmt: skip
    left = sorted(p.name for p in scratch.iterdir())
    row.checks.append(
        f"TMPDIR afterwards: {left or 'empty'}; plot {'written' if plot.exists() else 'MISSING'}"
    )
    if left:
        row.problems.append("files left in the temporary directory")
    if not plot.exists():
        row.problems.append("no plot")
    if row.code == 1 and row.stop.startswith("completed, LATE"):  # documented: late, exit 1
        row.problems = [p for p in row.problems if not p.startswith("exit 1,")]
    return row


def ipopt_row(tmp: Path, name: str, argv: list[str]) -> Row:
    """Ctrl-C once IPOPT runs (casadi's IPOPT plugin mapped into the process, plus 0.3 s)."""
    cmd = [sys.executable, "-m", "hermite", *argv]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    sent = False
    while time.monotonic() < deadline and proc.poll() is None:
        with contextlib.suppress(OSError):
            if "ipopt" in Path(f"/proc/{proc.pid}/maps").read_text():
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(0.3)  # into the iterations
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                    sent = True
                break
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(0.02)  # a bounded pause
    _, err = proc.communicate(timeout=120)
    row = Row(
        name, shown(cmd, tmp) + "; SIGINT during IPOPT", proc.returncode,
        last_line(err) if sent else "(the solve ended before the signal)",
        "—", "—", "Traceback" in err, last_line(err),
    )  # fmt: skip
    if not sent:
        row.problems.append("the race was lost: IPOPT finished first")
    elif proc.returncode != 130 or not err.rstrip().endswith("interrupted"):
        row.problems.append(
            f"exit {proc.returncode} / {last_line(err)!r}, documented 130 / interrupted"
        )
    if row.traceback:
        row.problems.append("a traceback")
    return row


def solve_rows(tmp: Path) -> Iterator[Row]:
    here = tmp / "solve"
    here.mkdir()
    out = here / "fast.json"
    yield ipopt_row(
        here, "Ctrl-C in IPOPT (plan --retime path)",
        ["plan", str(MOVE), "-c", str(CONFIG), "--retime", "path", "--tangents", "c2",
         "--gridpoints", "1500", "-o", str(out)],
    )  # fmt: skip
    if out.exists():
        raise AssertionError(f"an interrupted plan wrote {out}")
    yield ipopt_row(
        here,
        "Ctrl-C in IPOPT (demo)",
        ["demo", "-c", str(CONFIG), "--virtual", "-o", str(here / "demo")],
    )


def feetech_rows(tmp: Path) -> Iterator[Row]:
    common = {"config": SO101, "serve": SO101, "move": SO101_MOVE, "at": 2.0}
    done = Expect(1, "interrupted", 0, "interrupted", ("stopping", "done"))
    yield stream_row(
        "so101 (Feetech): SIGTERM", tmp, done, "; SIGTERM at 2 s",
        signals=(signal.SIGTERM,), **common,
    )[0]  # fmt: skip
    lost = Expect(1, "port_lost", None, "port_lost", ("port_lost",))
    yield stream_row(
        "so101 (Feetech): server killed", tmp, lost, "; server SIGKILL at 2 s",
        signals=(), act=_kill, **common,
    )[0]  # fmt: skip


GROUPS: list[Callable[[Path], Iterator[Row]]] = [
    signal_rows, fault_rows, input_rows, solve_rows, feetech_rows,
]  # fmt: skip


def main() -> None:
    only = os.environ.get("SCENARIOS")
    loads = [os.getloadavg()[0]]
    print(f"load at start {os.getloadavg()}, {os.cpu_count()} cores")
    print(f"[tolerant] = {' '.join(TOLERANT)}")
    print()
    print(HEADER, flush=True)
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        for group in GROUPS:
            if only and group.__name__ not in only.split("|"):
                continue
            for row in group(tmp):
                print(row.markdown(), flush=True)
                loads.append(os.getloadavg()[0])
    print()
    print(f"1-minute load during the rows: {min(loads):.1f} to {max(loads):.1f}")


if __name__ == "__main__":
    main()
