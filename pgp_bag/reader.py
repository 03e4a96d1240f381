"""Reading a bag, refusing damaged ones with a reason instead of a traceback, and never
returning a message whose bytes differ from what was recorded without saying so.

Errors are typed by where the damage is (:mod:`pgp_bag.errors`):

* :class:`BagMetadataError`: metadata.yaml is not UTF-8, not YAML, lacks a key or has
  one of the wrong type (pgp_bag.metadata), or disagrees with the .mcap (topics, types,
  message counts). The message names metadata.yaml and the reason.
* :class:`BagStorageError`: the .mcap is missing, empty, cut short, or corrupt. A chunk
  whose records do not match its CRC-32 (or its stated size) is refused with the file,
  the chunk's byte offset, the topic(s) it holds and its receive-time range in seconds
  (absolute, and relative to the bag's start). The data section's and the summary's
  CRCs are checked too (pgp_bag.storage), and the messages read must add up to the
  counts the .mcap's statistics give.
* :class:`BagTypeError`: a topic's type is not in the typestore.

CRC 0: the mcap spec's "no CRC". Bags written by rosbags (pgp_bag before it wrote its
own mcap) have CRC 0 on every chunk; they are accepted, and damage inside their chunks
is found only where a message no longer decodes (:meth:`BagReader.verify`). Bags from
:class:`pgp_bag.writer.BagWriter` carry CRCs everywhere.

Recovery: a bag without metadata.yaml (a recorder killed before closing the bag) opens
with ``recovered`` True and a ``warning`` that says so and how many messages were
recovered. If the .mcap still has its footer and summary, topics and counts come from
the summary; if not (the usual SIGKILL case), the file's chunks are streamed in order up
to the first record cut by the end of the file, and the bag is what they hold.
:func:`open_verified` refuses recovered bags unless ``allow_recovered`` is given (the
player's ``--allow-recovered``). A bag that has metadata.yaml but a cut .mcap is not
recovered: metadata.yaml says the recording was closed, so the file was damaged later.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Schema

from pgp_bag.errors import BagMetadataError, BagStorageError, BagTypeError
from pgp_bag.metadata import METADATA, BagMetadata, TopicInfo, parse_offered_qos, read_metadata
from pgp_bag.storage import (
    ChunkDamageError,
    CorruptError,
    CutShortError,
    McapFile,
    StreamEnd,
    Summary,
)
from pgp_bag.types import project_typestore, require_known

__all__ = ["METADATA", "BagMessage", "BagReader", "TopicInfo", "open_verified"]

_KILLED = "the recorder was killed before closing the bag"


@dataclass(frozen=True)
class BagMessage:
    """One stored message: topic, type, receive time and its CDR bytes."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


class BagReader:
    """An open bag; use as a context manager. Raises BagError subclasses on damage.

    ``topics`` maps topic names to :class:`TopicInfo`; ``recovered`` and ``warning``
    tell a bag recovered from a recording that was not closed (module docstring).
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.recovered = False
        self.warning: str | None = None
        self.start_ns: int | None = None
        if not self.path.is_dir():
            raise BagMetadataError(f"{self.path}: not a bag folder")
        metadata = read_metadata(self.path) if (self.path / METADATA).is_file() else None
        self.storage = self._storage_path(metadata)
        self._channels: dict[int, Channel] = {}
        self._schemas: dict[int, Schema] = {}
        # Messages per channel id that the data section must hold, and which error a
        # difference is: the .mcap's own statistics (storage) or metadata.yaml's counts.
        self._expected: dict[int, int] | None = None
        self._expected_from = "statistics"
        self._metadata_counts: dict[str, int] = {}
        self._summary: Summary | None = None
        with self._storage_file() as file:
            self.topics = self._open(file, metadata)

    # -- opening ----------------------------------------------------------------------

    def _storage_path(self, metadata: BagMetadata | None) -> Path:
        if metadata is not None:
            storage = self.path / metadata.storage_file
            if not storage.is_file():
                if others := sorted(p.name for p in self.path.glob("*.mcap")):
                    raise BagMetadataError(f"{self.path}: {METADATA} names the storage file "
                                           f"{metadata.storage_file!r}, the folder holds {others}")
                raise BagStorageError(f"{self.path}: a storage file is missing "
                                      f"({metadata.storage_file}, named in {METADATA})")
            return storage
        candidates = sorted(self.path.glob("*.mcap"))
        if not candidates:
            raise BagMetadataError(f"{self.path}: no {METADATA} and no .mcap file: not a bag "
                                   f"(or {_KILLED} and before it wrote anything)")
        if len(candidates) > 1:
            raise BagMetadataError(f"{self.path}: no {METADATA} and {len(candidates)} .mcap "
                                   "files; cannot tell which is the bag")
        return candidates[0]

    def _open(self, file: McapFile, metadata: BagMetadata | None) -> dict[str, TopicInfo]:
        if file.size == 0:
            raise CutShortError("it is empty (0 bytes)"
                                + (f"; {_KILLED} before it wrote anything" if not metadata
                                   else ""))
        header = file.header()
        if header.profile != "ros2":
            raise CorruptError(f"its profile is {header.profile!r}, not ros2 (not a ROS 2 bag)")
        footer = file.footer()
        summary = file.summary(footer) if footer is not None else None
        self._summary = summary
        if summary is not None:
            self._channels.update(summary.channels)
            self._schemas.update(summary.schemas)
            if summary.statistics is not None:
                self._expected = dict(summary.statistics.channel_message_counts)
                for channel_id in self._channels:
                    self._expected.setdefault(channel_id, 0)
                if summary.statistics.message_count:
                    self.start_ns = summary.statistics.message_start_time
        if metadata is not None:
            if footer is None:
                raise CutShortError(
                    f"it ends at byte {file.size} without the mcap footer, although {METADATA} "
                    "says the recording was closed (the file was cut afterwards)")
            return self._agree(metadata, summary)
        self.recovered = True
        if summary is not None and summary.channels and self._expected is not None:
            topics = self._topics_from_channels(self._expected)
            self.warning = (f"{self.path}: no {METADATA} (the recorder was killed between "
                            f"finishing the .mcap and writing it, or it was deleted); the "
                            f".mcap is whole: "
                            f"{sum(t.count for t in topics.values())} messages on "
                            f"{len(topics)} topic(s), taken from its summary")
            return topics
        return self._recover_by_streaming(file, summary)

    def _agree(self, metadata: BagMetadata, summary: Summary | None) -> dict[str, TopicInfo]:
        """metadata.yaml's topics, after checking them against the .mcap's summary."""
        topics = {t.name: t for t in metadata.topics}
        by_topic = {c.topic: c for c in self._channels.values()}
        if summary is None or not summary.channels:
            # No summary to compare with: the data section is checked against metadata.yaml.
            self._expected, self._expected_from = None, "metadata"
            self._metadata_counts = {t.name: t.count for t in metadata.topics}
            self._require_known(topics)
            return topics
        for topic in metadata.topics:
            channel = by_topic.get(topic.name)
            if channel is None:
                raise BagMetadataError(f"{self.path}: {METADATA} lists {topic.name}, the .mcap "
                                       "has no such topic")
            schema = self._schemas.get(channel.schema_id)
            if schema is not None and schema.name != topic.msgtype:
                raise BagMetadataError(f"{self.path}: {METADATA} gives {topic.name} the type "
                                       f"{topic.msgtype}, the .mcap {schema.name}")
            if self._expected is not None and (held := self._expected[channel.id]) != topic.count:
                raise BagMetadataError(f"{self.path}: {METADATA} lists {topic.count} messages "
                                       f"on {topic.name}, the storage holds {held}")
        if extra := sorted(set(by_topic) - set(topics)):
            raise BagMetadataError(f"{self.path}: the .mcap holds {extra}, which {METADATA} does "
                                   "not list")
        self._require_known(topics)
        return topics

    def _require_known(self, topics: dict[str, TopicInfo]) -> None:
        for topic in topics.values():
            try:
                require_known(topic.msgtype)
            except BagTypeError as err:
                raise BagTypeError(f"{self.path}: topic {topic.name}: {err}") from None

    def _topics_from_channels(self, counts: dict[int, int]) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for channel in self._channels.values():
            schema = self._schemas.get(channel.schema_id)
            if schema is None:
                raise CorruptError(f"channel {channel.topic} has no schema")
            try:
                qos = parse_offered_qos(channel.metadata.get("offered_qos_profiles"))
            except ValueError as err:
                raise CorruptError(
                    f"channel {channel.topic}: offered_qos_profiles: {err}") from None
            try:
                require_known(schema.name)
            except BagTypeError as err:
                raise BagTypeError(f"{self.path}: topic {channel.topic}: {err}") from None
            if channel.topic in topics:
                raise CorruptError(f"topic {channel.topic} has two channels")
            topics[channel.topic] = TopicInfo(channel.topic, schema.name,
                                              counts.get(channel.id, 0), qos)
        return topics

    def _recover_by_streaming(self, file: McapFile, summary: Summary | None) -> dict[str,
                                                                                     TopicInfo]:
        counts: Counter[int] = Counter()
        end: StreamEnd | None = None
        last_ns = None
        for item in file.data_section(summary):
            if isinstance(item, StreamEnd):
                end = item
                continue
            for record in item if isinstance(item, list) else [item]:
                if isinstance(record, Schema):
                    self._schemas[record.id] = record
                elif isinstance(record, Channel):
                    self._channels[record.id] = record
                elif isinstance(record, Message):
                    if record.channel_id not in self._channels:
                        raise CorruptError(f"a message on channel id {record.channel_id}, which "
                                           "no channel record declares")
                    counts[record.channel_id] += 1
                    self.start_ns = (record.log_time if self.start_ns is None
                                     else min(self.start_ns, record.log_time))
                    last_ns = (record.log_time if last_ns is None
                               else max(last_ns, record.log_time))
        assert end is not None
        self._expected = {c: counts[c] for c in self._channels}
        topics = self._topics_from_channels(self._expected)
        total = sum(counts.values())
        span = (last_ns - self.start_ns) / 1e9 if total and self.start_ns is not None else 0.0
        how = (f"the file ends inside a record at byte {end.offset}" if end.cut
               else "the data section is whole but the footer is missing or damaged")
        self.warning = (f"{self.path}: the bag was cut short: no {METADATA}, {_KILLED}; {how}. "
                        f"Recovered {total} messages on {len(topics)} topic(s) ({span:.3f} s) "
                        "up to the last complete chunk")
        return topics

    # -- reading ----------------------------------------------------------------------

    @contextmanager
    def _storage_file(self) -> Iterator[McapFile]:
        """The open .mcap; its damage and I/O errors become BagStorageError."""
        try:
            file = McapFile(self.storage)
        except OSError as err:
            raise BagStorageError(f"{self.storage}: cannot open: {err.strerror}") from None
        try:
            yield file
        except (CorruptError, CutShortError, ChunkDamageError) as err:
            raise self._storage_error(err) from None
        except OSError as err:
            raise BagStorageError(f"{self.storage}: cannot read: {err.strerror}") from None
        finally:
            file.close()

    def _storage_error(self, err: Exception) -> BagStorageError:
        if isinstance(err, ChunkDamageError):
            topics = sorted({self._channels[c].topic if c in self._channels else f"channel {c}"
                             for c in err.channel_ids}) or ["unknown topics"]
            when = f"{err.start_ns / 1e9:.3f}..{err.end_ns / 1e9:.3f} s"
            if self.start_ns is not None:
                when += (f" (+{(err.start_ns - self.start_ns) / 1e9:.3f}.."
                         f"+{(err.end_ns - self.start_ns) / 1e9:.3f} s into the bag)")
            return BagStorageError(
                f"{self.storage}: the .mcap file is corrupt: the chunk at byte {err.offset} is "
                f"damaged ({err.reason}); it holds {', '.join(topics)} received {when}")
        if isinstance(err, CutShortError):
            return BagStorageError(f"{self.storage}: the .mcap file is cut short or empty: {err}")
        return BagStorageError(f"{self.storage}: the .mcap file is corrupt: {err}")

    @property
    def message_count(self) -> int:
        """Messages in the bag according to its metadata (or, recovered, its storage)."""
        return sum(t.count for t in self.topics.values())

    def messages(self, topics: list[str] | None = None) -> Iterator[BagMessage]:
        """Messages in file order (within a chunk, in receive-time order), of ``topics``
        only if given. Raises BagStorageError on the first damaged chunk, and at the end
        if the messages read do not add up to the bag's counts."""
        wanted = None if topics is None else set(topics)
        with self._storage_file() as file:
            yield from self._read(file, wanted)

    def _read(self, file: McapFile, wanted: set[str] | None) -> Iterator[BagMessage]:
        channels = dict(self._channels)
        schemas = dict(self._schemas)
        counts: Counter[int] = Counter()
        for item in file.data_section(self._summary):
            if isinstance(item, StreamEnd):
                if item.cut and not self.recovered:
                    raise CutShortError(f"it ends inside a record at byte {item.offset}")
                self._check_counts(counts, channels)
                return
            records = item if isinstance(item, list) else [item]
            for record in records:
                if isinstance(record, Schema):
                    schemas.setdefault(record.id, record)
                elif isinstance(record, Channel):
                    channels.setdefault(record.id, record)
            # A chunk's messages in receive-time order (a stable sort: file order on ties).
            batch = sorted((r for r in records if isinstance(r, Message)),
                           key=lambda m: m.log_time)
            yield from self._emit(batch, channels, schemas, counts, wanted)

    def _emit(self, batch: list[Message], channels: dict[int, Channel],
              schemas: dict[int, Schema], counts: Counter[int],
              wanted: set[str] | None) -> Iterator[BagMessage]:
        for message in batch:
            channel = channels.get(message.channel_id)
            if channel is None or channel.schema_id not in schemas:
                raise CorruptError(f"a message on channel id {message.channel_id}, which no "
                                   "channel (or its schema) declares")
            counts[message.channel_id] += 1
            if wanted is None or channel.topic in wanted:
                yield BagMessage(channel.topic, schemas[channel.schema_id].name,
                                 message.log_time, message.data)

    def _check_counts(self, counts: Counter[int], channels: dict[int, Channel]) -> None:
        if self._expected_from == "metadata":
            held = Counter({channels[c].topic: n for c, n in counts.items()})
            for topic, listed in self._metadata_counts.items():
                if held[topic] != listed:
                    raise BagMetadataError(f"{self.path}: {METADATA} lists {listed} messages on "
                                           f"{topic}, the storage holds {held[topic]}")
            return
        assert self._expected is not None
        for channel_id in set(self._expected) | set(counts):
            if counts[channel_id] != self._expected.get(channel_id, 0):
                topic = channels[channel_id].topic
                raise CorruptError(f"its statistics count {self._expected.get(channel_id, 0)} "
                                   f"messages on {topic}, its chunks hold {counts[channel_id]}")

    def verify(self) -> None:
        """Read every message (checking CRCs and counts), decode each one as its type;
        raise on damage."""
        store = project_typestore()
        counts: Counter[str] = Counter()
        for message in self.messages():
            try:
                store.deserialize_cdr(message.data, message.msgtype)
            except Exception as err:  # the typestore's decoders raise anything on bad bytes
                raise BagStorageError(
                    f"{self.storage}: message {counts[message.topic]} of {message.topic} does "
                    f"not decode as {message.msgtype} ({type(err).__name__}: {err})"
                ) from None
            counts[message.topic] += 1

    def close(self) -> None:
        """Nothing stays open between reads; kept for the context-manager protocol."""

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_verified(path: Path | str, *, allow_recovered: bool = False) -> BagReader:
    """Open ``path`` and verify every message. A recovered bag (no metadata.yaml) is
    refused with BagMetadataError unless ``allow_recovered``."""
    reader = BagReader(path)
    if reader.recovered and not allow_recovered:
        raise BagMetadataError(f"{reader.warning}; refusing a recovered bag here (the player "
                               "plays one with --allow-recovered)")
    reader.verify()
    return reader

