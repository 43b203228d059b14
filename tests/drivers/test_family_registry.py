"""A servo family is its folders: ``drivers/<name>/family.py`` and ``sim/<name>/``.

Nothing outside a family's own folders may branch on a family's name (the AST check
below), and a family the registry has never seen plugs in by its name alone.
"""

from __future__ import annotations

import ast
import dataclasses
import sys
import types
from pathlib import Path

import pytest

import drivers.family
import trajectory.config_model
from drivers.family import driver_family, known_models, make_bus
from sim.chain import family_for
from trajectory.config_model import FAMILIES
from trajectory.errors import InvalidInput

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", FAMILIES)
def test_each_family_answers_for_its_own_name(name: str) -> None:
    assert driver_family(name).name == name
    assert family_for(name).name == name
    assert (ROOT / "drivers" / name / "family.py").is_file()
    family = driver_family(name)
    for field in ("bus", "wire_cycle_time", "scan", "models", "baud_rates"):
        assert family.load(field) is not None, field  # every named piece exists
    assert family.load("bus").__module__ == f"drivers.{name}.bus"


def test_an_unknown_family_is_refused_naming_the_choices() -> None:
    with pytest.raises(InvalidInput, match=r"family 'acme'.*dynamixel, feetech") as info:
        driver_family("acme")
    assert info.value.argument == "family"


def _family_name_comparisons(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            names = [o.value for o in operands if isinstance(o, ast.Constant)]
            found += [f"{path.relative_to(ROOT)}:{node.lineno} compares with {n!r}"
                      for n in names if n in FAMILIES]  # fmt: skip
    return found


def test_no_code_outside_a_family_folder_branches_on_a_family_name() -> None:
    family_folders = {ROOT / pkg / name for pkg in ("drivers", "sim") for name in FAMILIES}
    offenders = []
    for package in ("drivers", "sim", "hermite", "trajectory"):
        for path in sorted((ROOT / package).rglob("*.py")):
            if not any(folder in path.parents for folder in family_folders):
                offenders += _family_name_comparisons(path)
    assert offenders == []


def test_the_ast_check_sees_a_branch_on_a_family_name(tmp_path: Path) -> None:
    probe = ROOT / "drivers" / "_probe_for_test.py"
    try:
        probe.write_text('def f(family):\n    return family == "feetech"\n')
        assert _family_name_comparisons(probe) == [
            "drivers/_probe_for_test.py:2 compares with 'feetech'"
        ]
    finally:
        probe.unlink()


def test_a_new_family_plugs_in_by_its_folder_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    made = []

    acme = types.ModuleType("drivers.acme.bus")

    def acme_bus(config: object, **options: object) -> str:
        made.append((config, options))
        return "acme bus"

    acme.AcmeBus = acme_bus  # type: ignore[attr-defined]
    acme.MODELS = {"A1": None}  # type: ignore[attr-defined]
    family = dataclasses.replace(
        driver_family("feetech"),
        name="acme",
        bus="drivers.acme.bus:AcmeBus",
        models="drivers.acme.bus:MODELS",
    )
    module = types.ModuleType("drivers.acme.family")
    module.FAMILY = family  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "drivers.acme", types.ModuleType("drivers.acme"))
    monkeypatch.setitem(sys.modules, "drivers.acme.family", module)
    monkeypatch.setitem(sys.modules, "drivers.acme.bus", acme)
    monkeypatch.setattr(trajectory.config_model, "FAMILIES", (*FAMILIES, "acme"))
    config = types.SimpleNamespace(bus=types.SimpleNamespace(family="acme"))
    assert make_bus(config, watchdog=None, port="/dev/x") == "acme bus"  # type: ignore[arg-type]
    assert made == [(config, {"port": "/dev/x"})]  # no watchdog= for a family without one
    assert known_models("acme") == ("A1",)
    assert drivers.family.driver_family("acme") is family
