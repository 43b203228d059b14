"""hermite-motion trajectories: cubic Hermite joint motion that provably respects joint limits.

Public API (see each object's docstring):

- :class:`CubicHermite`, the one trajectory type, and :class:`Motion`, the sampling protocol
  every consumer types its input as; :class:`Sampler` / :class:`HermiteSampler` for per-tick
  streaming.
- :func:`tangents`: knot velocities ("monotone", "catmull-rom", "c2", "zero").
- :class:`JointLimits`, :func:`check` → :class:`LimitReport` of :class:`LimitEntry` per joint
  and :class:`Quantity`.
- :func:`plan`: waypoints + limits → a trajectory that passes :func:`check`.
- :func:`retime`: the fastest timing (minimum-time knot times, or time-optimal along the
  path) → :class:`RetimeResult`; :class:`PathMotion` is the path-mode motion.
- Errors in :mod:`trajectory.errors` (the root of the project's error tree).

The names load their modules on first use, so that ``import trajectory.errors`` (the base of
every layer's errors) loads no numpy.

Examples
--------
>>> import trajectory as tj
>>> limits = tj.JointLimits([[-3, 3], [-3, 3]], velocity=2.0, acceleration=5.0)
>>> traj = tj.plan([[0, 0], [1, -1], [2, 0]], limits)
>>> tj.check(traj, limits).ok
True
"""

from __future__ import annotations

import functools
import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from trajectory.config import BusConfig, JointConfig, RobotConfig, load_config
    from trajectory.errors import Infeasible, InvalidInput, LimitViolation, TrajectoryError
    from trajectory.hermite import CubicHermite, HermiteSampler, Motion, Sampler
    from trajectory.limits import (
        JointLimits,
        LimitEntry,
        LimitReport,
        Quantity,
        SegmentExtrema,
        check,
        segment_extrema,
    )
    from trajectory.planning import plan
    from trajectory.retime import PathMotion, RetimeResult, SolverStats, retime
    from trajectory.tangents import TANGENT_METHODS, tangents
    from trajectory.trajectory_json import read_trajectory, write_trajectory
    from trajectory.waypoints import Waypoints, read_waypoints, write_waypoints

__all__ = [
    "TANGENT_METHODS",
    "BusConfig",
    "CubicHermite",
    "HermiteSampler",
    "Infeasible",
    "InvalidInput",
    "JointConfig",
    "JointLimits",
    "LimitEntry",
    "LimitReport",
    "LimitViolation",
    "Motion",
    "PathMotion",
    "Quantity",
    "RetimeResult",
    "RobotConfig",
    "Sampler",
    "SegmentExtrema",
    "SolverStats",
    "TrajectoryError",
    "Waypoints",
    "check",
    "load_config",
    "plan",
    "read_trajectory",
    "read_waypoints",
    "retime",
    "segment_extrema",
    "tangents",
    "write_trajectory",
    "write_waypoints",
]

#: Module of each public name, loaded on first use (PEP 562): ``import trajectory.errors``
#: (which drivers and sim do for the error tree) costs no numpy.
_MODULES = {
    "BusConfig": "trajectory.config",
    "CubicHermite": "trajectory.hermite",
    "HermiteSampler": "trajectory.hermite",
    "Infeasible": "trajectory.errors",
    "InvalidInput": "trajectory.errors",
    "JointConfig": "trajectory.config",
    "JointLimits": "trajectory.limits",
    "LimitEntry": "trajectory.limits",
    "LimitReport": "trajectory.limits",
    "LimitViolation": "trajectory.errors",
    "Motion": "trajectory.hermite",
    "PathMotion": "trajectory.retime",
    "Quantity": "trajectory.limits",
    "RetimeResult": "trajectory.retime",
    "RobotConfig": "trajectory.config",
    "Sampler": "trajectory.hermite",
    "SegmentExtrema": "trajectory.limits",
    "SolverStats": "trajectory.retime",
    "TANGENT_METHODS": "trajectory.tangents",
    "TrajectoryError": "trajectory.errors",
    "Waypoints": "trajectory.waypoints",
    "check": "trajectory.limits",
    "load_config": "trajectory.config",
    "plan": "trajectory.planning",
    "read_trajectory": "trajectory.trajectory_json",
    "read_waypoints": "trajectory.waypoints",
    "retime": "trajectory.retime",
    "segment_extrema": "trajectory.limits",
    "tangents": "trajectory.tangents",
    "write_trajectory": "trajectory.trajectory_json",
    "write_waypoints": "trajectory.waypoints",
}


def __getattr__(name: str) -> Any:
    """Import the module of public ``name`` (or the submodule ``name``) on first use."""
    module = _MODULES.get(name)
    if module is None:
        try:
            return importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _FunctionAndModule:
    """The function ``name`` of the submodule ``name``, that is also that submodule.

    Calling it calls the function (its name, docstring and signature are the function's);
    any other attribute is the submodule's, so ``import trajectory.retime.reach`` followed
    by ``trajectory.retime.reach`` works as for any package.
    """

    def __init__(self, module: types.ModuleType, function: Any) -> None:
        self._module = module
        self._function = function
        functools.update_wrapper(self, function)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._function(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        if name in ("_module", "_function"):  # not set yet (copy, pickle)
            raise AttributeError(name)
        return getattr(self._module, name)

    def __repr__(self) -> str:
        return repr(self._function)


class _FunctionNamedLikeItsModule:
    """A package attribute that is the function ``name`` of the submodule ``name``.

    The import system binds a loaded submodule to the package attribute of its name; this
    keeps ``trajectory.tangents`` and ``trajectory.retime`` the functions, as they were when
    the package imported them eagerly, while their submodules stay reachable as attributes
    (:class:`_FunctionAndModule`). Binding the submodule itself is ignored; any other value
    (a test's monkeypatch, say) replaces the function until it is deleted.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.override = f"_override_{name}"
        self.both = f"_function_and_module_{name}"

    def __get__(self, module: types.ModuleType | None, owner: type) -> Any:
        if module is None:
            return self
        if self.override in module.__dict__:
            return module.__dict__[self.override]
        if self.both not in module.__dict__:
            sub = importlib.import_module(f"{__name__}.{self.name}")
            module.__dict__[self.both] = _FunctionAndModule(sub, getattr(sub, self.name))
        return module.__dict__[self.both]

    def __set__(self, module: types.ModuleType, value: Any) -> None:
        if getattr(value, "__name__", None) != f"{__name__}.{self.name}":
            module.__dict__[self.override] = value

    def __delete__(self, module: types.ModuleType) -> None:
        module.__dict__.pop(self.override, None)


class _Package(types.ModuleType):
    """The package's module type: see :class:`_FunctionNamedLikeItsModule`."""

    tangents = _FunctionNamedLikeItsModule()
    retime = _FunctionNamedLikeItsModule()


sys.modules[__name__].__class__ = _Package
