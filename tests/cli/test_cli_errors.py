"""The hermite command line, in process: how errors are reported (one line, exit 2 or 1,
the option a library error belongs to, tracebacks only for bugs or on request)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

import hermite.check as check_cmd
import hermite.plan as plan_cmd
from hermite import is_reported_error, main
from tests.cli._cli import one_error_line
from trajectory.errors import InvalidInput

ROOT = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------- error handling


def _failing(exc: BaseException) -> object:
    def run(args: argparse.Namespace) -> int:
        raise exc

    return run


@pytest.mark.parametrize(
    "exc",
    [
        InvalidInput("bad\nmulti-line\n  message"),
        ValueError("plain value error"),
        OSError(5, "Input/output error"),
        ConnectionError("port vanished"),
    ],
)
def test_reported_errors_are_one_line_exit_2(
    exc: BaseException, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(check_cmd, "run", _failing(exc))
    assert main(["check", "t.json", "-c", "c.toml"]) == 2
    line = one_error_line(capsys.readouterr().err, "check")
    assert line.removeprefix("hermite check: error: ")


def test_multi_line_messages_are_joined(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(plan_cmd, "run", _failing(InvalidInput("first\n  second")))
    assert main(["plan", "w.csv", "-c", "c.toml"]) == 2
    assert capsys.readouterr().err == "hermite plan: error: first second\n"


@pytest.mark.parametrize(
    ("exc", "expected"),
    [
        (FileNotFoundError(2, "No such file or directory", "moves/x.csv"), "moves/x.csv: no such"),
        (NotADirectoryError(20, "Not a directory", "a.csv/x.json"), "a.csv/x.json: not a dir"),
        (PermissionError(13, "Permission denied", "/root/t.json"), "/root/t.json: permission"),
        (OSError(5, "Input/output error"), "input/output error"),
        (OSError("plain text"), "plain text"),
    ],
)
def test_os_errors_read_path_colon_reason(
    exc: OSError, expected: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(plan_cmd, "run", _failing(exc))
    assert main(["plan", "w.csv", "-c", "c.toml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"hermite plan: error: {expected}"), err
    assert "Errno" not in err


def test_missing_input_file_names_it_without_errno(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nope.csv"
    assert main(["plan", str(missing), "-c", str(ROOT / "configs" / "arm6.toml")]) == 2
    assert capsys.readouterr().err == f"hermite plan: error: {missing}: no such file or directory\n"


def test_keyboard_interrupt_exits_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(plan_cmd, "run", _failing(KeyboardInterrupt()))
    assert main(["plan", "w.csv", "-c", "c.toml"]) == 130
    assert capsys.readouterr().err == "hermite plan: interrupted\n"


def test_bugs_keep_their_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plan_cmd, "run", _failing(ZeroDivisionError("a bug")))
    with pytest.raises(ZeroDivisionError):
        main(["plan", "w.csv", "-c", "c.toml"])


def test_traceback_option_reraises(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plan_cmd, "run", _failing(InvalidInput("x")))
    with pytest.raises(InvalidInput):
        main(["--traceback", "plan", "w.csv", "-c", "c.toml"])


def test_traceback_option_after_the_command_reraises(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plan_cmd, "run", _failing(InvalidInput("x")))
    with pytest.raises(InvalidInput):
        main(["plan", "w.csv", "-c", "c.toml", "--traceback"])


def test_a_library_argument_error_is_reported_under_its_option(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    exc = InvalidInput("gridpoints = 7 must be >= 10", argument="gridpoints")
    monkeypatch.setattr(plan_cmd, "run", _failing(exc))
    assert main(["plan", "w.csv", "-c", "c.toml", "--retime", "path", "--gridpoints", "7"]) == 2
    err = capsys.readouterr().err
    assert err == "hermite plan: error: --gridpoints 7: gridpoints = 7 must be >= 10\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "w.csv", "-c", "c.toml"],  # --gridpoints not given: nothing to name
        ["plan", "w.csv", "-c", "c.toml", "--gridpoints", "7"],
    ],
)
def test_an_argument_no_given_option_names_is_reported_as_is(
    argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    argument = "gridpoints" if "--gridpoints" not in argv else "rate"  # plan has no --rate
    monkeypatch.setattr(plan_cmd, "run", _failing(InvalidInput("bad", argument=argument)))
    assert main(argv) == 2
    assert capsys.readouterr().err == "hermite plan: error: bad\n"


def test_errors_are_reported_by_class_not_by_module_lookup() -> None:
    from trajectory.errors import HermiteError

    class OtherLayerError(HermiteError):
        pass

    assert is_reported_error(OtherLayerError("x"))


def test_driver_and_sim_errors_are_reported() -> None:
    from drivers.errors import BusError
    from sim.errors import SimError

    assert is_reported_error(BusError("bus down"))
    assert is_reported_error(SimError("sim broke"))
    assert not is_reported_error(RuntimeError("bug"))
    assert not is_reported_error(KeyError("bug"))


def test_run_return_value_is_the_exit_status(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plan_cmd, "run", lambda args: 7)
    assert main(["plan", "w.csv", "-c", "c.toml"]) == 7


def test_broken_pipe_exits_quietly(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(check_cmd, "run", _failing(BrokenPipeError(32, "Broken pipe")))
    assert main(["check", "t.json", "-c", "c.toml"]) == 141
    assert capsys.readouterr().err == ""
