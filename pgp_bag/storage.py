"""Reading a bag's .mcap file record by record, checking every CRC the file carries.

The records are parsed by the ``mcap`` library's record classes; the framing (opcode,
length) is walked here rather than by ``mcap.stream_reader.StreamReader`` because the
reader needs what that class does not give: the byte offset of every record, a record
cut short by the end of the file told apart from a whole one (StreamReader accepts a
short read), and a record length bounded by the file's size before anything is read.

What is checked, and how damage is told:

* every chunk is decompressed with a bound on its output, must come out at its stated
  ``uncompressed_size`` and, when its ``uncompressed_crc`` is not 0, must match that
  CRC-32; a mismatch raises :class:`ChunkDamageError`, which knows the chunk's offset, time
  range and channels (from the summary's chunk index or the message indexes after it);
* the records inside a chunk must tile it exactly;
* the data section's CRC (the DataEnd record), when not 0, must match the CRC-32 of
  every byte before DataEnd;
* the summary's CRC (the footer), when not 0, must match the summary bytes.

A CRC of 0 means "not computed" (mcap spec); such a chunk or section is accepted
unchecked. Bags written by rosbags (before pgp_bag wrote its own mcap) have CRC 0
everywhere, so a flipped byte inside one of their chunks is found only if the message
no longer decodes (:meth:`pgp_bag.reader.BagReader.verify`).

A file that ends inside a record (a recorder killed by SIGKILL) yields everything up
to the last whole record and then :class:`StreamEnd` with ``cut=True``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Schema,
    Statistics,
)

MAGIC = b"\x89MCAP0\r\n"
_FRAME = struct.Struct("<BQ")
_FOOTER_BODY = 8 + 8 + 4
_FOOTER_BYTES = _FRAME.size + _FOOTER_BODY + len(MAGIC)
# A chunk may claim at most this many uncompressed bytes (rosbag2 and we write ~1 MiB).
MAX_CHUNK_BYTES = 1 << 30
_MIN_MESSAGE_BODY = 2 + 4 + 8 + 8


class CorruptError(Exception):
    """The file's bytes are not a valid mcap (the text says where and why)."""


class CutShortError(Exception):
    """The file ends before it should (the text says where)."""


class ChunkDamageError(Exception):
    """A chunk whose bytes do not match its CRC or size, with what it held."""

    def __init__(self, offset: int, start_ns: int, end_ns: int, channel_ids: tuple[int, ...],
                 reason: str) -> None:
        super().__init__(reason)
        self.offset = offset
        self.start_ns = start_ns
        self.end_ns = end_ns
        self.channel_ids = channel_ids
        self.reason = reason


@dataclass(frozen=True)
class StreamEnd:
    """The end of the data section: ``cut`` when the file ended inside a record."""

    offset: int
    cut: bool


@dataclass
class Summary:
    """What a whole file's summary section says."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    statistics: Statistics | None = None
    chunk_channels: dict[int, tuple[int, ...]] = field(default_factory=dict)
    summary_start: int = 0


class _Strict(ReadDataStream):
    """A record body reader for which a length beyond the body is an error, not a short
    value (nor an attempt to allocate it)."""

    def __init__(self, body: bytes) -> None:
        super().__init__(BytesIO(body))
        self._size = len(body)

    def read(self, length: int) -> bytes:
        if length > self._size - self.count:
            raise EndOfFile()
        return super().read(length)


_RECORDS = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk,
            Opcode.MESSAGE_INDEX: MessageIndex, Opcode.DATA_END: DataEnd,
            Opcode.HEADER: Header, Opcode.STATISTICS: Statistics,
            Opcode.CHUNK_INDEX: ChunkIndex}
"""The records the reader parses (besides messages, which need their length), by opcode."""


def _parse(opcode: int, body: bytes) -> object | None:
    """The mcap record in ``body``; None for records the reader does not need."""
    stream = _Strict(body)
    try:
        if opcode == Opcode.MESSAGE:
            if len(body) < _MIN_MESSAGE_BODY:
                raise CorruptError(f"a message record of {len(body)} bytes")
            return Message.read(stream, len(body))
        record = _RECORDS.get(opcode)
        return None if record is None else record.read(stream)
    except (EndOfFile, struct.error, UnicodeDecodeError, ValueError, OverflowError) as err:
        name = Opcode(opcode).name if opcode in Opcode._value2member_map_ else hex(opcode)
        raise CorruptError(f"a {name} record does not parse ({type(err).__name__})") from None


def _records(data: bytes) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of the records that must tile ``data`` exactly (a chunk's inside)."""
    pos = 0
    while pos < len(data):
        if len(data) - pos < _FRAME.size:
            raise CorruptError("a record frame overruns the chunk")
        opcode, length = _FRAME.unpack_from(data, pos)
        pos += _FRAME.size
        if length > len(data) - pos:
            raise CorruptError("a record overruns the chunk")
        yield opcode, data[pos:pos + length]
        pos += length


def _decompress(chunk: Chunk) -> bytes:
    """The chunk's records, decompressed to at most its stated size (plus one byte, to
    tell a longer output)."""
    size = chunk.uncompressed_size
    if size > MAX_CHUNK_BYTES:
        raise CorruptError(f"the chunk claims {size} uncompressed bytes")
    try:
        if chunk.compression == "":
            return chunk.data
        if chunk.compression == "zstd":
            reader = zstandard.ZstdDecompressor().stream_reader(BytesIO(chunk.data))
            parts: list[bytes] = []
            total = 0
            while total <= size and (part := reader.read(min(1 << 20, size + 1 - total))):
                parts.append(part)
                total += len(part)
            return b"".join(parts)
        if chunk.compression == "lz4":
            return lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
    except (zstandard.ZstdError, RuntimeError, ValueError, OSError) as err:
        raise CorruptError(f"the {chunk.compression} data does not decompress ({err})") from None
    raise CorruptError(f"unknown chunk compression {chunk.compression!r}")


def chunk_records(chunk: Chunk) -> list[object]:
    """The Schema, Channel and Message records inside ``chunk``, after checking its size
    and CRC; CorruptError (text without the chunk's position) on damage."""
    data = _decompress(chunk)
    if len(data) != chunk.uncompressed_size:
        raise CorruptError(f"it decompresses to {len(data)} bytes, not the "
                             f"{chunk.uncompressed_size} it states")
    if chunk.uncompressed_crc != 0 and (crc := zlib.crc32(data)) != chunk.uncompressed_crc:
        raise CorruptError(f"CRC-32 {crc:08x} of its records, not the "
                                  f"{chunk.uncompressed_crc:08x} it states")
    records = []
    for opcode, body in _records(data):
        if opcode in (Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL):
            records.append(_parse(opcode, body))
    return records


class McapFile:
    """One open .mcap file, read sequentially or by its summary."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: BinaryIO = path.open("rb")
        self.size = path.stat().st_size

    def close(self) -> None:
        self._file.close()

    def header(self) -> Header:
        """The header record after the magic; CutShortError/CorruptError if absent."""
        self._file.seek(0)
        start = self._file.read(len(MAGIC) + _FRAME.size)
        if len(start) < len(MAGIC):
            if MAGIC.startswith(start):
                raise CutShortError(f"it is {self.size} bytes long, shorter than the mcap magic")
            raise CorruptError("it does not start with the mcap magic")
        if start[:len(MAGIC)] != MAGIC:
            raise CorruptError("it does not start with the mcap magic")
        if len(start) < len(MAGIC) + _FRAME.size:
            raise CutShortError(f"it ends at byte {self.size}, inside the header record")
        opcode, length = _FRAME.unpack_from(start, len(MAGIC))
        if opcode != Opcode.HEADER:
            raise CorruptError(f"the record at byte {len(MAGIC)} is opcode {opcode:#04x}, not "
                                 "the header")
        if length > self.size - len(start):
            raise CutShortError(f"it ends at byte {self.size}, inside the header record")
        record = _parse(opcode, self._file.read(length))
        assert isinstance(record, Header)
        return record

    def footer(self) -> Footer | None:
        """The footer, or None when the file does not end with one (cut short)."""
        if self.size < len(MAGIC) * 2 + _FOOTER_BYTES - len(MAGIC):
            return None
        self._file.seek(self.size - _FOOTER_BYTES)
        data = self._file.read(_FOOTER_BYTES)
        if data[-len(MAGIC):] != MAGIC or data[:_FRAME.size] != _FRAME.pack(Opcode.FOOTER,
                                                                              _FOOTER_BODY):
            return None
        summary_start, summary_offset_start, summary_crc = struct.unpack_from(
            "<QQI", data, _FRAME.size)
        return Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                      summary_crc=summary_crc)

    def summary(self, footer: Footer) -> Summary:
        """The summary section named by ``footer``, after checking its CRC."""
        footer_start = self.size - _FOOTER_BYTES
        summary = Summary(summary_start=footer.summary_start)
        if footer.summary_start == 0:
            return summary
        if not len(MAGIC) < footer.summary_start <= footer_start:
            raise CorruptError(f"the footer's summary offset {footer.summary_start} is outside "
                                 "the file")
        self._file.seek(footer.summary_start)
        data = self._file.read(footer_start - footer.summary_start)
        if footer.summary_crc != 0:
            crc = zlib.crc32(data)
            crc = zlib.crc32(_FRAME.pack(Opcode.FOOTER, _FOOTER_BODY), crc)
            crc = zlib.crc32(struct.pack("<QQ", footer.summary_start,
                                         footer.summary_offset_start), crc)
            if crc != footer.summary_crc:
                raise CorruptError("its summary section does not match the footer's CRC")
        for opcode, body in _records(data):
            record = _parse(opcode, body)
            if isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, ChunkIndex):
                summary.chunk_channels[record.chunk_start_offset] = tuple(
                    sorted(record.message_index_offsets))
        return summary

    def _frames(self, start: int) -> Iterator[tuple[int, int, bytes] | StreamEnd]:
        """(offset, opcode, body) from ``start``; a StreamEnd(cut=True) where the file
        ends inside a record."""
        self._file.seek(start)
        offset = start
        while True:
            frame = self._file.read(_FRAME.size)
            if len(frame) < _FRAME.size:
                yield StreamEnd(offset, cut=True)
                return
            opcode, length = _FRAME.unpack(frame)
            if length > self.size - offset - _FRAME.size:
                yield StreamEnd(offset, cut=True)
                return
            body = self._file.read(length)
            yield offset, opcode, frame + body
            offset += _FRAME.size + length

    def data_section(self, summary: Summary | None = None) -> Iterator[object]:
        """The data section in file order: Schema, Channel and Message records outside
        chunks, a list of each chunk's records (after checking the chunk), then a
        StreamEnd. ChunkDamageError for a chunk that fails its checks, CorruptError for
        other damage."""
        # A damaged chunk is reported once the message indexes after it are read (they
        # name its channels when there is no summary).
        damaged: tuple[int, int, int, str] | None = None
        damaged_ids: list[int] = []
        for item in self._frames(len(MAGIC)):
            if isinstance(item, StreamEnd):
                if damaged is not None:
                    raise self._damage(damaged, damaged_ids, summary)
                yield item
                return
            offset, opcode, raw = item
            body = raw[_FRAME.size:]
            if damaged is not None:
                if opcode == Opcode.MESSAGE_INDEX:
                    index = _parse(opcode, body)
                    assert isinstance(index, MessageIndex)
                    damaged_ids.append(index.channel_id)
                    continue
                raise self._damage(damaged, damaged_ids, summary)
            if opcode == Opcode.CHUNK:
                try:
                    chunk = _parse(opcode, body)
                    assert isinstance(chunk, Chunk)
                    records = chunk_records(chunk)
                except CorruptError as err:
                    # The times lead the chunk record; they are not under its CRC.
                    times = struct.unpack_from("<QQ", body) if len(body) >= 16 else (0, 0)
                    damaged = (offset, *times, str(err))
                    continue
                yield records
            elif opcode in (Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL):
                yield _parse(opcode, body)
            elif opcode == Opcode.DATA_END:
                self._check_data_end(offset, len(raw), body, summary)
                yield StreamEnd(offset, cut=False)
                return
            elif opcode == Opcode.HEADER and offset != len(MAGIC):
                raise CorruptError(f"a second header record at byte {offset}")
            elif opcode == Opcode.FOOTER:
                raise CorruptError(f"a footer at byte {offset}, before the data section ended")

    def _check_data_end(self, offset: int, length: int, body: bytes,
                        summary: Summary | None) -> None:
        record = _parse(Opcode.DATA_END, body)
        assert isinstance(record, DataEnd)
        if record.data_section_crc != 0:
            crc = self._crc_until(offset)
            if crc != record.data_section_crc:
                raise CorruptError(
                    f"the data section's CRC-32 is {crc:08x}, not the "
                    f"{record.data_section_crc:08x} its DataEnd record states (damage outside "
                    "the chunks)")
        end = offset + length
        if summary is not None and summary.summary_start and end != summary.summary_start:
            raise CorruptError(f"the data section ends at byte {end}, the summary starts at "
                                 f"byte {summary.summary_start}")

    def _crc_until(self, end: int) -> int:
        """CRC-32 of the file's bytes before ``end``."""
        position = self._file.tell()
        self._file.seek(0)
        crc = 0
        remaining = end
        while remaining > 0 and (block := self._file.read(min(remaining, 1 << 20))):
            crc = zlib.crc32(block, crc)
            remaining -= len(block)
        self._file.seek(position)
        return crc

    @staticmethod
    def _damage(damaged: tuple[int, int, int, str], ids: list[int],
                summary: Summary | None) -> ChunkDamageError:
        offset, start_ns, end_ns, reason = damaged
        if summary is not None and offset in summary.chunk_channels:
            ids = list(summary.chunk_channels[offset])
        return ChunkDamageError(offset, start_ns, end_ns, tuple(sorted(set(ids))), reason)
