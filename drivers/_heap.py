"""The heap kept out of the garbage collector while a real-time loop runs.

A full collection walks every object of the process: in a program that has built a large
heap before it streams (a test suite, a learning framework) it stalls the loop for
hundreds of ms, longer than any read-failure window. :func:`frozen_heap` moves the objects
that exist when a block starts to the collector's permanent generation (``gc.freeze``) and
back when it ends; the objects the block creates are collected as usual. A heap frozen
already (by the program, or an outer block) is left as it is.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["frozen_heap"]


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Keep every object that exists now out of the garbage collector while the block runs.

    Examples
    --------
    >>> import gc
    >>> with frozen_heap():
    ...     gc.get_freeze_count() > 0
    True
    >>> gc.get_freeze_count()
    0
    """
    if gc.get_freeze_count():
        yield
        return
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
