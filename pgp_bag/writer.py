"""Writing a bag: rosbag2 folder, mcap storage, metadata version 9 (what Jazzy writes)."""

from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from pgp_bag.errors import BagError, BagExistsError
from pgp_bag.types import project_typestore, require_known

BAG_VERSION = 9


class BagWriter:
    """Append serialized messages to a new bag; topics are added as they first appear."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagExistsError(f"{self.path} exists already; bags are never overwritten")
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._connections: dict[str, Connection] = {}
        self._writer.open()
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, offered_qos: list[Qos]) -> None:
        """Declare ``topic``; raises BagTypeError if its type is unknown to the typestore."""
        require_known(msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=project_typestore(), offered_qos_profiles=offered_qos
        )

    def has_topic(self, topic: str) -> bool:
        """True once ``topic`` was added."""
        return topic in self._connections

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Store one serialized (CDR) message received at ``timestamp_ns``."""
        self._writer.write(self._connections[topic], timestamp_ns, data)

    def close(self) -> None:
        """Finish the mcap file (summary, footer) and write metadata.yaml. Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except WriterError as err:
            raise BagError(f"{self.path}: closing failed: {err}") from None
