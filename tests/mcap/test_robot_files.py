"""The robot's record list and the Foxglove layout name the topics that runs record."""
from __future__ import annotations

import json
import re
from pathlib import Path

from mission.mcap import topics as T

ROS = Path(__file__).resolve().parents[2] / "ros"


def test_record_topics_file_is_the_robot_topic_list():
    lines = [l.strip() for l in (ROS / "record_topics.txt").read_text().splitlines()]
    assert [l for l in lines if l and not l.startswith("#")] == T.robot_record_topics()
    assert "/clock" not in lines and "/cone_mission/sim/cones" not in lines  # the simulator's own


def test_layout_panels_use_recorded_topics():
    layout = json.loads((ROS / "foxglove_layout.json").read_text())
    known = {t.name for t in T.ALL} | set(T.ROBOT_ONLY)
    text = json.dumps(layout["configById"])
    used = set(re.findall(r'"(/[a-z_/]+?)(?:\.[a-z_.\[\]0-9]+)?"', text))
    assert used and used <= known, used - known
    panels = set(layout["configById"])

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert set(leaves(layout["layout"])) == panels


def test_readme_topic_table_is_the_topic_list():
    readme = (ROS.parent / "README.md").read_text()
    block = readme.split("<!-- mcap-topics:begin -->")[1].split("<!-- mcap-topics:end -->")[0]
    assert block.strip() == T.markdown_table()  # regenerate: python -m mission.mcap.topics
