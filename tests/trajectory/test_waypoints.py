"""Waypoint files: exact CSV/JSON round trips, the example moves, and every malformed input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajectory.config import load_config
from trajectory.errors import InvalidInput
from trajectory.waypoints import Waypoints, match_joints, read_waypoints, write_waypoints

ROOT = Path(__file__).resolve().parents[2]
MOVES = ROOT / "configs" / "moves"
ARM6 = ROOT / "configs" / "arm6.toml"


def _bits(a: np.ndarray | None) -> bytes | None:
    return None if a is None else np.ascontiguousarray(a, dtype=np.float64).tobytes()


def _assert_identical(a: Waypoints, b: Waypoints) -> None:
    assert a == b
    assert a.joint_names == b.joint_names
    assert _bits(a.positions) == _bits(b.positions)  # bit-exact, -0.0 included
    assert _bits(a.times) == _bits(b.times)
    assert _bits(a.velocities) == _bits(b.velocities)


# --------------------------------------------------------------------------- round trips

any_float = st.floats(allow_nan=False, allow_infinity=False, width=64)
csv_names = st.from_regex(r"[A-Za-z_][A-Za-z0-9_/\-]{0,10}", fullmatch=True).filter(
    lambda s: s != "time" and s.lower() not in ("inf", "nan", "infinity")
)


@st.composite
def waypoints(draw: st.DrawFn, names: st.SearchStrategy[str] = csv_names) -> Waypoints:
    k = draw(st.integers(2, 7))
    j = draw(st.integers(1, 4))
    joint_names = draw(st.lists(names, min_size=j, max_size=j, unique=True))
    positions = draw(st.lists(st.lists(any_float, min_size=j, max_size=j), min_size=k, max_size=k))
    times = None
    if draw(st.booleans()):
        times = sorted(draw(st.lists(any_float, min_size=k, max_size=k)))
    velocities = None
    if draw(st.booleans()):
        velocities = draw(
            st.lists(st.lists(any_float, min_size=j, max_size=j), min_size=k, max_size=k)
        )
    return Waypoints(joint_names, positions, times, velocities)


@settings(max_examples=60, deadline=None)
@given(wp=waypoints(), suffix=st.sampled_from([".csv", ".json"]))
def test_round_trip_is_exact(
    tmp_path_factory: pytest.TempPathFactory, wp: Waypoints, suffix: str
) -> None:
    path = tmp_path_factory.mktemp("wp") / f"move{suffix}"
    write_waypoints(path, wp)
    back = read_waypoints(path)
    _assert_identical(back, wp)
    assert back.source == path


@settings(max_examples=30, deadline=None)
@given(wp=waypoints(names=st.text(min_size=1, max_size=8)))
def test_json_round_trip_any_joint_names(
    tmp_path_factory: pytest.TempPathFactory, wp: Waypoints
) -> None:
    path = tmp_path_factory.mktemp("wp") / "move.json"
    write_waypoints(path, wp)
    _assert_identical(read_waypoints(path), wp)


def test_csv_reader_accepts_comments_blank_lines_spaces_bom_and_any_column_order(
    tmp_path: Path,
) -> None:
    path = tmp_path / "m.csv"
    path.write_bytes(
        "\ufeff# a comment\n\n a.vel , b , time , a , b.vel\n"
        "0, 1.5, 0.0, -0.25, 0\n  # another\n1e-3, 2, 1.25, 0.5, -1\n".encode()
    )
    wp = read_waypoints(path)
    assert wp.joint_names == ("b", "a")
    np.testing.assert_array_equal(wp.positions, [[1.5, -0.25], [2.0, 0.5]])
    np.testing.assert_array_equal(wp.times, [0.0, 1.25])
    np.testing.assert_array_equal(wp.velocities, [[0.0, 0.0], [-1.0, 1e-3]])


def test_csv_reader_accepts_crlf_line_ends(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    path.write_bytes(b"time,a\r\n0,1\r\n2,3\r\n")
    wp = read_waypoints(path)
    np.testing.assert_array_equal(wp.positions, [[1.0], [3.0]])
    np.testing.assert_array_equal(wp.times, [0.0, 2.0])


def test_arrays_are_read_only_copies() -> None:
    positions = np.zeros((2, 1))
    wp = Waypoints(["a"], positions, times=[0.0, 1.0])
    positions[0, 0] = 5.0
    assert wp.positions[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        wp.positions[0, 0] = 1.0
    assert wp.times is not None
    with pytest.raises(ValueError, match="read-only"):
        wp.times[0] = 1.0


def test_equality_distinguishes_presence_of_times() -> None:
    a = Waypoints(["a"], [[0.0], [1.0]])
    assert a != Waypoints(["a"], [[0.0], [1.0]], times=[0.0, 1.0])
    assert a != Waypoints(["b"], [[0.0], [1.0]])
    assert a == Waypoints(("a",), [[0.0], [1.0]])
    assert a.positions_only() == a


# --------------------------------------------------------------------------- example moves


@pytest.mark.parametrize("name", ["pick_and_place.csv", "wave.csv", "reach_timed.json"])
def test_example_moves_fit_arm6(name: str) -> None:
    config = load_config(ARM6)
    wp = read_waypoints(MOVES / name).reorder(config.joint_names)
    limits = config.limits
    assert (wp.positions >= limits.lower).all()
    assert (wp.positions <= limits.upper).all()
    if name == "wave.csv":
        assert wp.n_waypoints >= 10
    if wp.velocities is not None:
        assert (np.abs(wp.velocities) <= limits.velocity).all()


def test_timed_example_has_times_and_velocities() -> None:
    wp = read_waypoints(MOVES / "reach_timed.json")
    assert wp.times is not None
    assert wp.velocities is not None
    assert np.any(wp.velocities != 0)  # passes through waypoints without stopping


# --------------------------------------------------------------------------- joint matching


def test_reorder_to_config_order() -> None:
    wp = Waypoints(["b", "a"], [[1.0, 2.0], [3.0, 4.0]], velocities=[[5, 6], [7, 8]])
    again = wp.reorder(["a", "b"])
    assert again.joint_names == ("a", "b")
    np.testing.assert_array_equal(again.positions, [[2.0, 1.0], [4.0, 3.0]])
    np.testing.assert_array_equal(again.velocities, [[6, 5], [8, 7]])


def test_reorder_names_missing_and_unknown_joints_and_the_file(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    path.write_text("base,elbw\n0,0\n1,1\n")
    wp = read_waypoints(path)
    with pytest.raises(InvalidInput) as info:
        wp.reorder(["base", "elbow", "gripper"], against="arm6.toml")
    message = str(info.value)
    assert str(path) in message
    assert "arm6.toml" in message
    assert "missing 'elbow', 'gripper'" in message
    assert "unknown 'elbw'" in message


def test_match_joints_permutation() -> None:
    assert match_joints(["c", "a", "b"], ["a", "b", "c"], what="x") == [1, 2, 0]


# --------------------------------------------------------------------------- malformed CSV


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("", r"m\.csv: empty file"),
        ("# only a comment\n\n", r"m\.csv: empty file"),
        ("0.0,1.0\n1.0,2.0\n", r"m\.csv:1: missing header"),
        ("# c\n0.0,1.0\n1.0,2.0\n", r"m\.csv:2: missing header"),
        ("a,,b\n0,0,0\n1,1,1\n", r"m\.csv:1: header column 2 is empty"),
        ("a,b,a\n0,0,0\n1,1,1\n", r"m\.csv:1: header names column 'a' twice"),
        ("time\n0\n1\n", r"m\.csv:1: header names no joint columns"),
        ("a,c.vel\n0,0\n1,1\n", r"m\.csv:1: velocity column 'c\.vel' has no position column"),
        ("a,b,a.vel\n0,0,0\n1,1,1\n", r"m\.csv:1: velocity columns .* missing 'b\.vel'"),
        ("a,b\n0,0\n1,1,1\n", r"m\.csv:3: expected 2 columns \(a, b\), got 3"),
        ("a,b\n0,0\n\n1\n", r"m\.csv:4: expected 2 columns \(a, b\), got 1"),
        ("a,b\n0,0\n1,abc\n", r"m\.csv:3: column 'b': not a number: 'abc'"),
        # Python's float() reads '1_5' as 15: a typo must not become a waypoint
        ("a,b\n0,0\n1_5,1\n", r"m\.csv:3: column 'a': not a number: '1_5'"),
        # a spreadsheet's ';' or tab export: say so (was "column 'a;b': not a number: '0;0'")
        ("a;b\n0;0\n1;1\n", r"m\.csv:1: the header 'a;b' is separated by ';'; separate .*','"),
        ("a\tb\n0\t0\n1\t1\n", r"m\.csv:1: the header 'a\\tb' is separated by tabs; "),
        ("a,b\n0,0\n1,nan\n", r"m\.csv:3: column 'b': value must be finite, got 'nan'"),
        ("a,b\n0,-inf\n1,1\n", r"m\.csv:2: column 'b': value must be finite, got '-inf'"),
        ("a,b\n0,\n1,1\n", r"m\.csv:2: column 'b': empty cell"),
        ("a,b\n0,0\n", r"m\.csv: needs at least two waypoint lines after the header, found 1"),
        ("a\n", r"m\.csv: needs at least two waypoint lines after the header, found 0"),
        (
            "time,a\n0,0\n2,1\n1,2\n",
            r"m\.csv:4: time 1 is earlier than 2\.0 on line 3; times must be non-decreasing",
        ),
    ],
)
def test_malformed_csv_names_file_and_line(tmp_path: Path, text: str, pattern: str) -> None:
    _refused(tmp_path / "m.csv", text, pattern)


def _refused(path: Path, text: str, pattern: str) -> None:
    """``read_waypoints`` refuses ``text`` written to ``path``, with a message like ``pattern``."""
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InvalidInput, match=pattern):
        read_waypoints(path)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "m.csv"
    path.write_bytes(b"a,b\n0,\xff\n")
    with pytest.raises(InvalidInput, match=r"m\.csv: not UTF-8"):
        read_waypoints(path)


def test_unknown_suffix_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InvalidInput, match=r"m\.txt: unknown waypoint file type '\.txt'"):
        read_waypoints(tmp_path / "m.txt")
    with pytest.raises(FileNotFoundError):
        read_waypoints(tmp_path / "missing.csv")


def test_repeated_time_needs_repeated_waypoint_only_at_planning(tmp_path: Path) -> None:
    # A repeated time is allowed in the file (non-decreasing); CubicHermite/plan decide
    # whether the repeated waypoint matches.
    path = tmp_path / "m.csv"
    path.write_text("time,a\n0,0\n1,1\n1,1\n2,0\n")
    assert read_waypoints(path).n_waypoints == 4


# --------------------------------------------------------------------------- malformed JSON


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ('{"joint_names": ["a"],\n "positions": [[0], [1]', r"m\.json:2:\d+: invalid JSON"),
        ('{"joint_names": ["a"], "positions": [[0], [NaN]]}', r"m\.json: NaN is not allowed"),
        ('{"joint_names": ["a"], "positions": [[0], [Infinity]]}', r"Infinity is not allowed"),
        ("[1, 2]", r"m\.json: the top level must be a JSON object, got list"),
        ('{"joint_names": ["a"]}', r"m\.json: missing required key 'positions'"),
        ('{"positions": [[0], [1]]}', r"m\.json: missing required key 'joint_names'"),
        (
            '{"joint_names": ["a"], "positions": [[0], [1]], "time": [0, 1]}',
            r"m\.json: unknown key 'time'; did you mean 'times'\? \(allowed: joint_names, ",
        ),
        ('{"joint_names": "a", "positions": [[0], [1]]}', r"joint_names must be a list"),
        ('{"joint_names": ["a", ""], "positions": [[0, 0], [1, 1]]}', r"non-empty strings"),
        ('{"joint_names": ["a"], "positions": [[0], ["x"]]}', r"positions\[1\]\[0\] must be a"),
        ('{"joint_names": ["a"], "positions": [[0], [true]]}', r"positions\[1\]\[0\] must be a"),
        ('{"joint_names": ["a"], "positions": [0, 1]}', r"positions\[0\] must be a list"),
        ('{"joint_names": ["a", "b"], "positions": [[0, 0], [1]]}', r"m\.json: positions"),
        ('{"joint_names": ["a", "b"], "positions": [[0], [1]]}', r"m\.json: joint_names has 2"),
        ('{"joint_names": ["a", "a"], "positions": [[0, 0], [1, 1]]}', r"must be unique"),
        ('{"joint_names": ["a"], "positions": [[0]]}', r"at least 2 waypoints"),
        (
            '{"joint_names": ["a"], "positions": [[0], [1]], "times": [0]}',
            r"m\.json: times must have shape \(2,\)",
        ),
        (
            '{"joint_names": ["a"], "positions": [[0], [1]], "times": [1, 0]}',
            r"m\.json: times must be non-decreasing, but times\[1\] = 0\.0 < times\[0\]",
        ),
        (
            '{"joint_names": ["a"], "positions": [[0], [1]], "velocities": [[0, 1], [1, 1]]}',
            r"m\.json: velocities must have shape \(2, 1\)",
        ),
        (
            '{"joint_names": ["a"], "positions": [[0], [1e999]]}',
            r"m\.json: positions must be finite",
        ),
        (  # was an OverflowError traceback
            '{"joint_names": ["a"], "positions": [[0], [1' + "0" * 400 + "]]}",
            r"m\.json: the integer 1000000000\.\.\. \(401 digits\) is too large for a ",
        ),
        (  # was silently the last one
            '{"joint_names": ["a"], "positions": [[0], [1]], "positions": [[1], [0]]}',
            r"m\.json: key 'positions' appears twice in the same object",
        ),
        (  # was a RecursionError traceback
            "[" * 100_000 + "]" * 100_000,
            r"m\.json: invalid JSON: nested too deeply",
        ),
    ],
)
def test_malformed_json_names_file_and_key(tmp_path: Path, text: str, pattern: str) -> None:
    _refused(tmp_path / "m.json", text, pattern)


def test_null_times_and_velocities_mean_absent(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    path.write_text('{"joint_names": ["a"], "positions": [[0], [1]], "times": null}')
    wp = read_waypoints(path)
    assert wp.times is None
    assert wp.velocities is None


# --------------------------------------------------------------------------- constructor / writer


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"positions": [[0.0]]}, r"at least 2 waypoints"),
        ({"positions": [0.0, 1.0]}, r"positions must have 2 dimension"),
        ({"positions": [[0.0], [np.nan]]}, r"positions must be finite.*positions\[1\]\[0\]"),
        ({"positions": [[0.0], [1.0]], "times": [0.0]}, r"times must have shape"),
        ({"positions": [[0.0], [1.0]], "times": [0.0, np.inf]}, r"times must be finite"),
        ({"positions": [[0.0], [1.0]], "velocities": [[0.0]]}, r"velocities must have shape"),
        ({"positions": [[0.0, 1.0], [1.0, 1.0]]}, r"joint_names has 1 entries but there are 2"),
    ],
)
def test_constructor_rejects_bad_input(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(InvalidInput, match=pattern):
        Waypoints(["a"], **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["a,b", 'q"', "time", "a.vel", " a", "#a", "1.5", "x\ny"])
def test_csv_writer_refuses_names_it_cannot_represent_and_leaves_file_alone(
    tmp_path: Path, name: str
) -> None:
    path = tmp_path / "m.csv"
    path.write_text("old content")
    wp = Waypoints([name], [[0.0], [1.0]])
    with pytest.raises(InvalidInput, match="cannot be a CSV column"):
        write_waypoints(path, wp)
    assert path.read_text() == "old content"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]
    write_waypoints(tmp_path / "m.json", wp)  # JSON can hold any name
    assert read_waypoints(tmp_path / "m.json") == wp


def test_writer_unknown_suffix_and_missing_directory(tmp_path: Path) -> None:
    wp = Waypoints(["a"], [[0.0], [1.0]])
    with pytest.raises(InvalidInput, match="unknown waypoint file type"):
        write_waypoints(tmp_path / "m.yaml", wp)
    with pytest.raises(FileNotFoundError, match="nodir"):
        write_waypoints(tmp_path / "nodir" / "m.csv", wp)
