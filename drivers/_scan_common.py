"""What every family's bus scan shares: switching the adapter's rate, naming what answered.

A rate the adapter refuses is skipped, not fatal (``--baud all`` includes rates such as
4.5 Mbps that many adapters cannot do); a Model Number the family does not know is named
``"unknown (N)"``, not an error. Nothing here speaks a protocol.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from drivers.port import OPEN_ERRORS

__all__ = ["scanned_model", "switch_rate"]


def switch_rate(handler: Any, rate: int, on_skip: Callable[[int, str], object] | None) -> bool:
    """Set ``handler`` to ``rate`` bit/s; False, after ``on_skip(rate, reason)``, if refused."""
    try:
        ok = bool(handler.setBaudRate(rate))
        reason = "the adapter refused it"
    except OPEN_ERRORS as exc:
        ok, reason = False, f"the adapter refused it ({exc})"
    if not ok and on_skip is not None:
        on_skip(rate, reason)
    return ok


def scanned_model(lookup: Callable[[int], Any], number: int) -> str:
    """The model name of Model Number ``number`` (``lookup``: the family's ``model_by_number``)."""
    try:
        return str(lookup(number).name)
    except KeyError:
        return f"unknown ({number})"
