"""Shared helpers for the file formats: reading text, strict JSON parsing with key paths.

Internal to :mod:`trajectory`: used by :mod:`trajectory.waypoints` and
:mod:`trajectory.trajectory_json`. Every failure is an :class:`InvalidInput` naming the file
and the key path (``positions[3][1]``) or the line and column of a JSON syntax error.

Examples
--------
>>> from pathlib import Path
>>> load_json_object('{"a": [1, 2.5]}', Path("x.json"))
{'a': [1, 2.5]}
>>> load_json_object('{"a": NaN}', Path("x.json"))
Traceback (most recent call last):
...
trajectory.errors.InvalidInput: x.json: NaN is not allowed (values must be finite numbers)
>>> json_numbers([1, True], "times", Path("x.json"))
Traceback (most recent call last):
...
trajectory.errors.InvalidInput: x.json: times[1] must be a number, got True
"""

from __future__ import annotations

import difflib
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from trajectory.errors import InvalidInput

__all__ = [
    "json_check_keys",
    "json_names",
    "json_number_rows",
    "json_numbers",
    "load_json_object",
    "read_text",
]


def read_text(path: Path) -> str:
    """The UTF-8 text of *path* (a leading BOM, as spreadsheets write, is dropped)."""
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig")  # tolerate the BOM spreadsheet programs write
    except UnicodeDecodeError as exc:
        raise InvalidInput(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def _reject_constant(name: str) -> float:
    raise InvalidInput(f"{name} is not allowed (values must be finite numbers)")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise InvalidInput(f"key {key!r} appears twice in the same object")
        out[key] = value
    return out


def _finite_int(digits: str) -> int:
    n_digits = len(digits.lstrip("-"))
    # (more than 309 digits always overflows; int() of over 4300 digits would raise itself)
    if n_digits > 309 or abs(value := int(digits)) > _FLOAT_MAX:
        shown = digits if len(digits) <= 12 else f"{digits[:10]}... ({n_digits} digits)"
        raise InvalidInput(f"the integer {shown} is too large for a floating-point number")
    return value


_FLOAT_MAX = int(sys.float_info.max)


def load_json_object(text: str, path: Path) -> Mapping[str, Any]:
    """Parse JSON text that must be an object (internal helper).

    NaN/Infinity and a key repeated within one object (which ``json`` would silently resolve
    to its last value) are refused.
    """
    try:
        data = json.loads(
            text,
            parse_constant=_reject_constant,
            parse_int=_finite_int,
            object_pairs_hook=_unique_keys,
        )
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    except RecursionError:
        raise InvalidInput(f"{path}: invalid JSON: nested too deeply") from None
    except InvalidInput as exc:
        raise InvalidInput(f"{path}: {exc}") from None
    if not isinstance(data, dict):
        raise InvalidInput(
            f"{path}: the top level must be a JSON object, got {type(data).__name__}"
        )
    return data


def json_number_rows(value: object, key: str, path: Path) -> list[list[float]]:
    """A list of lists of JSON numbers (not booleans) as floats (internal helper)."""
    if not isinstance(value, list):
        raise InvalidInput(f"{path}: {key} must be a list of rows, got {type(value).__name__}")
    rows = []
    for k, row in enumerate(value):
        rows.append(json_numbers(row, f"{key}[{k}]", path))
    return rows


def json_numbers(value: object, key: str, path: Path) -> list[float]:
    """A list of JSON numbers (not booleans) as floats (internal helper)."""
    if not isinstance(value, list):
        raise InvalidInput(f"{path}: {key} must be a list of numbers, got {type(value).__name__}")
    out = []
    for i, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise InvalidInput(f"{path}: {key}[{i}] must be a number, got {x!r}")
        out.append(float(x))
    return out


def json_names(value: object, key: str, path: Path) -> list[str]:
    """A list of non-empty strings (internal helper)."""
    if not isinstance(value, list) or not all(isinstance(n, str) and n for n in value):
        raise InvalidInput(f"{path}: {key} must be a list of non-empty strings, got {value!r}")
    return list(value)


def json_check_keys(
    obj: Mapping[str, Any], allowed: Sequence[str], required: Sequence[str], where: str
) -> None:
    """Refuse unknown keys and require *required* ones (internal helper)."""
    for key in obj:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InvalidInput(
                f"{where}: unknown key {key!r}{hint} (allowed: {', '.join(allowed)})"
            )
    for key in required:
        if key not in obj:
            raise InvalidInput(f"{where}: missing required key {key!r}")
