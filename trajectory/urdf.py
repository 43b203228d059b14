"""Joint limits from a URDF file: the ``<limit>`` of each movable ``<joint>``.

Rules
-----
- Joints are the ``<joint>`` children of ``<robot>``, in document order. ``revolute`` and
  ``prismatic`` joints give ``min``/``max`` from ``<limit lower upper>`` (rad or m) and
  ``max_velocity`` from ``<limit velocity>``; a ``continuous`` joint has no position limits
  and gets the range ``±CONTINUOUS_RANGE`` (named in a note). ``effort`` is ignored.
- ``fixed``, ``floating`` and ``planar`` joints, and joints with a ``<mimic>`` (they follow
  another joint), are skipped and named in :attr:`UrdfLimits.notes`.
- A URDF has no acceleration limit: it must come from MoveIt's ``joint_limits.yaml`` or the
  TOML config (:func:`trajectory.config.load_robot` says so, per joint).
- The XML is parsed with the standard library's expat, refusing any ``<!DOCTYPE>`` (hence any
  entity declaration: no entity expansion, no external entities). A xacro file is refused
  with a hint to expand it first. Every error is one :class:`~trajectory.errors.InvalidInput`
  line naming the file and the line.

Examples
--------
>>> import pathlib, tempfile
>>> text = '''<robot name="two">
...   <joint name="pan" type="revolute"><limit lower="-1.5" upper="1.5" velocity="2"/></joint>
...   <joint name="tool" type="fixed"/>
... </robot>'''
>>> with tempfile.TemporaryDirectory() as d:
...     path = pathlib.Path(d) / "two.urdf"
...     _ = path.write_text(text)
...     urdf = read_urdf_limits(path)
>>> urdf.robot_name, urdf.joints
('two', {'pan': {'min': -1.5, 'max': 1.5, 'max_velocity': 2.0}})
>>> urdf.notes
("skipped fixed joint 'tool'",)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.parsers import expat

from trajectory._validate import finite_number
from trajectory.errors import InvalidInput

__all__ = ["CONTINUOUS_RANGE", "UrdfLimits", "read_urdf_limits"]

#: Position range (± rad) given to a ``continuous`` joint, which has no position limits.
CONTINUOUS_RANGE = 1000.0

_MOVABLE = ("revolute", "prismatic", "continuous")
_SKIPPED = ("fixed", "floating", "planar")


@dataclass(frozen=True)
class UrdfLimits:
    """What a URDF says about joint limits.

    Attributes
    ----------
    robot_name : str
        The ``<robot name>``.
    joints : dict of str to dict
        Per movable joint, in document order, the config keys it gives: ``min``, ``max``
        (rad or m) and ``max_velocity`` (rad/s or m/s) when present.
    notes : tuple of str
        The joints skipped (fixed, mimic, ...) and the continuous joints' ranges.
    source : pathlib.Path
        The file.
    """

    robot_name: str
    joints: dict[str, dict[str, float]]
    notes: tuple[str, ...]
    source: Path


class _Joint:
    """A ``<joint>`` as parsed: attributes, line, and its ``<limit>`` / ``<mimic>``."""

    def __init__(self, attrs: dict[str, str], line: int) -> None:
        self.attrs = attrs
        self.line = line
        self.limit: dict[str, str] | None = None
        self.limit_line = line
        self.mimic = False


def _parse(text: bytes, path: Path) -> tuple[str, list[_Joint]]:
    """The robot name and its joints, parsed with expat (no DOCTYPE, no entities)."""
    parser = expat.ParserCreate()
    stack: list[str] = []
    joints: list[_Joint] = []
    robot: dict[str, str] = {}

    def fail(message: str) -> None:
        raise InvalidInput(f"{path}:{parser.CurrentLineNumber}: {message}")

    def refuse_doctype(*_: Any) -> None:
        fail("a DOCTYPE is not allowed in a URDF (entities are refused for safety)")

    def start(name: str, attrs: dict[str, str]) -> None:
        if name.startswith("xacro:"):
            fail(f"<{name}> is xacro, not URDF; expand it first: xacro {path.name} > robot.urdf")
        if not stack and name != "robot":
            fail(f"the root element must be <robot>, got <{name}>")
        if not stack:
            robot.update(attrs)
        elif len(stack) == 1 and name == "joint":
            joints.append(_Joint(attrs, parser.CurrentLineNumber))
        elif len(stack) == 2 and stack[1] == "joint" and joints:
            if name == "limit":
                joints[-1].limit = attrs
                joints[-1].limit_line = parser.CurrentLineNumber
            elif name == "mimic":
                joints[-1].mimic = True
        stack.append(name)

    def end(_name: str) -> None:
        stack.pop()

    parser.StartDoctypeDeclHandler = refuse_doctype
    parser.EntityDeclHandler = refuse_doctype
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise InvalidInput(
            f"{path}:{exc.lineno}: malformed XML ({expat.ErrorString(exc.code)}, "
            f"column {exc.offset + 1})"
        ) from None
    return robot.get("name", path.stem), joints


def _value(joint: _Joint, limit: dict[str, str], key: str, path: Path) -> float | None:
    text = limit.get(key)
    if text is None:
        return None
    where = f"{path}:{joint.limit_line}: joint {joint.attrs.get('name')!r} <limit {key}>"
    if "${" in text or "$(" in text:
        raise InvalidInput(f"{where} = {text!r} is a xacro expression; expand the file first")
    return finite_number(
        text, where, not_number=" must be a number, got ", not_finite=" must be finite, got "
    )


def _joint_table(joint: _Joint, path: Path) -> tuple[dict[str, float], str | None]:
    """The config keys of one movable joint, and a note for a continuous joint."""
    name = joint.attrs["name"]
    kind = joint.attrs["type"]
    table: dict[str, float] = {}
    note = None
    if joint.limit is not None:
        velocity = _value(joint, joint.limit, "velocity", path)
        if velocity is not None and velocity > 0:  # 0 is the URDF default: "not given"
            table["max_velocity"] = velocity
        if kind != "continuous":
            lower = _value(joint, joint.limit, "lower", path)
            upper = _value(joint, joint.limit, "upper", path)
            if lower is not None or upper is not None:
                table["min"] = 0.0 if lower is None else lower
                table["max"] = 0.0 if upper is None else upper
    elif kind != "continuous":
        raise InvalidInput(
            f"{path}:{joint.line}: {kind} joint {name!r} has no <limit> (URDF requires one "
            "with lower, upper and velocity)"
        )
    if kind == "continuous":
        table["min"], table["max"] = -CONTINUOUS_RANGE, CONTINUOUS_RANGE
        note = f"continuous joint {name!r}: no position limits (range ±{CONTINUOUS_RANGE:g} rad)"
    return {k: table[k] for k in ("min", "max", "max_velocity") if k in table}, note


def read_urdf_limits(path: str | os.PathLike[str]) -> UrdfLimits:
    """Read the joint limits of a URDF file (see the module rules).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.urdf`` file (plain URDF; expand xacro files first).

    Returns
    -------
    UrdfLimits

    Raises
    ------
    InvalidInput
        Malformed XML, a DOCTYPE, xacro, a joint without name or type, an unknown joint type,
        a non-numeric limit; one line naming the file and the line.
    OSError
        When the file cannot be read.
    """
    path = Path(path)
    robot_name, parsed = _parse(path.read_bytes(), path)
    joints: dict[str, dict[str, float]] = {}
    notes: list[str] = []
    for joint in parsed:
        name = joint.attrs.get("name")
        kind = joint.attrs.get("type")
        if not name or not kind:
            missing = "name" if not name else "type"
            raise InvalidInput(f"{path}:{joint.line}: <joint> has no {missing} attribute")
        if name in joints:
            raise InvalidInput(f"{path}:{joint.line}: joint {name!r} is defined twice")
        if kind in _SKIPPED:
            notes.append(f"skipped {kind} joint {name!r}")
            continue
        if kind not in _MOVABLE:
            raise InvalidInput(
                f"{path}:{joint.line}: joint {name!r} has unknown type {kind!r} (URDF types: "
                f"{', '.join(_MOVABLE + _SKIPPED)})"
            )
        if joint.mimic:
            notes.append(f"skipped mimic joint {name!r} (it follows another joint)")
            continue
        table, note = _joint_table(joint, path)
        joints[name] = table
        if note:
            notes.append(note)
    return UrdfLimits(robot_name, joints, tuple(notes), path)
