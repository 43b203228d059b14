"""Shared input validation: every public entry point turns bad input into :class:`InvalidInput`.

These helpers never let a numpy traceback or a silent NaN through. Each takes the argument's
public name so that the message says which argument broke which rule. They are internal
(underscore module) but other ``trajectory`` modules (file formats, config) may use them.

Examples
--------
>>> float_array([1, 2], "times", ndim=1)
array([1., 2.])
>>> float_array([[1, 2], [3]], "positions", ndim=2)
Traceback (most recent call last):
...
trajectory.errors.InvalidInput: positions must be a rectangular array of numbers: row 1 has 1 ...
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajectory.errors import InvalidInput

__all__ = [
    "default_joint_names",
    "finite_number",
    "float_array",
    "joint_names_or_default",
    "joint_vector",
    "nondecreasing_times",
    "positive_vector",
    "readonly",
    "strictly_increasing",
]

FloatArray = NDArray[np.float64]


def readonly(array: FloatArray) -> FloatArray:
    """Return ``array`` marked read-only (in place) for storage inside immutable objects."""
    array.flags.writeable = False
    return array


def finite_number(text: str, where: str, *, not_number: str, not_finite: str) -> float:
    """The finite number a file spells as ``text`` (``1_5`` is refused, not read as 15).

    Parameters
    ----------
    text : str
        The number as written.
    where : str
        Where it was read (file, line, item), the start of the message.
    not_number, not_finite : str
        What the message says after ``where`` and before ``repr(text)``, e.g.
        ``" must be a number, got "``.

    Raises
    ------
    InvalidInput
        ``where + not_number + repr(text)``, or ``where + not_finite + repr(text)``.
    """
    try:
        if "_" in text:  # float() reads '1_5' as 15: a typo must not become a value
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise InvalidInput(f"{where}{not_number}{text!r}") from None
    if not math.isfinite(value):
        raise InvalidInput(f"{where}{not_finite}{text!r}")
    return value


def float_array(
    value: ArrayLike,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
    copy: bool = True,
) -> FloatArray:
    """Convert ``value`` to a float64 array, checking dimensions, shape and finiteness.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        Argument name used in messages.
    ndim : int, optional
        Required number of dimensions.
    shape : tuple of (int or None), optional
        Required shape; ``None`` entries match any length. Implies ``ndim``.
    finite : bool
        Reject NaN and infinities (default).
    copy : bool
        Always return a new array (default); False avoids a copy of float64 input, for
        arrays that are only read.

    Returns
    -------
    ndarray of float64
        A new array (never a view of the caller's data unless ``copy=False``).

    Raises
    ------
    InvalidInput
        Ragged, non-numeric, wrongly shaped or non-finite input.
    """
    if isinstance(value, (str, bytes)):
        raise InvalidInput(f"{name} must be numbers, got the string {value!r}")
    try:
        array = np.array(value, dtype=np.float64) if copy else np.asarray(value, np.float64)
    except (ValueError, TypeError) as exc:
        raise InvalidInput(
            f"{name} must be a rectangular array of numbers: {_why_not_rectangular(value, exc)}"
        ) from None
    if shape is not None:
        ndim = len(shape)
    if ndim is not None and array.ndim != ndim:
        raise InvalidInput(
            f"{name} must have {ndim} dimension(s), got shape {array.shape}"
            + (" (use reshape(-1, 1) for a single joint)" if ndim == 2 and array.ndim == 1 else "")
        )
    if shape is not None:
        for axis, (want, got) in enumerate(zip(shape, array.shape, strict=True)):
            if want is not None and want != got:
                expected = tuple("*" if s is None else s for s in shape)
                raise InvalidInput(
                    f"{name} must have shape {expected}, got {array.shape} "
                    f"(axis {axis} has length {got}, expected {want})"
                )
    if finite and not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        where = "".join(f"[{int(i)}]" for i in bad)
        raise InvalidInput(
            f"{name} must be finite, but {name}{where} = {float(array[tuple(bad)])} "
            "(NaN or infinite)"
        )
    return array


def _why_not_rectangular(value: object, exc: Exception) -> str:
    """Name the first row whose length differs from row 0, or the first non-numeric cell."""
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        lengths = [
            len(row) if isinstance(row, Sequence) and not isinstance(row, (str, bytes)) else None
            for row in value
        ]

        def size(n: int | None) -> str:
            return "a single value" if n is None else f"{n} entries"

        for i, n in enumerate(lengths):
            if n != lengths[0]:
                return f"row {i} has {size(n)}, row 0 has {size(lengths[0])}"
        for i, row in enumerate(value):
            cells = row if isinstance(row, Sequence) and not isinstance(row, str) else [row]
            for j, cell in enumerate(cells):
                try:
                    float(cell)
                except (TypeError, ValueError):
                    where = f"[{i}][{j}]" if cells is row else f"[{i}]"
                    return f"entry {where} is {cell!r}"
    return str(exc)


def joint_vector(value: ArrayLike, name: str, n_joints: int) -> FloatArray:
    """A finite per-joint vector ``(J,)``; a scalar is broadcast to every joint."""
    array = float_array(value, name)
    if array.ndim == 0:
        return np.full(n_joints, float(array))
    if array.shape != (n_joints,):
        raise InvalidInput(
            f"{name} must be a scalar or have shape ({n_joints},) (one per joint), "
            f"got {array.shape}"
        )
    return array


def positive_vector(
    value: ArrayLike, name: str, n_joints: int, joint_names: Sequence[str] | None = None
) -> FloatArray:
    """A finite per-joint vector whose entries are all > 0."""
    array = joint_vector(value, name, n_joints)
    bad = np.flatnonzero(~(array > 0))
    if bad.size:
        j = int(bad[0])
        label = f" (joint {joint_names[j]!r})" if joint_names is not None else ""
        raise InvalidInput(f"{name}[{j}]{label} = {float(array[j])} must be > 0")
    return array


def knots_and_positions(
    times: ArrayLike, positions: ArrayLike, *, copy: bool = True
) -> tuple[FloatArray, FloatArray]:
    """``times (K,)`` and ``positions (K, J)`` as float arrays, ``K >= 2`` and ``J >= 1``
    (``copy`` as in :func:`float_array`).

    The order of the times is not checked here (callers decide strict or non-decreasing).

    Raises
    ------
    InvalidInput
        NaN/inf, ragged input, fewer than two knots, row count unlike ``len(times)``, no
        joint column.
    """
    t = float_array(times, "times", ndim=1, copy=copy)
    if t.shape[0] < 2:
        raise InvalidInput(f"times must have at least 2 knots, got {t.shape[0]}")
    p = float_array(positions, "positions", ndim=2, copy=copy)
    if p.shape[0] != t.shape[0]:
        raise InvalidInput(
            f"positions has {p.shape[0]} rows but times has {t.shape[0]} knots "
            "(positions must be (K, J) with K = len(times))"
        )
    if p.shape[1] < 1:
        raise InvalidInput(f"positions must have at least one joint column, got shape {p.shape}")
    return t, p


def strictly_increasing(times: FloatArray, name: str) -> None:
    """Raise unless ``times`` (1-D) is strictly increasing."""
    diff = np.diff(times)
    bad = np.flatnonzero(~(diff > 0))
    if bad.size:
        k = int(bad[0])
        raise InvalidInput(
            f"{name} must be strictly increasing, but {name}[{k + 1}] = {float(times[k + 1])} "
            f"<= {name}[{k}] = {float(times[k])}"
        )


def nondecreasing_times(times: FloatArray, name: str) -> None:
    """Raise unless ``times`` (1-D) is non-decreasing."""
    diff = np.diff(times)
    bad = np.flatnonzero(~(diff >= 0))
    if bad.size:
        k = int(bad[0])
        raise InvalidInput(
            f"{name} must be non-decreasing, but {name}[{k + 1}] = {float(times[k + 1])} "
            f"< {name}[{k}] = {float(times[k])}"
        )


def default_joint_names(n_joints: int) -> tuple[str, ...]:
    """``("j0", "j1", ...)``."""
    return tuple(f"j{j}" for j in range(n_joints))


def joint_names_or_default(
    joint_names: Sequence[str] | None, n_joints: int, name: str = "joint_names"
) -> tuple[str, ...]:
    """Validate ``joint_names`` (``n_joints`` unique non-empty strings) or make the default."""
    if joint_names is None:
        return default_joint_names(n_joints)
    if isinstance(joint_names, str):
        raise InvalidInput(f"{name} must be a sequence of strings, got the string {joint_names!r}")
    names = tuple(joint_names)
    if len(names) != n_joints:
        raise InvalidInput(f"{name} has {len(names)} entries but there are {n_joints} joints")
    for j, joint in enumerate(names):
        if not isinstance(joint, str) or not joint:
            raise InvalidInput(f"{name}[{j}] must be a non-empty string, got {joint!r}")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InvalidInput(f"{name} must be unique, but {dup!r} appears more than once")
    return names
