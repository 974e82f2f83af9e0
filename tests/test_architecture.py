"""House rules that code review would otherwise have to catch: ROS stays in its adapter,
decision code never reads the wall clock, and every package imports without ROS."""
from __future__ import annotations

import importlib
import pkgutil
import re

import pytest

from tests.conftest import ROOT

CORE = ["behaviours", "trees", "perception", "localization", "planning", "mission"]
ROS_IMPORT = re.compile(r"^\s*(import rclpy|from rclpy|import (rosgraph|geometry|sensor|nav|std|visualization|"
                        r"action)_msgs|from (rosgraph|geometry|sensor|nav|std|visualization|action|nav2|"
                        r"irobot_create|tf2)_msgs)", re.M)
WALL_CLOCK = re.compile(r"\btime\.(time|monotonic|sleep)\(|datetime\.now\(")


def python_files(package):
    for path in (ROOT / package).rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith("mission/ros/"):
            continue
        yield rel, path.read_text()


@pytest.mark.parametrize("package", CORE)
def test_no_ros_imports_outside_the_adapter(package):
    offenders = [rel for rel, text in python_files(package) if ROS_IMPORT.search(text)]
    assert offenders == []


@pytest.mark.parametrize("package", ["behaviours", "trees"])
def test_decision_code_reads_no_wall_clock(package):
    offenders = [rel for rel, text in python_files(package) if WALL_CLOCK.search(text)]
    assert offenders == []


def test_leaves_import_nothing_above_them():
    upper = re.compile(r"^\s*(from|import) (mission|behaviours|trees)\b", re.M)
    offenders = [rel for leaf in ("perception", "localization", "planning")
                 for rel, text in python_files(leaf) if upper.search(text)]
    assert offenders == []


def test_every_module_outside_the_ros_adapter_imports_without_ros():
    for package in CORE:
        module = importlib.import_module(package)
        for info in pkgutil.walk_packages(module.__path__, prefix=f"{package}."):
            if info.name.startswith("mission.ros"):
                continue
            importlib.import_module(info.name)
