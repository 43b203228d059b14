"""Robots of several identical buses for the multi-bus tests, built from a config dict."""

from __future__ import annotations

from trajectory.config import RobotConfig, parse_config

ARMS = ("left_leader", "left_follower", "right_leader", "right_follower")


def robot(
    n_buses: int = 4, servos: int = 7, *, baudrate: int = 1_000_000, names: tuple[str, ...] = ARMS
) -> RobotConfig:
    """``n_buses`` buses named from ``names``, each of ``servos`` XM430-W350 with IDs 1, 2, ...

    Joints ``<bus>/j<k>`` within ±2 rad, 2 rad/s, 6 rad/s².
    """
    joints = []
    for arm in names[:n_buses]:
        for k in range(servos):
            joints.append(
                {
                    "name": f"{arm}/j{k}",
                    "id": k + 1,
                    "model": "XM430-W350",
                    "bus": arm,
                    "min": -2.0,
                    "max": 2.0,
                    "max_velocity": 2.0,
                    "max_acceleration": 6.0,
                }
            )
    buses = [{"name": arm, "baudrate": baudrate} for arm in names[:n_buses]]
    return parse_config({"robot": {"name": "aloha"}, "buses": buses, "joints": joints})
