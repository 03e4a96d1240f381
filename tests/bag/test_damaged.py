"""Damaged bags are refused with a typed error and a reason; the CLI says it in one line."""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from rosbags.rosbag2 import StoragePlugin, Writer

from pgp_bag.errors import (
    BagError,
    BagExistsError,
    BagMetadataError,
    BagStorageError,
    BagTypeError,
)
from pgp_bag.reader import BagReader, open_verified
from pgp_bag.writer import BagWriter

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "bags" / "sim_bridge_smoke"


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    """A private copy of the committed smoke bag, to damage."""
    return Path(shutil.copytree(SMOKE, tmp_path / "bag"))


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def _edit_metadata(bag: Path, change: Callable[[dict], None]) -> None:
    path = bag / "metadata.yaml"
    document = yaml.safe_load(path.read_text())
    change(document["rosbag2_bagfile_information"])
    path.write_text(yaml.safe_dump(document))


def test_the_smoke_bag_is_whole() -> None:
    with open_verified(SMOKE) as reader:
        assert reader.topics["/camera/color/image_raw"].msgtype == "sensor_msgs/msg/Image"
        assert reader.topics["/sim/ground_truth"].msgtype == "pgp_interfaces/msg/GroundTruth"
        assert reader.topics["/clock"].count > 0
        assert reader.message_count == sum(1 for _ in reader.messages())


def _no_metadata(bag: Path) -> None:
    (bag / "metadata.yaml").unlink()


def _garbage_metadata(bag: Path) -> None:
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")


def _metadata_without_topics(bag: Path) -> None:
    _edit_metadata(bag, lambda m: m.pop("topics_with_message_count"))


def _future_version(bag: Path) -> None:
    _edit_metadata(bag, lambda m: m.update(version=42))


def _no_mcap(bag: Path) -> None:
    _mcap(bag).unlink()


def _empty_mcap(bag: Path) -> None:
    _mcap(bag).write_bytes(b"")


def _cut_mcap(bag: Path) -> None:
    data = _mcap(bag).read_bytes()
    _mcap(bag).write_bytes(data[: len(data) // 2])


def _scribbled_mcap(bag: Path) -> None:
    path = _mcap(bag)
    data = bytearray(path.read_bytes())
    data[8:4096] = b"\xff" * (4096 - 8)  # the header record and the first chunk's start
    path.write_bytes(bytes(data))


def _renamed_type(bag: Path) -> None:
    def rename(meta: dict) -> None:
        meta["topics_with_message_count"][0]["topic_metadata"]["type"] = "nope_msgs/msg/Nope"

    _edit_metadata(bag, rename)


def _unknown_type(bag: Path) -> None:
    """A bag (written by rosbags, which takes any definition) of a type we do not know."""
    shutil.rmtree(bag)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/nope", "nope_msgs/msg/Nope", msgdef="int32 x",
                                     rihs01="RIHS01_" + "0" * 64)
        writer.write(conn, 1, b"\x00\x01\x00\x00\x07\x00\x00\x00")


def _wrong_count(bag: Path) -> None:
    def inflate(meta: dict) -> None:
        for topic in meta["topics_with_message_count"]:
            if topic["topic_metadata"]["name"] == "/clock":
                topic["message_count"] += 5
        meta["message_count"] += 5

    _edit_metadata(bag, inflate)


def _wrong_total(bag: Path) -> None:
    _edit_metadata(bag, lambda m: m.update(message_count=m["message_count"] + 1))


def _non_utf8_metadata(bag: Path) -> None:
    path = bag / "metadata.yaml"
    path.write_bytes(path.read_bytes().replace(b"rosbag2_bagfile_information", b"rosbag2_\xff"))


def _metadata_wrong_type(bag: Path) -> None:
    _edit_metadata(bag, lambda m: m.update(version="nine"))


def _metadata_not_a_mapping(bag: Path) -> None:
    (bag / "metadata.yaml").write_text("- just\n- a list\n")


def _half_metadata(bag: Path) -> None:
    path = bag / "metadata.yaml"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _flipped_chunk_byte(bag: Path) -> None:
    path = _mcap(bag)
    data = bytearray(path.read_bytes())
    offset, _ = _first_chunk(bytes(data))
    data[offset + 200] ^= 0x10  # inside the first chunk's compressed records
    path.write_bytes(bytes(data))


def _flipped_message_index(bag: Path) -> None:
    path = _mcap(bag)
    data = bytearray(path.read_bytes())
    offset, length = _first_chunk(bytes(data))
    after = offset + 9 + length  # the message index records that follow the chunk
    assert data[after] == 0x07
    data[after + 9 + 2 + 4 + 3] ^= 0x01  # a byte of the first index entry's timestamp
    path.write_bytes(bytes(data))


def _first_chunk(data: bytes) -> tuple[int, int]:
    """Offset and body length of the first chunk record of an mcap file."""
    pos = 8
    while data[pos] != 0x06:
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return pos, struct.unpack_from("<Q", data, pos + 1)[0]


DAMAGE = [
    (_no_metadata, BagMetadataError, "recorder was killed"),
    (_garbage_metadata, BagMetadataError, "bad metadata.yaml: not valid YAML"),
    (_half_metadata, BagMetadataError, "bad metadata.yaml"),
    (_non_utf8_metadata, BagMetadataError, "bad metadata.yaml: not UTF-8 text (byte 0xff"),
    (_metadata_wrong_type, BagMetadataError, "version is 'nine' (str), expected int"),
    (_metadata_not_a_mapping, BagMetadataError, "not a mapping"),
    (_metadata_without_topics, BagMetadataError, "topics_with_message_count"),
    (_future_version, BagMetadataError, "version 42"),
    (_no_mcap, BagStorageError, "missing"),
    (_empty_mcap, BagStorageError, "cut short or empty"),
    (_cut_mcap, BagStorageError, "cut short"),
    (_scribbled_mcap, BagStorageError, "corrupt"),
    (_renamed_type, BagMetadataError, "the type nope_msgs/msg/Nope, the .mcap "),
    (_unknown_type, BagTypeError, "nope_msgs/msg/Nope"),
    (_wrong_count, BagMetadataError, "the storage holds"),
    (_wrong_total, BagMetadataError, "the topics' counts add up to"),
    (_flipped_chunk_byte, BagStorageError, "the chunk at byte"),
    (_flipped_message_index, BagStorageError, "the data section's CRC-32"),
]


@pytest.mark.parametrize(("damage", "error", "reason"), DAMAGE, ids=[d[0].__name__ for d in DAMAGE])
def test_damaged_bag_is_rejected_with_a_reason(
    bag: Path, damage: Callable[[Path], None], error: type[BagError], reason: str
) -> None:
    damage(bag)
    with pytest.raises(error) as err:
        open_verified(bag).close()
    assert reason in str(err.value)
    assert str(bag) in str(err.value)


def _not_a_bag(bag: Path) -> None:
    shutil.rmtree(bag)
    bag.write_text("a file where a bag folder should be\n")


PLAYER_DAMAGE = [(_cut_mcap, "cut short"), (_no_metadata, "recorder was killed"),
                 (_unknown_type, "nope_msgs/msg/Nope"), (_not_a_bag, "not a bag folder")]


@pytest.mark.parametrize(("damage", "reason"), PLAYER_DAMAGE,
                         ids=["cut", "no_metadata", "unknown_type", "not_a_bag"])
def test_player_cli_refuses_damaged_bag_in_one_line(
    bag: Path, damage: Callable[[Path], None], reason: str
) -> None:
    damage(bag)
    result = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "play_bag.py"), str(bag)],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )
    assert result.returncode == 1
    assert result.stderr.startswith("play_bag: ") and result.stderr.count("\n") == 1
    assert reason in result.stderr and str(bag) in result.stderr
    assert "Traceback" not in result.stderr


def test_writer_never_overwrites(bag: Path) -> None:
    with pytest.raises(BagExistsError, match="exists already"):
        BagWriter(bag)


def test_writer_refuses_unknown_types(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "new")
    with pytest.raises(BagTypeError, match="unknown"):
        writer.add_topic("/x", "nope_msgs/msg/Nope", [])
    with pytest.raises(BagTypeError, match="not a message type"):
        writer.add_topic("/x/_action/feedback", "pgp_interfaces/action/Fetch_FeedbackMessage", [])
    writer.close()
    with BagReader(tmp_path / "new") as reader:
        assert reader.topics == {}
