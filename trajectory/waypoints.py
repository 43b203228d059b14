"""Waypoint files: joint positions to pass through, optionally with times and velocities.

Two formats, chosen by the file suffix; both round-trip exactly (floats are written in
Python's shortest ``repr``, which reads back to the same bits).

CSV (``.csv``)
    The first line names the columns: one per joint (the joint names), an optional ``time``
    column (seconds from the start) and optional velocity columns ``<joint>.vel`` (rad/s; all
    joints or none). Each further line is one waypoint, positions in rad. Blank lines and
    lines starting with ``#`` are ignored. Example::

        # wave: base sweeps while the wrist waves
        time,base,shoulder,base.vel,shoulder.vel
        0.0,0.0,0.0,0.0,0.0
        1.5,0.8,-0.3,0.0,0.0

JSON (``.json``)
    ``{"joint_names": [...], "positions": [[...], ...], "times": [...],
    "velocities": [[...], ...]}``; ``times`` and ``velocities`` may be absent or ``null``.

Times, when given, must be non-decreasing (a repeated time needs a repeated waypoint, see
:class:`trajectory.CubicHermite`). Errors are :class:`~trajectory.errors.InvalidInput` naming
the file and the line (CSV) or the key path (JSON).

Examples
--------
>>> import pathlib, tempfile
>>> wp = Waypoints(("base", "elbow"), [[0.0, 0.1], [0.5, -0.2], [1.0, 0.0]],
...                times=[0.0, 1.0, 2.5])
>>> wp.n_waypoints, wp.n_joints
(3, 2)
>>> with tempfile.TemporaryDirectory() as d:
...     path = pathlib.Path(d) / "move.csv"
...     write_waypoints(path, wp)
...     print(path.read_text(), end="")
...     back = read_waypoints(path)
time,base,elbow
0.0,0.0,0.1
1.0,0.5,-0.2
2.5,1.0,0.0
>>> back == wp
True
>>> wp.reorder(["elbow", "base"]).positions[1]
array([-0.2,  0.5])
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory._atomic import atomic_write_text
from trajectory._fileio import (
    json_check_keys,
    json_names,
    json_number_rows,
    json_numbers,
    load_json_object,
    read_text,
)
from trajectory._validate import finite_number, float_array, joint_names_or_default, readonly
from trajectory.errors import InvalidInput

__all__ = [
    "TIME_COLUMN",
    "VELOCITY_SUFFIX",
    "Waypoints",
    "match_joints",
    "read_waypoints",
    "waypoints_to_csv",
    "waypoints_to_json",
    "write_waypoints",
]

FloatArray = NDArray[np.float64]

#: Name of the optional time column in waypoint CSV files.
TIME_COLUMN = "time"
#: Suffix of velocity columns in waypoint CSV files: ``<joint>.vel``.
VELOCITY_SUFFIX = ".vel"


def match_joints(
    found: Sequence[str], expected: Sequence[str], *, what: str, against: str = "the config"
) -> list[int]:
    """Indices that reorder *found* joint names into the order of *expected*.

    Parameters
    ----------
    found : sequence of str
        Joint names as they appear in a file.
    expected : sequence of str
        Joint names in the wanted order (usually the config's).
    what, against : str
        Names of the two sides for the error message (e.g. the file names).

    Returns
    -------
    list of int
        ``perm`` such that ``[found[i] for i in perm] == list(expected)``.

    Raises
    ------
    InvalidInput
        When a joint is missing on either side; the message lists them.

    Examples
    --------
    >>> match_joints(["b", "a"], ["a", "b"], what="move.csv")
    [1, 0]
    >>> match_joints(["a", "x"], ["a", "b"], what="move.csv", against="arm.toml")
    Traceback (most recent call last):
    ...
    trajectory.errors.InvalidInput: move.csv: joints do not match arm.toml: missing 'b'; ...
    """
    index = {name: i for i, name in enumerate(found)}
    missing = [name for name in expected if name not in index]
    unknown = [name for name in found if name not in set(expected)]
    if missing or unknown:
        parts = []
        if missing:
            parts.append("missing " + ", ".join(repr(n) for n in missing))
        if unknown:
            parts.append("unknown " + ", ".join(repr(n) for n in unknown))
        raise InvalidInput(
            f"{what}: joints do not match {against}: {'; '.join(parts)} "
            f"(expected joints: {', '.join(expected)})"
        )
    return [index[name] for name in expected]


@dataclass(frozen=True, eq=False, init=False)
class Waypoints:
    """Waypoints of a move: positions, and optionally times and velocities.

    Parameters
    ----------
    joint_names : sequence of str
        ``J`` unique non-empty names.
    positions : array_like, shape (K, J)
        Waypoint positions, rad; ``K >= 2``.
    times : array_like, shape (K,), optional
        Times from the start, s, non-decreasing; ``None`` lets the planner choose them.
    velocities : array_like, shape (K, J), optional
        Velocities at the waypoints, rad/s; ``None`` lets the tangent method choose them.
    source : pathlib.Path, optional
        File it was read from (for messages; not part of equality).

    Raises
    ------
    InvalidInput
        Wrong shapes, NaN or infinite values, fewer than two waypoints, decreasing times,
        bad joint names.

    Notes
    -----
    Arrays are stored as read-only float64 copies. Equality is exact (same names, same
    values, same presence of times and velocities).
    """

    joint_names: tuple[str, ...]
    positions: FloatArray
    times: FloatArray | None = None
    velocities: FloatArray | None = None
    source: Path | None = field(default=None, repr=False)

    def __init__(
        self,
        joint_names: Sequence[str],
        positions: ArrayLike,
        times: ArrayLike | None = None,
        velocities: ArrayLike | None = None,
        source: str | os.PathLike[str] | None = None,
    ) -> None:
        p = float_array(positions, "positions", ndim=2)
        if p.shape[0] < 2:
            raise InvalidInput(f"positions must have at least 2 waypoints (rows), got {p.shape[0]}")
        if p.shape[1] < 1:
            raise InvalidInput(f"positions must have at least one joint column, got {p.shape}")
        names = joint_names_or_default(list(joint_names), p.shape[1])
        t = None
        if times is not None:
            t = float_array(times, "times", shape=(p.shape[0],))
            back = np.flatnonzero(np.diff(t) < 0)
            if back.size:
                k = int(back[0])
                raise InvalidInput(
                    f"times must be non-decreasing, but times[{k + 1}] = {float(t[k + 1])!r} < "
                    f"times[{k}] = {float(t[k])!r}"
                )
            t = readonly(t)
        v = None
        if velocities is not None:
            v = readonly(float_array(velocities, "velocities", shape=p.shape))
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "positions", readonly(p))
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "velocities", v)
        object.__setattr__(self, "source", None if source is None else Path(source))

    @property
    def n_waypoints(self) -> int:
        """Number of waypoints ``K``."""
        return int(self.positions.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of joints ``J``."""
        return int(self.positions.shape[1])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Waypoints):
            return NotImplemented
        return (
            self.joint_names == other.joint_names
            and np.array_equal(self.positions, other.positions)
            and _same_optional(self.times, other.times)
            and _same_optional(self.velocities, other.velocities)
        )

    __hash__ = None  # type: ignore[assignment]

    def reorder(self, joint_names: Sequence[str], *, against: str = "the config") -> Waypoints:
        """The same waypoints with columns in the order of *joint_names*.

        Parameters
        ----------
        joint_names : sequence of str
            The wanted order, e.g. ``RobotConfig.joint_names``; must name exactly the same
            joints.
        against : str
            What *joint_names* come from, for the error message.

        Raises
        ------
        InvalidInput
            When a joint is missing or unknown (the message names the file and the joints).
        """
        what = str(self.source) if self.source is not None else "waypoints"
        perm = match_joints(self.joint_names, joint_names, what=what, against=against)
        return Waypoints(
            tuple(joint_names),
            self.positions[:, perm],
            times=self.times,
            velocities=None if self.velocities is None else self.velocities[:, perm],
            source=self.source,
        )

    def positions_only(self) -> Waypoints:
        """The same positions without times and velocities (let the planner choose them)."""
        return Waypoints(self.joint_names, self.positions, source=self.source)


def _same_optional(a: FloatArray | None, b: FloatArray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a, b))


# --------------------------------------------------------------------------- reading


def read_waypoints(path: str | os.PathLike[str]) -> Waypoints:
    """Read waypoints from a ``.csv`` or ``.json`` file (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The file; its suffix selects the format.

    Returns
    -------
    Waypoints
        With ``source`` set to *path*.

    Raises
    ------
    InvalidInput
        Unknown suffix, malformed content (missing header, non-numeric cell, wrong column
        count, NaN or infinite value, ...); the message names the file and the line (CSV) or
        the key (JSON).
    OSError
        When the file cannot be read.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".json"):
        raise InvalidInput(
            f"{path}: unknown waypoint file type {path.suffix!r} (use .csv or .json)"
        )
    text = read_text(path)
    if suffix == ".csv":
        return _parse_csv(text, path)
    return _parse_json(text, path)


def _csv_rows(text: str, path: Path) -> Iterator[tuple[int, list[str]]]:
    """``(line number, stripped cells)`` of the lines that are not blank or comments."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            cells = next(csv.reader([line]))
        except csv.Error as exc:
            raise InvalidInput(f"{path}:{lineno}: malformed CSV line ({exc})") from None
        yield lineno, [cell.strip() for cell in cells]


def _csv_waypoint_lines(path: str | os.PathLike[str]) -> list[int]:
    """Line numbers (from 1) of the waypoint rows of a waypoint CSV file, in order.

    Comment and blank lines are skipped, as :func:`read_waypoints` skips them, so
    ``_csv_waypoint_lines(path)[k]`` is the line of waypoint ``k`` (for messages).
    """
    path = Path(path)
    return [lineno for lineno, _ in _csv_rows(read_text(path), path)][1:]


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _parse_header(cells: list[str], lineno: int, path: Path) -> tuple[list[str], dict[str, int]]:
    """Joint names (position columns, in file order) and the column index of each name."""
    where = f"{path}:{lineno}"
    if all(_is_number(c) for c in cells if c):
        raise InvalidInput(
            f"{where}: missing header: the first line holds numbers, but it must name the "
            f"columns (joint names, optional '{TIME_COLUMN}' and '<joint>{VELOCITY_SUFFIX}'), "
            "e.g. 'time,base,elbow'"
        )
    for name in cells:
        for sep, what in ((";", "';'"), ("\t", "tabs")):
            if sep in name:  # a spreadsheet export with another separator
                raise InvalidInput(
                    f"{where}: the header {name!r} is separated by {what}; separate the "
                    "columns with ',' (and write decimals with '.')"
                )
    columns: dict[str, int] = {}
    for i, name in enumerate(cells):
        if not name:
            raise InvalidInput(f"{where}: header column {i + 1} is empty; name every column")
        if name in columns:
            raise InvalidInput(f"{where}: header names column {name!r} twice")
        columns[name] = i
    joints = [n for n in cells if n != TIME_COLUMN and not n.endswith(VELOCITY_SUFFIX)]
    if not joints:
        raise InvalidInput(f"{where}: header names no joint columns")
    vel_columns = [n for n in cells if n.endswith(VELOCITY_SUFFIX)]
    for name in vel_columns:
        joint = name[: -len(VELOCITY_SUFFIX)]
        if joint not in columns or joint == TIME_COLUMN:
            raise InvalidInput(
                f"{where}: velocity column {name!r} has no position column {joint!r}"
            )
    if vel_columns:
        without = [j for j in joints if j + VELOCITY_SUFFIX not in columns]
        if without:
            raise InvalidInput(
                f"{where}: velocity columns must be given for all joints or none; missing "
                + ", ".join(repr(j + VELOCITY_SUFFIX) for j in without)
            )
    return joints, columns


def _cell_value(cell: str, column: str, lineno: int, path: Path) -> float:
    where = f"{path}:{lineno}: column {column!r}"
    if not cell:
        raise InvalidInput(f"{where}: empty cell (every waypoint needs every column)")
    return finite_number(
        cell, where, not_number=": not a number: ", not_finite=": value must be finite, got "
    )


def _parse_csv(text: str, path: Path) -> Waypoints:
    rows = _csv_rows(text, path)
    first = next(rows, None)
    if first is None:
        raise InvalidInput(f"{path}: empty file: expected a header line and waypoint lines")
    header_line, header = first
    joints, columns = _parse_header(header, header_line, path)
    names_in_order = list(columns)  # file column order
    has_time = TIME_COLUMN in columns
    has_vel = any(n.endswith(VELOCITY_SUFFIX) for n in columns)
    pos_idx = [columns[j] for j in joints]
    vel_idx = [columns[j + VELOCITY_SUFFIX] for j in joints] if has_vel else []
    positions: list[list[float]] = []
    velocities: list[list[float]] = []
    times: list[float] = []
    lines: list[int] = []
    for lineno, cells in rows:
        if len(cells) != len(columns):
            raise InvalidInput(
                f"{path}:{lineno}: expected {len(columns)} columns "
                f"({', '.join(names_in_order)}), got {len(cells)}"
            )
        values = [_cell_value(c, names_in_order[i], lineno, path) for i, c in enumerate(cells)]
        if has_time:
            t = values[columns[TIME_COLUMN]]
            if times and t < times[-1]:
                raise InvalidInput(
                    f"{path}:{lineno}: time {cells[columns[TIME_COLUMN]]} is earlier than "
                    f"{times[-1]!r} on line {lines[-1]}; times must be non-decreasing"
                )
            times.append(t)
        positions.append([values[i] for i in pos_idx])
        if has_vel:
            velocities.append([values[i] for i in vel_idx])
        lines.append(lineno)
    if len(positions) < 2:
        raise InvalidInput(
            f"{path}: needs at least two waypoint lines after the header, found {len(positions)}"
        )
    return _build(path, joints, positions, times if has_time else None, velocities or None)


def _build(
    path: Path,
    joints: Sequence[str],
    positions: Any,
    times: Any,
    velocities: Any,
) -> Waypoints:
    try:
        return Waypoints(joints, positions, times, velocities, source=path)
    except InvalidInput as exc:
        raise InvalidInput(f"{path}: {exc}") from None


_JSON_KEYS = ("joint_names", "positions", "times", "velocities")


def _parse_json(text: str, path: Path) -> Waypoints:
    data = load_json_object(text, path)
    json_check_keys(data, _JSON_KEYS, ("joint_names", "positions"), str(path))
    names = json_names(data["joint_names"], "joint_names", path)
    positions = json_number_rows(data["positions"], "positions", path)
    times = data.get("times")
    velocities = data.get("velocities")
    return _build(
        path,
        names,
        positions,
        None if times is None else json_numbers(times, "times", path),
        None if velocities is None else json_number_rows(velocities, "velocities", path),
    )


# --------------------------------------------------------------------------- writing


def _float_text(x: float) -> str:
    return repr(float(x))


def _check_csv_name(name: str) -> None:
    bad = (
        name != name.strip()
        or any(ch in name for ch in ',"\r\n')
        or name.startswith("#")
        or name == TIME_COLUMN
        or name.endswith(VELOCITY_SUFFIX)
        or _is_number(name)
    )
    if bad:
        raise InvalidInput(
            f"joint name {name!r} cannot be a CSV column (no commas, quotes, line breaks, "
            f"surrounding spaces, leading '#', numbers, '{TIME_COLUMN}' or "
            f"'{VELOCITY_SUFFIX}' suffix); write JSON instead"
        )


def waypoints_to_csv(wp: Waypoints) -> str:
    """CSV text of *wp* (time column first, then positions, then velocities)."""
    for name in wp.joint_names:
        _check_csv_name(name)
    header = ([TIME_COLUMN] if wp.times is not None else []) + list(wp.joint_names)
    if wp.velocities is not None:
        header += [n + VELOCITY_SUFFIX for n in wp.joint_names]
    lines = [",".join(header)]
    for k in range(wp.n_waypoints):
        row = [] if wp.times is None else [wp.times[k]]
        row += list(wp.positions[k])
        if wp.velocities is not None:
            row += list(wp.velocities[k])
        lines.append(",".join(_float_text(x) for x in row))
    return "\n".join(lines) + "\n"


def _json_row(values: Any) -> str:
    return json.dumps([float(x) for x in values], allow_nan=False)


def waypoints_to_json(wp: Waypoints) -> str:
    """JSON text of *wp*, one waypoint per line."""
    parts = [f'  "joint_names": {json.dumps(list(wp.joint_names), ensure_ascii=False)}']
    if wp.times is not None:
        parts.append(f'  "times": {_json_row(wp.times)}')
    parts.append('  "positions": [\n' + _json_rows(wp.positions) + "\n  ]")
    if wp.velocities is not None:
        parts.append('  "velocities": [\n' + _json_rows(wp.velocities) + "\n  ]")
    return "{\n" + ",\n".join(parts) + "\n}\n"


def _json_rows(array: FloatArray) -> str:
    return ",\n".join("    " + _json_row(row) for row in array)


def write_waypoints(path: str | os.PathLike[str], wp: Waypoints) -> None:
    """Write *wp* to a ``.csv`` or ``.json`` file atomically (format by suffix).

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its directory must exist. The file appears whole or not at all.
    wp : Waypoints
        The waypoints.

    Raises
    ------
    InvalidInput
        Unknown suffix, or a joint name that cannot be a CSV column.
    OSError
        When the file cannot be written (the destination is then untouched).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        text = waypoints_to_csv(wp)
    elif suffix == ".json":
        text = waypoints_to_json(wp)
    else:
        raise InvalidInput(
            f"{path}: unknown waypoint file type {path.suffix!r} (use .csv or .json)"
        )
    atomic_write_text(path, text)
