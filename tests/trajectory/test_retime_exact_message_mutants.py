"""The whole message of a stalled path-mode profile (:func:`trajectory.retime.exact.
profile_from_b`), found by mutation testing (``tools/mutation.py retime``) after
``test_retime_exact_mutants.py`` checked only parts of it.

Oracle: the message written out by hand for a profile at rest at s = 0.5 and s = 2.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajectory.errors import Infeasible
from trajectory.retime.exact import profile_from_b


def test_the_stalled_profile_message_says_what_to_do() -> None:
    s = np.array([0.0, 0.5, 2.0, 3.0])
    with pytest.raises(Infeasible) as info:
        profile_from_b(
            s, np.zeros(3, dtype=np.intp), np.array([1.0, 0.0, 0.0, 1.0]), np.diff(s), 1.0
        )
    assert str(info.value) == (
        "the path speed is zero at two consecutive grid points (s = 0.5 and 2): a constant "
        "path acceleration cannot leave a stop within one grid interval; use more "
        "gridpoints (at least two intervals per segment that starts and ends at rest)"
    )
