"""What the command-line tests share: the one-line error report every command promises."""

from __future__ import annotations


def one_error_line(err: str, command: str) -> str:
    """The single line ``hermite <command>: error: ...`` of ``err`` (asserts there is one)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"hermite {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]
