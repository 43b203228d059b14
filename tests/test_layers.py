"""The layers: ``hermite`` → ``sim`` → ``drivers`` → ``trajectory``; nothing imports upward.

Read from the source (AST), so every import counts: module level, inside functions (lazy),
under ``if TYPE_CHECKING:``, relative, and ``importlib.import_module("...")`` with a literal
name. The rules:

- ``trajectory`` imports none of ``drivers``, ``sim``, ``hermite``;
- ``drivers`` imports neither ``sim`` nor ``hermite``;
- ``sim`` does not import ``hermite``, and imports only the I/O-free parts of ``drivers``
  (:data:`SIM_MAY_USE`: codecs, control tables, units, errors, the bus protocol types and
  the clock) — except its façade for users' tests (:data:`SIM_FACADE`), which runs the real
  driver;
- ``hermite`` composes all three.

A program that *spawns* a command of a higher layer (``sim/pty.py`` runs ``python -m hermite
sim serve`` as a subprocess for users who want a pty) imports nothing: it is not counted.

The checker checks itself: synthetic modules with an upward import must be reported.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Bottom first: a module may import its own layer and those before it.
LAYERS = ("trajectory", "drivers", "sim", "hermite")

#: Modules of sim that may import all of drivers (the façade for users' tests).
SIM_FACADE = frozenset({"sim.arm", "sim.pytest_plugin"})

#: What the rest of sim may import from drivers: I/O-free modules, at the top of drivers
#: or in a servo family's folder (``drivers.<family>.protocol`` and so on).
SIM_MAY_USE = frozenset(
    {"bus", "clock", "control_table", "errors", "models", "protocol", "registers", "units"}
)

#: Of those, the ones that are a family's at ``drivers.<family>.<name>`` (``drivers.bus``
#: is the protocol the streamer talks to; ``drivers.dynamixel.bus`` is the real bus).
#: (``models``: a family's servo models, plain data like its control tables.)
FAMILY_MAY_USE = frozenset({"control_table", "errors", "models", "protocol", "units"})


@dataclass(frozen=True)
class Violation:
    """An import that goes against the layers."""

    module: str
    line: int
    imported: str
    rule: str

    def __str__(self) -> str:
        return f"{self.module}:{self.line} imports {self.imported}: {self.rule}"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` in *module*."""
    if level == 0:
        return name or ""
    package = module.split(".") if is_package else module.split(".")[:-1]
    base = package[: len(package) - (level - 1)]
    return ".".join([*base, name] if name else base)


def imports_of(module: str, source: str, *, is_package: bool = False) -> list[tuple[int, str]]:
    """Every module *source* imports, anywhere in it: ``(line, absolute module name)``.

    ``from a import b`` yields ``a.b`` (``b`` may be a module); a literal
    ``importlib.import_module("x")`` or ``__import__("x")`` yields ``x``.
    """
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_package, node.level, node.module)
            found += [
                (node.lineno, f"{base}.{alias.name}" if alias.name != "*" else base)
                for alias in node.names
            ]
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            first = node.args[0]
            if (
                called in ("import_module", "__import__")
                and isinstance(first, ast.Constant)
                and isinstance(first.value, str)
            ):
                found.append((node.lineno, first.value))
    return found


#: The servo families: the folders of drivers/ with a protocol codec of their own.
FAMILY_FOLDERS = frozenset(
    p.name for p in (ROOT / "drivers").iterdir() if (p / "protocol.py").is_file()
)


def _sim_may_use(imported: str) -> bool:
    parts = imported.split(".")
    if len(parts) >= 2 and parts[1] in SIM_MAY_USE:
        return True  # drivers.errors, drivers.control_table.X, ...
    # drivers.<family>.protocol...; not drivers.streamer.errors (a name in an I/O module)
    return len(parts) >= 3 and parts[1] in FAMILY_FOLDERS and parts[2] in FAMILY_MAY_USE


_SIM_RULE = (
    "sim imports only the I/O-free parts of drivers (codecs, tables, units, errors, bus "
    "types, clock); only sim.arm and sim.pytest_plugin may use the real driver"
)


def violations(module: str, source: str, *, is_package: bool = False) -> list[Violation]:
    """The imports of *module* (its *source*) that break the layers."""
    layer = module.split(".")[0]
    if layer not in LAYERS:
        return []
    rank = LAYERS.index(layer)
    out = []
    for line, imported in imports_of(module, source, is_package=is_package):
        top = imported.split(".")[0]
        if top not in LAYERS or top == layer:
            continue
        if LAYERS.index(top) > rank:
            out.append(Violation(module, line, imported, f"{layer} must not import {top}"))
        elif (
            layer == "sim"
            and top == "drivers"
            and module not in SIM_FACADE
            and not _sim_may_use(imported)
        ):
            out.append(Violation(module, line, imported, _SIM_RULE))
    return out


def _project_modules() -> list[Path]:
    return sorted(p for layer in LAYERS for p in (ROOT / layer).rglob("*.py"))


def test_every_layer_has_modules() -> None:
    names = {_module_name(p).split(".")[0] for p in _project_modules()}
    assert names == set(LAYERS)


def test_nothing_imports_upward() -> None:
    found = [
        str(v)
        for path in _project_modules()
        for v in violations(
            _module_name(path), path.read_text(encoding="utf-8"), is_package=_is_package(path)
        )
    ]
    assert found == [], "\n".join(found)


# --------------------------------------------------------------------------- the checker


@pytest.mark.parametrize(
    ("module", "source", "imported"),
    [
        ("trajectory.fake", "import drivers\n", "drivers"),
        ("trajectory.fake", "from sim.chain import SimulatedChain\n", "sim.chain.SimulatedChain"),
        ("drivers.fake", "def f():\n    from sim import SimulatedChain\n", "sim.SimulatedChain"),
        (
            "drivers.fake",
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from hermite import main\n",
            "hermite.main",
        ),
        ("sim.fake", "import hermite.plan\n", "hermite.plan"),
        ("sim.fake", "from drivers import DynamixelBus\n", "drivers.DynamixelBus"),
        ("sim.fake", "from drivers.streamer import Streamer\n", "drivers.streamer.Streamer"),
        ("sim.fake", "from drivers.dynamixel.bus import X\n", "drivers.dynamixel.bus.X"),
        # a name that looks I/O-free, taken from an I/O module
        ("sim.fake", "from drivers.streamer import errors\n", "drivers.streamer.errors"),
        ("sim.fake", "from drivers.run_log import protocol\n", "drivers.run_log.protocol"),
        ("trajectory.fake", "import importlib\nimportlib.import_module('sim')\n", "sim"),
        ("drivers.fake", "mod = __import__('hermite.plan')\n", "hermite.plan"),
    ],
)
def test_the_checker_reports_an_upward_import(module: str, source: str, imported: str) -> None:
    found = violations(module, source)
    assert [v.imported for v in found] == [imported]


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("hermite.fake", "import sim, drivers, trajectory\nfrom drivers import Streamer\n"),
        ("sim.fake", "from drivers.errors import BusError\nfrom drivers import control_table\n"),
        ("sim.fake", "from drivers.dynamixel.protocol import encode\nimport drivers.clock\n"),
        ("sim.fake", "from drivers.feetech import control_table\n"),
        ("sim.arm", "from drivers import DynamixelBus, Streamer\n"),
        ("sim.pytest_plugin", "def f():\n    from drivers.streamer import Streamer\n"),
        ("drivers.fake", "from trajectory.errors import InvalidInput\n"),
        ("drivers.fake", "from . import errors\nfrom .bus import ServoBus\n"),
        # spawning a command of a higher layer is not importing it
        ("sim.fake", "cmd = [sys.executable, '-m', 'hermite', 'sim', 'serve']\n"),
        ("trajectory.fake", '"""Doctest:\n>>> import drivers\n"""\n'),
    ],
)
def test_the_checker_allows_downward_imports(module: str, source: str) -> None:
    assert violations(module, source) == []


def test_relative_imports_resolve_against_the_package() -> None:
    assert imports_of("drivers.dynamixel", "from .protocol import x", is_package=True) == [
        (1, "drivers.dynamixel.protocol.x")
    ]
    assert imports_of("drivers.dynamixel.bus", "from ..errors import y") == [
        (1, "drivers.errors.y")
    ]
