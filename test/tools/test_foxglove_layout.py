"""The Foxglove layout in config/ refers to real panels and to topics of the contract."""

import json
import re
from pathlib import Path

from wmr_controller.common.topics import CONTRACT_TOPICS

LAYOUT = Path(__file__).resolve().parents[2] / "config" / "foxglove_layout.json"


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_layout_panels_exist_and_plot_contract_topics():
    layout = json.loads(LAYOUT.read_text())
    panels = _leaves(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    for panel_id, config in layout["configById"].items():
        for path in config.get("paths", []):
            topic = re.match(r"(/[\w/]+)\.", path["value"]).group(1)
            assert topic in CONTRACT_TOPICS, (panel_id, topic)
        for topic in config.get("topics", {}):
            assert topic in CONTRACT_TOPICS, (panel_id, topic)
