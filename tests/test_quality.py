"""Project-level checks that CI runs through the README's test command.

Lint, format, type and size checks run here so that the single test command in the README
is the whole of CI, and ``.ci/run`` cannot drift from it. Sizes: a module at most 700 lines
(pure data tables excepted, by name), a function at most 80 code lines.
"""

from __future__ import annotations

import ast
import io
import re
import shutil
import subprocess
import sys
import textwrap
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```sh\n(.+?)\n```", text)


def test_readme_opens_with_demo_and_test_commands() -> None:
    commands = _readme_commands()
    assert len(commands) >= 2, "README must open with two sh blocks: run the demo, run the tests"
    demo, tests = commands[0], commands[1]
    assert "pip install" in demo
    assert "hermite " in demo
    assert tests.rstrip().endswith("python -m pytest")


def test_ci_runs_exactly_the_readme_test_command() -> None:
    test_command = _readme_commands()[1].strip()
    ci_lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_command in ci_lines


def _tool(name: str) -> str:
    exe = Path(sys.executable).parent / name
    found = str(exe) if exe.exists() else shutil.which(name)
    if found is None:
        pytest.fail(f"{name} is not installed; install the project with the [dev] extra")
    return found


@pytest.mark.parametrize(
    "args",
    [["check", "."], ["format", "--check", "."]],
    ids=["ruff-check", "ruff-format"],
)
def test_ruff_clean(args: list[str]) -> None:
    proc = subprocess.run([_tool("ruff"), *args], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy_clean() -> None:
    proc = subprocess.run([_tool("mypy")], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# --------------------------------------------------------------------------- sizes

#: The most lines a module may have (a module is one concept) ...
MODULE_MAX_LINES = 700
#: ... except these, pure data tables (path from the checkout's root): none today.
DATA_MODULES: frozenset[str] = frozenset()
#: The most code lines a function may have (not its docstring, comments or blank lines).
FUNCTION_MAX_CODE_LINES = 80
#: The project's Python, tests, benchmarks and tools included.
SOURCE_FOLDERS = ("trajectory", "drivers", "sim", "hermite", "tests", "benchmarks", "examples")
SOURCE_FOLDERS += ("tools",)


def _code_lines(source: str) -> set[int]:
    """The line numbers that hold code: a token other than a comment or a line break."""
    skip = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT}
    lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in skip and tok.type != tokenize.ENDMARKER:
            lines.update(range(tok.start[0], tok.end[0] + 1))
    return lines


def long_functions(source: str, limit: int = FUNCTION_MAX_CODE_LINES) -> list[tuple[str, int]]:
    """``(qualified name, code lines)`` of each function of *source* over *limit* code lines.

    A function's code lines are those of its ``def`` (decorators and signature included) to
    its last line that hold code, less its docstring; a nested function counts in its own
    right and in the function around it.
    """
    tree = ast.parse(source)
    code = _code_lines(source)
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = f"{prefix}{getattr(child, 'name', '')}"
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                span = set(range(first, (child.end_lineno or child.lineno) + 1))
                doc = child.body[0]
                if ast.get_docstring(child, clean=False) is not None:
                    span -= set(range(doc.lineno, (doc.end_lineno or doc.lineno) + 1))
                if len(span & code) > limit:
                    found.append((name, len(span & code)))
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return found


def _sources() -> list[Path]:
    return sorted(p for folder in SOURCE_FOLDERS for p in (ROOT / folder).rglob("*.py"))


def test_the_size_check_sees_the_project() -> None:
    names = {p.relative_to(ROOT).parts[0] for p in _sources()}
    assert names == set(SOURCE_FOLDERS)


def test_no_module_is_over_700_lines_unless_it_is_a_data_table() -> None:
    over = [
        f"{path.relative_to(ROOT)}: {n} lines"
        for path in _sources()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MODULE_MAX_LINES
        and path.relative_to(ROOT).as_posix() not in DATA_MODULES
    ]
    assert over == [], "split these by concept:\n" + "\n".join(over)


def test_no_function_is_over_80_code_lines() -> None:
    over = [
        f"{path.relative_to(ROOT)}: {name} has {n} code lines"
        for path in _sources()
        for name, n in long_functions(path.read_text(encoding="utf-8"))
    ]
    assert over == [], "split these:\n" + "\n".join(over)


def _function(code_lines: int, *, docstring_lines: int = 0, comments: int = 0) -> str:
    doc = ['    """'] + ["    text"] * docstring_lines + ['    """'] if docstring_lines else []
    body = [f"    x{k} = {k}" for k in range(code_lines - 1)]
    return "\n".join(["def f() -> None:", *doc, *["    # note"] * comments, *body, ""])


def test_the_function_check_counts_code_lines_only() -> None:
    assert long_functions(_function(80, docstring_lines=30, comments=30)) == []
    assert long_functions(_function(81)) == [("f", 81)]
    nested = "class C:\n    def m(self) -> None:\n" + textwrap.indent(_function(81), " " * 8)
    assert long_functions(nested) == [("C.m", 82), ("C.m.f", 81)]
