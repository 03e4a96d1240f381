"""Reading a bag, refusing damaged ones with a reason instead of a traceback.

rosbags raises many kinds of errors on damaged input (its ReaderError, but also
struct/value/index errors from a cut file); every one is turned into a typed
:class:`~pgp_bag.errors.BagError` that names the bag and what is wrong with it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import Reader, ReaderError

from pgp_bag.errors import BagError, BagMetadataError, BagStorageError, BagTypeError
from pgp_bag.types import project_typestore, require_known

METADATA = "metadata.yaml"


@dataclass(frozen=True)
class TopicInfo:
    """One recorded topic."""

    name: str
    msgtype: str
    count: int
    offered_qos: list[Qos]


@dataclass(frozen=True)
class BagMessage:
    """One stored message: topic, type, receive time and its CDR bytes."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


def _storage_reason(err: Exception) -> str:
    text = str(err)
    if "end magic" in text or "footer" in text.lower() or "seems to be empty" in text:
        return f"the .mcap file is cut short or empty, the recording was interrupted ({text})"
    if "missing" in text:
        return f"a storage file is missing ({text})"
    return f"the .mcap file is corrupt ({type(err).__name__}: {text})"


class BagReader:
    """An open bag; use as a context manager. Raises BagError subclasses on damage."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._check_layout()
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except ReaderError as err:
            text = str(err)
            if "metadata" in text.lower() or "YAML" in text or "version" in text.lower():
                raise BagMetadataError(f"{self.path}: bad {METADATA}: {text}") from None
            raise BagStorageError(f"{self.path}: {_storage_reason(err)}") from None
        except Exception as err:
            raise BagStorageError(f"{self.path}: {_storage_reason(err)}") from None
        try:
            self.topics = self._topic_infos(self._reader.connections)
        except BagError:
            self._reader.close()
            raise

    def _check_layout(self) -> None:
        if not self.path.is_dir():
            raise BagMetadataError(f"{self.path}: not a bag folder")
        if not (self.path / METADATA).is_file():
            raise BagMetadataError(
                f"{self.path}: no {METADATA}; the recorder was killed before closing the bag, "
                "or this is not a bag"
            )

    def _topic_infos(self, connections: list[Connection]) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for conn in connections:
            try:
                require_known(conn.msgtype)
            except BagTypeError as err:
                raise BagTypeError(f"{self.path}: topic {conn.topic}: {err}") from None
            ext = conn.ext
            qos = ext.offered_qos_profiles if isinstance(ext, ConnectionExtRosbag2) else []
            if conn.topic in topics:
                raise BagMetadataError(f"{self.path}: topic {conn.topic} is stored twice")
            topics[conn.topic] = TopicInfo(conn.topic, conn.msgtype, conn.msgcount, list(qos))
        return topics

    @property
    def message_count(self) -> int:
        """Messages in the bag according to its metadata."""
        return sum(t.count for t in self.topics.values())

    def messages(self, topics: list[str] | None = None) -> Iterator[BagMessage]:
        """Messages in time order, of ``topics`` only if given."""
        wanted = [c for c in self._reader.connections if topics is None or c.topic in topics]
        try:
            for conn, timestamp, data in self._reader.messages(connections=wanted):
                yield BagMessage(conn.topic, conn.msgtype, timestamp, bytes(data))
        except Exception as err:
            raise BagStorageError(f"{self.path}: {_storage_reason(err)}") from None

    def verify(self) -> None:
        """Decode every message and compare counts with metadata.yaml; raise on damage."""
        store = project_typestore()
        counts: Counter[str] = Counter()
        for message in self.messages():
            try:
                store.deserialize_cdr(message.data, message.msgtype)
            except Exception as err:
                raise BagStorageError(
                    f"{self.path}: message {counts[message.topic]} of {message.topic} does not "
                    f"decode as {message.msgtype} ({type(err).__name__}: {err})"
                ) from None
            counts[message.topic] += 1
        for topic in self.topics.values():
            if counts[topic.name] != topic.count:
                raise BagMetadataError(
                    f"{self.path}: {METADATA} lists {topic.count} messages on {topic.name}, "
                    f"the storage holds {counts[topic.name]}"
                )

    def close(self) -> None:
        """Close the storage files."""
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_verified(path: Path | str) -> BagReader:
    """Open ``path`` and verify every message; the reader is returned open."""
    reader = BagReader(path)
    try:
        reader.verify()
    except BagError:
        reader.close()
        raise
    return reader
