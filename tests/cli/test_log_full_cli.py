"""``hermite stream --log`` on a disk that fills mid-run (virtual time): the run stops in
control (``log_failed``, the file named, exit 1) and the log ends on its last whole row,
although the disk took part of the next one, as a real full disk does."""

from __future__ import annotations

import errno
import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import drivers.run_log.rows as rows_module
from hermite import main
from trajectory import plan
from trajectory.config import load_config
from trajectory.trajectory_json import write_trajectory

CONFIG_PATH = Path(__file__).resolve().parents[2] / "configs" / "arm6.toml"
#: Free bytes on the disk: not a row boundary (a row of arm6 is about 330 bytes).
ROOM = 20_001


class _PartialDisk(io.FileIO):
    """A file on a disk with :data:`ROOM` bytes free: a write takes what fits (a short
    write, as the kernel does), the next one fails with ENOSPC."""

    def write(self, data: Any) -> int:
        room = ROOM - self.tell()
        if room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(bytes(data)[:room])


def _open_on_full_disk(path: Any, mode: str, newline: str, encoding: str) -> io.TextIOWrapper:
    raw = _PartialDisk(path, mode)
    return io.TextIOWrapper(io.BufferedWriter(raw), encoding=encoding, newline=newline)


def _move(tmp_path: Path) -> Path:
    """A planned out-and-back move of arm6, written to ``tmp_path``."""
    robot = load_config(CONFIG_PATH)
    n = robot.n_joints
    traj = tmp_path / "move.json"
    points = np.vstack([np.zeros(n), np.full(n, 0.5), np.zeros(n)])
    write_trajectory(traj, plan(points, robot.limits, joint_names=robot.joint_names))
    return traj


def test_a_full_disk_leaves_a_log_of_whole_rows(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    traj = _move(tmp_path)
    n = load_config(CONFIG_PATH).n_joints
    log = tmp_path / "run.csv"
    monkeypatch.setattr(rows_module, "open", _open_on_full_disk, raising=False)
    code = main(["stream", str(traj), "-c", str(CONFIG_PATH), "--virtual", "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 1, out
    assert f"ABORTED: log_failed: cannot write the run log {log}: No space left on device" in out
    data = log.read_bytes()
    assert 0 < len(data) < ROOM  # the part of a row the disk took is gone
    assert data.endswith(b"\n")
    lines = data.decode().splitlines()
    widths = {len(line.split(",")) for line in lines}
    assert widths == {5 + 5 * n}, widths  # every row whole: cycle, time, clock, flags, stop
    assert [int(line.split(",")[0]) for line in lines[1:]] == list(range(len(lines) - 1))


def test_the_cut_goes_to_the_log_it_wrote_even_when_its_path_is_replaced(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    traj = _move(tmp_path)
    log, moved = tmp_path / "run.csv", tmp_path / "rotated.csv"

    def open_then_rotate(path: Any, mode: str, newline: str, encoding: str) -> io.TextIOWrapper:
        handle = _open_on_full_disk(path, mode, newline, encoding)
        Path(path).rename(moved)  # log rotation: another file now has the log's name
        Path(path).write_bytes(b"another file\n")
        return handle

    monkeypatch.setattr(rows_module, "open", open_then_rotate, raising=False)
    code = main(["stream", str(traj), "-c", str(CONFIG_PATH), "--virtual", "--log", str(log)])
    assert code == 1
    assert log.read_bytes() == b"another file\n"  # not cut, not padded
    data = moved.read_bytes()
    assert 0 < len(data) < ROOM
    assert data.endswith(b"\n")  # the log itself ends on a whole row
