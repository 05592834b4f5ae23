"""``metadata.yaml`` of a rosbag2 bag folder (metadata version 9, as ROS 2 Jazzy writes it)."""

import contextlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from wmr_controller.common.yaml_io import read_yaml_file

from . import qos_profiles

METADATA_VERSION = 9
METADATA_FILE_NAME = "metadata.yaml"


@dataclass
class TopicRecord:
    """One recorded topic and how many messages it has so far."""

    name: str
    type_name: str
    offered_qos_profiles: tuple = ()
    type_description_hash: str = ""
    message_count: int = 0
    serialization_format: str = "cdr"


@dataclass
class BagSummary:
    """What metadata.yaml says about a single-file MCAP bag; times in ns since the epoch."""

    file_name: str
    topics: dict[str, TopicRecord] = field(default_factory=dict)
    message_count: int = 0
    starting_time_ns: int = 0
    ending_time_ns: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = "jazzy"
    compression_format: str = ""  # rosbag2's whole-file compression: 'zstd' ...
    compression_mode: str = ""  # ... with 'FILE'; '' for none (MCAP chunk compression)

    def count(self, topic: TopicRecord, log_time_ns: int) -> None:
        """Account for one more message on ``topic`` received at ``log_time_ns``."""
        if self.message_count == 0:
            self.starting_time_ns = self.ending_time_ns = log_time_ns
        elif log_time_ns < self.starting_time_ns:
            self.starting_time_ns = log_time_ns
        elif log_time_ns > self.ending_time_ns:
            self.ending_time_ns = log_time_ns
        self.message_count += 1
        topic.message_count += 1

    @property
    def duration_ns(self) -> int:
        return self.ending_time_ns - self.starting_time_ns

    def to_node(self) -> dict:
        """The mapping under ``rosbag2_bagfile_information``, keys in rosbag2's order."""
        starting_time = {"nanoseconds_since_epoch": self.starting_time_ns}
        duration = {"nanoseconds": self.duration_ns}
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": duration,
            "starting_time": starting_time,
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type_name,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": qos_profiles.to_yaml_nodes(t.offered_qos_profiles),
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics.values()
            ],
            # chunk compression is MCAP-internal: rosbag2-level compression is only FILE's
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": [self.file_name],
            "files": [
                {
                    "path": self.file_name,
                    "starting_time": dict(starting_time),
                    "duration": dict(duration),
                    "message_count": self.message_count,
                }
            ],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }

    def to_yaml(self) -> str:
        return yaml.safe_dump(
            {"rosbag2_bagfile_information": self.to_node()},
            sort_keys=False,
            default_flow_style=False,
        )


def write_metadata_file(folder: Path, summary: BagSummary) -> None:
    """Replace ``folder/metadata.yaml`` atomically (write a temporary file, then rename); a
    failed write (a full disk) leaves the old file and no temporary one."""
    path = Path(folder) / METADATA_FILE_NAME
    temporary = path.with_name(METADATA_FILE_NAME + ".tmp")
    try:
        temporary.write_text(summary.to_yaml(), encoding="utf-8")
        os.replace(temporary, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            temporary.unlink(missing_ok=True)
        raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}") from None


def read_metadata_file(folder: Path) -> dict:
    """The ``rosbag2_bagfile_information`` mapping; ValueError when it is unreadable."""
    path = Path(folder) / METADATA_FILE_NAME
    try:
        node = read_yaml_file(path)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    info = node.get("rosbag2_bagfile_information") if isinstance(node, dict) else None
    if not isinstance(info, dict):
        raise ValueError(f"{path} has no rosbag2_bagfile_information")
    return info
