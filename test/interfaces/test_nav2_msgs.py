"""The nav2_msgs types on this system are Nav2 Jazzy's: same fields, same type hashes.

Expected values: Nav2 Jazzy's own (an apt build of nav2_msgs 1.3, Jazzy), the fields of its
FollowPath.action and SpeedLimit.msg in order. Three checks per type: the fields the
generated type description holds, the hash recomputed from that description (RIHS01: sha256
of its JSON without default values), and the hash the loaded type support announces on the
graph. Works on our build (interfaces/nav2_msgs) and on a system Nav2 alike.
"""

import copy
import hashlib
import json
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("nav2_msgs", reason="nav2_msgs not built: run scripts/setup.sh")

from ament_index_python.packages import get_package_share_directory  # noqa: E402
from nav2_msgs.action import FollowPath  # noqa: E402
from nav2_msgs.msg import SpeedLimit  # noqa: E402

NAV2_JAZZY_HASHES = {
    "nav2_msgs/action/FollowPath": (
        "RIHS01_9d95513552fb578cfb933d7e0160273911269cbdf4b348f1acb87d8a903b13cf"
    ),
    "nav2_msgs/msg/SpeedLimit": (
        "RIHS01_83d8e4e842559f4d9a988b19d31b162216ec738536389f98438d1a166f91845a"
    ),
}
# type_description_interfaces/msg/FieldType ids
NESTED, BOOL, UINT16, FLOAT32, FLOAT64, STRING = 1, 15, 5, 10, 11, 17
NAV2_JAZZY_FIELDS = {
    "nav2_msgs/action/FollowPath_Goal": [
        ("path", NESTED, "nav_msgs/msg/Path"),
        ("controller_id", STRING, ""),
        ("goal_checker_id", STRING, ""),
        ("progress_checker_id", STRING, ""),
    ],
    "nav2_msgs/action/FollowPath_Result": [
        ("result", NESTED, "std_msgs/msg/Empty"),
        ("error_code", UINT16, ""),
        ("error_msg", STRING, ""),
    ],
    "nav2_msgs/action/FollowPath_Feedback": [
        ("distance_to_goal", FLOAT32, ""),
        ("speed", FLOAT32, ""),
    ],
    "nav2_msgs/msg/SpeedLimit": [
        ("header", NESTED, "std_msgs/msg/Header"),
        ("percentage", BOOL, ""),
        ("speed_limit", FLOAT64, ""),
    ],
}
# FollowPath's result codes (Nav2 Jazzy): not in the hash, but what clients compare against
NAV2_JAZZY_CODES = {
    "NONE": 0,
    "UNKNOWN": 100,
    "INVALID_CONTROLLER": 101,
    "TF_ERROR": 102,
    "INVALID_PATH": 103,
    "PATIENCE_EXCEEDED": 104,
    "FAILED_TO_MAKE_PROGRESS": 105,
    "NO_VALID_CONTROL": 106,
    "CONTROLLER_TIMED_OUT": 107,
}


def type_description(type_name: str) -> dict:
    """The generated type description (rosidl's JSON in share/) of 'pkg/kind/Name'."""
    package, kind, name = type_name.split("/")
    path = Path(get_package_share_directory(package)) / kind / f"{name}.json"
    return json.loads(path.read_text())


def rihs01(description: dict) -> str:
    """RIHS01 of a type description: sha256 of its JSON (rosidl's separators, key order as
    generated) with every field's default value left out."""
    hashable = copy.deepcopy(description)
    for td in [hashable["type_description"], *hashable["referenced_type_descriptions"]]:
        for f in td["fields"]:
            del f["default_value"]
    text = json.dumps(hashable, ensure_ascii=True, separators=(", ", ": "))
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def described_fields(description: dict, type_name: str) -> list:
    all_types = [description["type_description"], *description["referenced_type_descriptions"]]
    (td,) = [t for t in all_types if t["type_name"] == type_name]
    return [(f["name"], f["type"]["type_id"], f["type"]["nested_type_name"]) for f in td["fields"]]


@pytest.mark.parametrize("type_name", sorted(NAV2_JAZZY_HASHES))
def test_type_hash_is_nav2_jazzys(type_name):
    doc = type_description(type_name)
    description = doc["type_description_msg"]
    for part, fields in NAV2_JAZZY_FIELDS.items():
        if part.startswith(type_name):
            assert described_fields(description, part) == fields, part
    assert rihs01(description) == NAV2_JAZZY_HASHES[type_name]
    generated = {h["type_name"]: h["hash_string"] for h in doc["type_hashes"]}
    assert generated[type_name] == NAV2_JAZZY_HASHES[type_name]


def test_result_codes_are_nav2_jazzys():
    assert {k: getattr(FollowPath.Result, k) for k in NAV2_JAZZY_CODES} == NAV2_JAZZY_CODES


def test_the_graph_announces_the_generated_hashes(ros_context):
    """What a peer sees: the topics of a SpeedLimit publisher and of a follow_path server
    carry the hashes of the type descriptions (a foreign build's peer is matched on them)."""
    import rclpy  # noqa: PLC0415
    from rclpy.action import ActionServer  # noqa: PLC0415

    node = rclpy.create_node("hash_probe", context=ros_context)
    try:
        node.create_publisher(SpeedLimit, "speed_limit", 1)
        ActionServer(node, FollowPath, "follow_path", lambda handle: FollowPath.Result())
        generated = {
            h["type_name"]: h["hash_string"]
            for h in type_description("nav2_msgs/action/FollowPath")["type_hashes"]
        }
        seen = {}
        for topic in ("speed_limit", "follow_path/_action/feedback"):
            for info in node.get_publishers_info_by_topic(topic):
                h = info.topic_type_hash
                seen[info.topic_type] = f"RIHS{h.version:02d}_{h.value.hex()}"
        assert seen == {
            "nav2_msgs/msg/SpeedLimit": NAV2_JAZZY_HASHES["nav2_msgs/msg/SpeedLimit"],
            "nav2_msgs/action/FollowPath_FeedbackMessage": generated[
                "nav2_msgs/action/FollowPath_FeedbackMessage"
            ],
        }
    finally:
        node.destroy_node()
