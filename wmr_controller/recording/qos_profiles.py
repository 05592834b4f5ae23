"""QoS profiles as rosbag2 (metadata version 9, Jazzy) stores them.

A profile is a plain record; ``to_yaml_nodes`` gives the list that goes into
``metadata.yaml`` and ``to_yaml_string`` the YAML text that goes into the MCAP channel
metadata key ``offered_qos_profiles``. Policies are written as lower-case names
(``keep_last``, ``reliable``, ``transient_local``, ``automatic``) and durations as
``{sec, nsec}``; "infinite" is 9223372036 s 854775807 ns, as rmw reports it.
"""

from dataclasses import dataclass

import yaml

from wmr_controller.common.constants import NS
from wmr_controller.common.yaml_io import safe_load_bounded

INFINITE_NS = 9_223_372_036_854_775_807

# Old (metadata version <= 8) integer encodings, for reading older bags.
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown"}
for _names in (_RELIABILITY, _DURABILITY):
    _names[4] = "best_available"
_LIVELINESS[5] = "best_available"


@dataclass(frozen=True)
class QosProfileRecord:
    """One offered QoS profile; durations in nanoseconds."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False


def _duration_node(ns: int) -> dict[str, int]:
    return {"sec": ns // NS, "nsec": ns % NS}


def to_yaml_nodes(profiles) -> list[dict]:
    """The list of mappings rosbag2 writes under ``offered_qos_profiles`` (version 9)."""
    return [
        {
            "history": p.history,
            "depth": int(p.depth),
            "reliability": p.reliability,
            "durability": p.durability,
            "deadline": _duration_node(p.deadline_ns),
            "lifespan": _duration_node(p.lifespan_ns),
            "liveliness": p.liveliness,
            "liveliness_lease_duration": _duration_node(p.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(p.avoid_ros_namespace_conventions),
        }
        for p in profiles
    ]


def to_yaml_string(profiles) -> str:
    """The YAML text rosbag2 stores in MCAP channel metadata (no profiles -> '[]')."""
    nodes = to_yaml_nodes(profiles)
    if not nodes:
        return "[]"
    return yaml.safe_dump(nodes, sort_keys=False, default_flow_style=False).rstrip("\n")


def _policy(value, old_names: dict[int, str]) -> str:
    if isinstance(value, int):
        return old_names.get(value, "unknown")
    return str(value)


def _duration_ns(node) -> int:
    if not isinstance(node, dict):
        return INFINITE_NS
    ns = int(node.get("sec", 0)) * NS + int(node.get("nsec", 0))
    return min(ns, INFINITE_NS)


def parse_qos_profiles(text_or_nodes) -> list[QosProfileRecord]:
    """Profiles from a channel-metadata YAML string or a metadata.yaml list.

    Accepts both the version 9 names and the older integer codes. Raises ValueError when
    the text is not a list of profiles.
    """
    nodes = text_or_nodes
    if isinstance(text_or_nodes, str):
        if not text_or_nodes.strip():
            return []
        try:
            nodes = safe_load_bounded(text_or_nodes)
        except yaml.YAMLError as exc:
            raise ValueError(f"offered_qos_profiles is not YAML: {exc}") from None
    if nodes is None:
        return []
    if not isinstance(nodes, list) or not all(isinstance(n, dict) for n in nodes):
        raise ValueError("offered_qos_profiles is not a list of QoS profiles")
    try:
        return [
            QosProfileRecord(
                history=_policy(n.get("history", "keep_last"), _HISTORY),
                depth=int(n.get("depth", 10)),
                reliability=_policy(n.get("reliability", "reliable"), _RELIABILITY),
                durability=_policy(n.get("durability", "volatile"), _DURABILITY),
                deadline_ns=_duration_ns(n.get("deadline")),
                lifespan_ns=_duration_ns(n.get("lifespan")),
                liveliness=_policy(n.get("liveliness", "automatic"), _LIVELINESS),
                liveliness_lease_duration_ns=_duration_ns(n.get("liveliness_lease_duration")),
                avoid_ros_namespace_conventions=bool(
                    n.get("avoid_ros_namespace_conventions", False)
                ),
            )
            for n in nodes
        ]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bad QoS profile in offered_qos_profiles: {exc}") from None
