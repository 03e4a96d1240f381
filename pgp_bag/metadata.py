"""metadata.yaml of a rosbag2 bag: written in the version 9 form (what Jazzy writes) and
read strictly, so that a damaged file is reported as a damaged metadata.yaml.

Reading checks, in order: the file's bytes are UTF-8, they parse as YAML, and every key
the reader uses is there with the right type (versions 5 to 9, storage ``mcap``, one
storage file, no file- or message-level compression, CDR topics). Each failure raises
:class:`~pgp_bag.errors.BagMetadataError` naming the bag, metadata.yaml and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any

import yaml
from rosbags.interfaces import Qos
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

from pgp_bag.errors import BagMetadataError

METADATA = "metadata.yaml"
VERSION = 9
OLDEST_VERSION = 5


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic."""

    name: str
    msgtype: str
    count: int
    offered_qos: list[Qos]


@dataclass(frozen=True)
class BagMetadata:
    """What the reader takes from metadata.yaml."""

    version: int
    storage_file: str
    message_count: int
    topics: list[TopicInfo]
    custom_data: dict[str, str]


def qos_yaml(offered: list[Qos]) -> str:
    """``offered`` as the YAML text stored in an mcap channel's ``offered_qos_profiles``."""
    return yaml.safe_dump(dump_qos_v9(offered), default_flow_style=False, sort_keys=False).strip()


def parse_offered_qos(value: object) -> list[Qos]:
    """Offered QoS profiles from metadata.yaml (a list) or an mcap channel (YAML text)."""
    if value in (None, "", []):
        return []
    if not isinstance(value, list | str):
        raise ValueError(f"expected a list or YAML text, got {type(value).__name__}")
    try:
        return parse_qos(value)
    except (ReaderError, KeyError, TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{type(err).__name__}: {err}") from None


def metadata_document(storage_file: str, topics: list[tuple[TopicInfo, str]],
                      start_ns: int, end_ns: int, custom_data: dict[str, str]) -> dict[str, Any]:
    """The version 9 metadata.yaml document of a bag: ``topics`` pairs each topic with its
    RIHS01 type hash; ``start_ns``..``end_ns`` are the first and last receive times."""
    count = sum(t.count for t, _ in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    return {"rosbag2_bagfile_information": {
        "version": VERSION,
        "storage_identifier": "mcap",
        "relative_file_paths": [storage_file],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": dump_qos_v9(t.offered_qos),
                                "type_description_hash": digest},
             "message_count": t.count}
            for t, digest in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": storage_file, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": dict(custom_data) or None,
        "ros_distro": "jazzy",
    }}


def write_metadata(bag: Path, document: dict[str, Any]) -> None:
    """Write ``document`` as ``bag/metadata.yaml`` (through a temporary file, so that a
    reader never sees half of one)."""
    tmp = bag / f"{METADATA}.tmp"
    tmp.write_text(yaml.safe_dump(document, default_flow_style=False, sort_keys=False), "utf-8")
    tmp.replace(bag / METADATA)


class _Fields:
    """Typed look-ups in one mapping of the document; errors name the key's path."""

    def __init__(self, bag: Path, where: str, data: object) -> None:
        self.bag, self.where = bag, where
        if not isinstance(data, dict):
            self.fail(f"{where or 'the document'} is a {type(data).__name__}, not a mapping")
        self.data: dict[str, Any] = data

    def fail(self, reason: str) -> None:
        raise BagMetadataError(f"{self.bag}: bad {METADATA}: {reason}")

    def get(self, key: str, kind: type | tuple[type, ...], default: object = ...) -> Any:
        name = f"{self.where}.{key}" if self.where else key
        if key not in self.data:
            if default is not ...:
                return default
            self.fail(f"the key {name} is missing")
        value = self.data[key]
        if not isinstance(value, kind) or isinstance(value, bool):  # no key here is a bool
            wanted = kind.__name__ if isinstance(kind, type) else " or ".join(
                k.__name__ for k in kind)
            self.fail(f"{name} is {value!r} ({type(value).__name__}), expected {wanted}")
        return value

    def count(self, key: str) -> int:
        value = self.get(key, int)
        if value < 0:
            self.fail(f"{self.where}.{key} is negative ({value})")
        return value

    def sub(self, key: str) -> _Fields:
        return _Fields(self.bag, f"{self.where}.{key}" if self.where else key, self.get(key, dict))


def read_metadata(bag: Path) -> BagMetadata:
    """Parse and check ``bag/metadata.yaml``; BagMetadataError names what is wrong."""
    path = bag / METADATA
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise BagMetadataError(f"{bag}: cannot read {METADATA}: {err.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise BagMetadataError(
            f"{bag}: bad {METADATA}: not UTF-8 text (byte {raw[err.start]:#04x} at offset "
            f"{err.start})") from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as err:
        reason = " ".join(str(err).split())
        raise BagMetadataError(f"{bag}: bad {METADATA}: not valid YAML ({reason})") from None
    info = _Fields(bag, "", document).sub("rosbag2_bagfile_information")
    version = info.get("version", int)
    if not OLDEST_VERSION <= version <= VERSION:
        info.fail(f"version {version} is not supported (this reader knows {OLDEST_VERSION} "
                  f"to {VERSION})")
    if (storage := info.get("storage_identifier", str)) != "mcap":
        info.fail(f"storage_identifier {storage!r} is not supported (only mcap)")
    files = info.get("relative_file_paths", list)
    if len(files) != 1 or not isinstance(files[0], str) or not PurePath(files[0]).name:
        info.fail(f"relative_file_paths is {files!r}, not one file name (split bags are not "
                  "supported)")
    mode = info.get("compression_mode", (str, type(None)), "") or ""
    if mode.lower() not in ("", "none"):
        info.fail(f"compression_mode {mode!r} is not supported (chunk compression inside the "
                  ".mcap is)")
    message_count = info.count("message_count")
    topics: list[TopicInfo] = []
    entries = info.get("topics_with_message_count", list)
    for i, entry in enumerate(entries):
        item = _Fields(bag, f"topics_with_message_count[{i}]", entry)
        meta = item.sub("topic_metadata")
        name = meta.get("name", str)
        if (fmt := meta.get("serialization_format", str)) != "cdr":
            meta.fail(f"topic {name}: serialization_format {fmt!r} is not supported (only cdr)")
        try:
            qos = parse_offered_qos(meta.get("offered_qos_profiles", (list, str, type(None)), []))
        except ValueError as err:
            meta.fail(f"topic {name}: offered_qos_profiles: {err}")
        if any(t.name == name for t in topics):
            meta.fail(f"topic {name} is listed twice")
        topics.append(TopicInfo(name, meta.get("type", str), item.count("message_count"), qos))
    if (total := sum(t.count for t in topics)) != message_count:
        info.fail(f"message_count is {message_count}, the topics' counts add up to {total}")
    custom = info.get("custom_data", (dict, type(None)), None) or {}
    return BagMetadata(version, PurePath(files[0]).name, message_count, topics,
                       {str(k): str(v) for k, v in custom.items()})
