"""Writing a bag: rosbag2 folder, one .mcap written by the ``mcap`` library, and a
metadata.yaml (version 9, what Jazzy writes) at a clean close.

Why ``mcap.writer.Writer`` and not rosbags' writer: rosbags writes every chunk with CRC
0 and no data-section CRC, so a flipped byte inside a chunk was replayed as a changed
message that nothing could tell from the original; and it does not compress chunks, so
raw camera streams made bags of hundreds of MB. The format's own writer fills in each
chunk's ``uncompressed_crc`` and the DataEnd CRC as the mcap spec defines them, and
compresses chunks (zstd by default, :class:`WriterConfig`).

The file stays what ROS tools read (rosbag2's mcap layout): profile ``ros2``, one schema
per type with encoding ``ros2msg`` and the type's definition text, one channel per topic
with message encoding ``cdr`` and ``offered_qos_profiles`` in its metadata (YAML text, the
version 9 form), message log and publish time both the receive time, and a ``rosbag2``
metadata record holding the same YAML as metadata.yaml. rosbags' Reader opens these bags
(tests/bag check it).

Crash safety: a chunk is written and flushed to the operating system as soon as it
closes, which happens when it holds ``chunk_size`` bytes or when :meth:`BagWriter.tick`
finds it older than ``chunk_period_s``. A writer killed by SIGKILL therefore leaves a
.mcap whose whole chunks the reader recovers (pgp_bag.reader); at most the last
``chunk_period_s`` of messages are lost. (Flushed, not fsynced: a power cut may lose
more.)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import yaml
from mcap.writer import CompressionType, Writer
from rosbags.interfaces import Qos

from pgp_bag.errors import BagError, BagExistsError
from pgp_bag.metadata import TopicInfo, metadata_document, qos_yaml, write_metadata
from pgp_bag.types import message_definition

BAG_VERSION = 9
PROFILE = "ros2"
LIBRARY = "pgp_bag (mcap-python)"
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


@dataclass(frozen=True)
class WriterConfig:
    """How the .mcap is written."""

    # Chunk compression: "zstd" (default), "lz4" or "none".
    compression: str = "zstd"
    # A chunk is closed once its records exceed this many (uncompressed) bytes.
    chunk_size: int = 1 << 20
    # ... or, on tick(), once its first message is this old (wall seconds): what a
    # SIGKILL can lose at most.
    chunk_period_s: float = 1.0

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, "
                             f"got {self.compression!r}")
        if self.chunk_size <= 0 or not self.chunk_period_s > 0:
            raise ValueError("chunk_size and chunk_period_s must be > 0")


class BagWriter:
    """Append serialized messages to a new bag; topics are added as they first appear."""

    def __init__(self, path: Path, config: WriterConfig | None = None,
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.config = config or WriterConfig()
        if self.path.exists():
            raise BagExistsError(f"{self.path} exists already; bags are never overwritten")
        self.path.mkdir(parents=True)
        self.storage_file = f"{self.path.name}.mcap"
        self._file: BinaryIO = (self.path / self.storage_file).open("xb")
        self._writer = Writer(self._file, chunk_size=self.config.chunk_size,
                              compression=COMPRESSIONS[self.config.compression],
                              enable_crcs=True, enable_data_crcs=True)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._file.flush()
        self._written = self._file.tell()
        self._schemas: dict[str, tuple[int, str]] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicInfo] = {}
        self._counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._chunk_opened: float | None = None
        self.custom_data = dict(custom_data or {})
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, offered_qos: list[Qos]) -> None:
        """Declare ``topic``; raises BagTypeError if its type is unknown to the typestore."""
        if msgtype not in self._schemas:
            text, digest = message_definition(msgtype)
            schema_id = self._writer.register_schema(msgtype, "ros2msg", text.encode())
            self._schemas[msgtype] = (schema_id, digest)
        self._channels[topic] = self._writer.register_channel(
            topic, "cdr", self._schemas[msgtype][0],
            {"offered_qos_profiles": qos_yaml(offered_qos)})
        self._topics[topic] = TopicInfo(topic, msgtype, 0, list(offered_qos))
        self._counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        """True once ``topic`` was added."""
        return topic in self._channels

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Store one serialized (CDR) message received at ``timestamp_ns``."""
        if self._chunk_opened is None:
            self._chunk_opened = time.monotonic()
        self._writer.add_message(self._channels[topic], timestamp_ns, data, timestamp_ns,
                                 self._counts[topic])
        self._counts[topic] += 1
        self._start_ns = timestamp_ns if self._start_ns is None else min(self._start_ns,
                                                                         timestamp_ns)
        self._end_ns = max(self._end_ns, timestamp_ns)
        if self._file.tell() != self._written:  # the chunk closed: get it to the OS now
            self._file.flush()
            self._written = self._file.tell()
            self._chunk_opened = None

    def tick(self) -> None:
        """Close and flush the open chunk if it is ``chunk_period_s`` old (call it
        periodically; the recorder does from its discovery timer)."""
        opened = self._chunk_opened
        if opened is not None and time.monotonic() - opened >= self.config.chunk_period_s:
            self._writer.flush()
            self._written = self._file.tell()
            self._chunk_opened = None

    def _document(self) -> dict:
        topics = [(TopicInfo(t.name, t.msgtype, self._counts[t.name], t.offered_qos),
                   self._schemas[t.msgtype][1]) for t in self._topics.values()]
        start = self._start_ns or 0
        return metadata_document(self.storage_file, topics, start, self._end_ns,
                                 self.custom_data)

    def close(self) -> None:
        """Finish the mcap file (last chunk, summary, footer), then write metadata.yaml.
        Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            document = self._document()
            serialized = metadata_yaml_text(document["rosbag2_bagfile_information"])
            self._writer.add_metadata("rosbag2", {"serialized_metadata": serialized})
            self._writer.finish()
            self._file.close()
            write_metadata(self.path, document)
        except OSError as err:
            raise BagError(f"{self.path}: closing failed: {err}") from None


def metadata_yaml_text(info: dict) -> str:
    """The YAML text of metadata.yaml's ``rosbag2_bagfile_information`` (for the mcap
    ``rosbag2`` metadata record, as rosbag2's mcap plugin stores it)."""
    return yaml.safe_dump(info, default_flow_style=False, sort_keys=False).strip()
