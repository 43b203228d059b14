"""The pytest plugin, exercised the way a user meets it: pytest running a small suite.

Each test writes a tiny test suite into a temporary directory and runs pytest on it
in-process (``pytester``), then checks the outcomes and what the failure messages say.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from pathlib import Path

import pytest

# Import what the inner runs use up front: pytester restores sys.modules after each
# in-process run, and numpy cannot be imported twice in one process.
import drivers  # noqa: F401
import sim  # noqa: F401
import trajectory.config  # noqa: F401
from tests._helpers import packages_loaded_by

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[2]
ARM6 = ROOT / "configs" / "arm6.toml"


def _plugin_args() -> list[str]:
    """Load the plugin explicitly only when the installed entry point does not already."""
    installed = any(ep.value == "sim.pytest_plugin" for ep in entry_points(group="pytest11"))
    return [] if installed else ["-p", "sim.pytest_plugin"]


def run(pytester: pytest.Pytester, *args: str) -> pytest.RunResult:
    return pytester.runpytest_inprocess(*_plugin_args(), "-p", "no:cacheprovider", *args)


SUITE = """
import numpy as np
import pytest
import trajectory as tj
from sim import assert_completed, assert_stop_reason, assert_tracking


def reach(config):
    goal = np.clip(np.full(config.n_joints, 0.4), config.limits.lower, config.limits.upper)
    return tj.plan([np.zeros(config.n_joints), goal], config.limits,
                   joint_names=config.joint_names)


def test_replay_tracks(robot_config, replay):
    result = replay(reach(robot_config))
    assert_completed(result)
    assert_tracking(result, 0.1)


def test_sim_arm_is_a_real_bus(sim_arm):
    with sim_arm.bus() as bus:
        state = bus.read_state()
    assert np.allclose(state.position, 0.0, atol=2e-3)
    assert sim_arm.clock.now() > 0.0   # talking to it took virtual time


def test_sim_arm_replays_and_ends_at_the_goal(sim_arm):
    traj = reach(sim_arm.config)
    result = sim_arm.replay(traj)
    assert_completed(result)
    assert np.allclose(sim_arm.positions(), traj.position(traj.end_time), atol=0.05)


def test_faults_give_the_stop_reason(robot_config, replay):
    result = replay(reach(robot_config), faults="overload=2@0.3")
    assert_stop_reason(result, "hardware_fault")


def test_too_tight(robot_config, replay):
    result = replay(reach(robot_config))
    assert_tracking(result, {"shoulder": 1e-4})
"""


def test_fixtures_work_and_the_failure_names_joint_time_and_amount(
    pytester: pytest.Pytester,
) -> None:
    pytester.makepyfile(test_user=SUITE)
    result = run(pytester, f"--hermite-robot-config={ARM6}", "-q")
    result.assert_outcomes(passed=4, failed=1)
    result.stdout.fnmatch_lines(
        [
            "*test_too_tight*",
            "*AssertionError: tracking out of tolerance:*",
            "*joint 'shoulder' left its tolerance of 0.0001 rad at t = * s; worst |error| "
            "* rad at t = * s, * rad over (* of * cycles outside)*",
        ]
    )
    # only the joint that was bounded is named
    assert "joint 'base'" not in result.stdout.str()
    # the failure points at the user's line, not into the helper's source
    assert "sim/arm.py" not in result.stdout.str()
    assert "raise AssertionError" not in result.stdout.str()


TWO_JOINTS = """
[robot]
name = "pan_tilt"

[[joints]]
name = "pan"
id = 7
model = "XL430-W250"
min = -1.5
max = 1.5
max_velocity = 2.0
max_acceleration = 5.0

[[joints]]
name = "tilt"
id = 9
model = "XL330-M288"
min = -1.0
max = 1.0
max_velocity = 2.0
max_acceleration = 5.0
direction = -1
"""


def test_marker_and_ini_choose_the_config(pytester: pytest.Pytester) -> None:
    pytester.makefile(".toml", pan_tilt=TWO_JOINTS)
    pytester.makeini(f"[pytest]\nrobot_config = {ARM6}\n")
    pytester.makepyfile(
        test_configs="""
import pytest


def test_ini_default(robot_config):
    assert robot_config.name == "arm6"


@pytest.mark.robot_config("pan_tilt.toml")
def test_marker(robot_config, sim_arm, replay):
    assert robot_config.joint_names == ("pan", "tilt")
    assert [s.id for s in sim_arm.chain.servos] == [7, 9]
    import trajectory as tj
    traj = tj.plan([[0.0, 0.0], [1.0, -0.5]], robot_config.limits,
                   joint_names=robot_config.joint_names)
    assert replay(traj).ok
"""
    )
    result = run(pytester, "--strict-markers")
    result.assert_outcomes(passed=2)
    result.stdout.fnmatch_lines([f"hermite-motion robot config: {ARM6}"])


def test_a_missing_config_is_one_clear_failure(pytester: pytest.Pytester) -> None:
    _one_setup_error(
        pytester,
        "test_missing",
        "*robot config */configs/arm6.toml (the default, configs/arm6.toml under the "
        "rootdir) does not exist: pass --hermite-robot-config PATH*",
    )


def _one_setup_error(pytester: pytest.Pytester, name: str, line: str) -> pytest.RunResult:
    """A test (module ``name``) asking for ``robot_config`` errors once, ``line`` in the output."""
    pytester.makepyfile(**{name: "def test_it(robot_config):\n    pass\n"})
    result = run(pytester, "-q")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines([line])
    return result


def test_the_option_path_is_relative_to_where_pytest_runs(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    # rootdir is pytester.path (the ini file's directory); pytest runs from tests/
    pytester.makeini("[pytest]\n")
    pytester.makefile(".toml", pan_tilt=TWO_JOINTS)
    sub = pytester.mkdir("tests")
    (sub / "test_it.py").write_text(
        "def test_it(robot_config):\n    assert robot_config.name == 'pan_tilt'\n"
    )
    monkeypatch.chdir(sub)
    result = run(pytester, "--hermite-robot-config", "../pan_tilt.toml", "-q")
    result.assert_outcomes(passed=1)
    # a path that is not there names the option it came from
    result = run(pytester, "--hermite-robot-config", "nowhere.toml", "-q")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(
        [f"*robot config {sub / 'nowhere.toml'} (--hermite-robot-config) does not exist*"]
    )


def test_an_invalid_config_is_one_line_naming_the_file_and_the_key(
    pytester: pytest.Pytester,
) -> None:
    pytester.makefile(".toml", bad=TWO_JOINTS.replace("max_velocity = 2.0", "max_velocity = -2.0"))
    pytester.makeini("[pytest]\nrobot_config = bad.toml\n")
    result = _one_setup_error(
        pytester,
        "test_bad",
        "*robot config (robot_config in tox.ini): */bad.toml: joints[[]0[]] ('pan'): "
        "*max_velocity*",
    )
    assert "trajectory/config.py" not in result.stdout.str()  # no traceback into the library


def test_a_project_with_its_own_robot_config_option_still_runs(
    pytester: pytest.Pytester,
) -> None:
    # a project that does not use the plugin and has an option of the same short name
    pytester.makeconftest(
        "def pytest_addoption(parser):\n"
        "    parser.addoption('--robot-config', default='arm.yaml')\n"
        "\n"
        "import pytest\n"
        "@pytest.fixture\n"
        "def replay(request):\n"
        "    return request.config.getoption('--robot-config')\n"
    )
    pytester.makepyfile(test_own="def test_it(replay):\n    assert replay == 'mine.yaml'\n")
    result = run(pytester, "--robot-config", "mine.yaml", "-q")
    result.assert_outcomes(passed=1)


def test_loading_the_plugin_imports_nothing_heavy() -> None:
    # every pytest run in the environment loads the plugin (pytest11 entry point)
    heavy = ("numpy", "drivers", "trajectory", "dynamixel_sdk", "serial", "casadi")
    assert packages_loaded_by("import sim.pytest_plugin", heavy) == []
