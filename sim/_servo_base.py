"""What every simulated servo family shares: constructor checks, faults, register walks.

Each family's servo class passes its own model table and highest ID to
:func:`servo_model`; a bad argument is a :class:`~sim.errors.SimConfigError` naming the
servo, the argument and what is allowed. :class:`FaultSubject` holds the faults the chain
gives a servo; a fault window counts from ``fault_epoch`` (chain time, s).
:func:`covered_items` walks the items a register access covers, for the families' write
compilers.

Examples
--------
>>> from drivers.dynamixel.models import MODELS
>>> [(k, item.name if item else None, first, take)
...  for k, item, first, take in covered_items(MODELS["XM430-W350"], 12, 3)]
[(0, 'secondary_id', 0, 1), (1, 'protocol_type', 0, 1), (2, None, 0, 1)]
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TypeVar

from drivers.registers import R, RegisterTable
from sim.errors import SimConfigError
from sim.faults import Faults

__all__ = ["FaultSubject", "covered_items", "servo_model"]

_M = TypeVar("_M")


def servo_model(
    models: Mapping[str, _M], model: str | _M, servo_id: int, *, max_id: int, family: str = ""
) -> _M:
    """The model of a new simulated servo (``model``: a name in ``models`` or a model).

    Parameters
    ----------
    models : Mapping[str, model]
        The family's models by name.
    model : str or model
    servo_id : int
        Must be in ``0..max_id``.
    max_id : int
    family : str
        Family name for the message (``"Feetech "``; empty for the default family).

    Raises
    ------
    sim.errors.SimConfigError
        Unknown model name, or ID out of range.
    """
    if isinstance(model, str):
        if model not in models:
            raise SimConfigError(
                f"servo {servo_id}: unknown {family}model {model!r}; known: {', '.join(models)}",
                argument="model",
            )
        model = models[model]
    if not 0 <= servo_id <= max_id:
        raise SimConfigError(
            f"servo ID must be in 0-{max_id}, got {servo_id!r}", argument="servo_id"
        )
    return model


class FaultSubject:
    """Base of the simulated servos: the faults the chain set, and whether one is active.

    Subclasses set ``uid`` and call :meth:`_init_faults` in ``__init__``.
    """

    uid: int

    def _init_faults(self) -> None:
        self._faults = Faults()
        #: Chain time at which fault windows start counting (set by the chain), s.
        self.fault_epoch = 0.0
        self._fault_kinds: frozenset[str] = frozenset()

    @property
    def faults(self) -> Faults:
        """The faults this servo is subject to (set by the chain)."""
        return self._faults

    @faults.setter
    def faults(self, faults: Faults) -> None:
        self._faults = faults
        self._fault_kinds = frozenset(
            e.kind for e in faults.events if e.ids is None or self.uid in e.ids
        )

    def _fault(self, kind: str, t: float) -> bool:
        """Whether a fault of ``kind`` is active on this servo at chain time ``t`` (s)."""
        return kind in self._fault_kinds and self._faults.active(
            kind, self.uid, t - self.fault_epoch
        )


def covered_items(
    table: RegisterTable[R], address: int, length: int
) -> Iterator[tuple[int, R | None, int, int]]:
    """The items ``length`` bytes at ``address`` cover, in address order.

    Yields ``(offset, item, first, take)``: the index of the item's first covered byte in
    the access, the item, its first covered byte (0 = its own first) and how many bytes
    are covered. A reserved byte yields ``(offset, None, 0, 1)``.
    """
    k = 0
    while k < length:
        item = table.item_at(address + k)
        if item is None:
            yield k, None, 0, 1
            k += 1
            continue
        first = address + k - item.address
        take = min(item.size - first, length - k)
        yield k, item, first, take
        k += take
