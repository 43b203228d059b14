"""``trajectory.retime`` and ``trajectory.tangents``: each the function and its submodule.

Oracles: ``sys.modules`` (what the import system loaded) and the functions' own modules.
"""

from __future__ import annotations

import importlib
import inspect
import sys

import numpy as np
import pytest

import trajectory as tj


def test_a_submodule_of_retime_imports_and_is_an_attribute() -> None:
    import trajectory.retime.reach

    # (mypy reads ``trajectory.retime`` as the function only)
    assert trajectory.retime.reach is sys.modules["trajectory.retime.reach"]  # type: ignore[attr-defined]
    from trajectory.retime import reach

    assert reach is sys.modules["trajectory.retime.reach"]


@pytest.mark.parametrize("name", ["retime", "tangents"])
def test_the_package_attribute_calls_the_function_of_the_submodule(name: str) -> None:
    module = importlib.import_module(f"trajectory.{name}")
    function = getattr(module, name)
    attribute = getattr(tj, name)
    assert attribute is getattr(tj, name)
    assert attribute.__doc__ == function.__doc__
    assert inspect.signature(attribute) == inspect.signature(function)
    assert attribute.__all__ == module.__all__  # any other name is the submodule's


def test_calling_the_package_attributes_gives_the_functions_results() -> None:
    limits = tj.JointLimits([[-3, 3]], velocity=2.0, acceleration=5.0)
    traj = tj.plan([[0.0], [1.0], [0.5]], limits)
    by_package = tj.retime(traj, limits, mode="knots")
    by_module = sys.modules["trajectory.retime"].retime(traj, limits, mode="knots")
    t = np.linspace(0.0, by_module.duration, 50)
    assert by_package.duration == by_module.duration
    np.testing.assert_array_equal(
        by_package.trajectory.position(t), by_module.trajectory.position(t)
    )
    times = [0.0, 1.0, 2.0]
    positions = [[0.0], [1.0], [0.0]]
    np.testing.assert_array_equal(
        tj.tangents(times, positions, "c2"),
        sys.modules["trajectory.tangents"].tangents(times, positions, "c2"),
    )


def test_a_monkeypatched_function_replaces_it_until_undone(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    original = tj.retime

    def fake(*args: object, **kwargs: object) -> str:
        return "fake"

    monkeypatch.setattr(tj, "retime", fake)
    assert tj.retime is fake
    monkeypatch.undo()
    assert tj.retime is original
