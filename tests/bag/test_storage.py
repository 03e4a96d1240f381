"""The .mcap pgp_bag writes: CRCs, compression, interop with rosbags, chunk damage named,
recovery of a bag whose writer never closed it, and the recorder's rate caps."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from pgp_bag.errors import BagMetadataError, BagStorageError
from pgp_bag.reader import BagReader, open_verified
from pgp_bag.recorder import RateCap, header_stamp_ns, parse_rate_caps
from pgp_bag.storage import McapFile
from pgp_bag.types import project_typestore
from pgp_bag.writer import BagWriter, WriterConfig

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "bags" / "sim_bridge_smoke"
TOPICS = ("/joint_states", "/clock", "/camera/color/image_raw")


def _source() -> tuple[dict, list]:
    with BagReader(SMOKE) as reader:
        topics = {t: reader.topics[t] for t in TOPICS}
        messages = [m for m in reader.messages(list(TOPICS))][:120]
    return topics, messages


def _write(path: Path, config: WriterConfig | None = None, close: bool = True) -> BagWriter:
    topics, messages = _source()
    writer = BagWriter(path, config)
    for t in topics.values():
        writer.add_topic(t.name, t.msgtype, t.offered_qos)
    for m in messages:
        writer.write(m.topic, m.timestamp_ns, m.data)
    if close:
        writer.close()
    return writer


def _content(path: Path) -> list[tuple[str, int, bytes]]:
    with BagReader(path) as reader:
        return [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()]


def _chunks(path: Path) -> list[tuple[int, int, int]]:
    """(offset, body length, CRC) of every chunk record."""
    data = path.read_bytes()
    pos, chunks = 8, []
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x06:
            chunks.append((pos, length, struct.unpack_from("<I", data, pos + 9 + 24)[0]))
        if opcode == 0x0F:
            break
        pos += 9 + length
    return chunks


def test_written_bags_carry_crcs_and_read_back_identically(tmp_path: Path) -> None:
    _write(tmp_path / "bag", WriterConfig(chunk_size=8192))
    chunks = _chunks(tmp_path / "bag" / "bag.mcap")
    assert len(chunks) > 3 and all(crc != 0 for _, _, crc in chunks)
    _, messages = _source()
    assert _content(tmp_path / "bag") == [(m.topic, m.timestamp_ns, m.data) for m in messages]
    with open_verified(tmp_path / "bag") as reader:
        assert not reader.recovered and reader.warning is None


def test_rosbags_reads_our_bags(tmp_path: Path) -> None:
    _write(tmp_path / "bag")
    topics, messages = _source()
    with Reader(tmp_path / "bag") as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            t.name: t.msgtype for t in topics.values()}
        assert {c.topic: c.ext.offered_qos_profiles for c in reader.connections} == {
            t.name: t.offered_qos for t in topics.values()}
        assert all(c.msgdef.data for c in reader.connections)  # ros2msg schema text
        read = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    assert sorted(read) == sorted((m.topic, m.timestamp_ns, m.data) for m in messages)


def test_crc_zero_bags_from_rosbags_are_accepted(tmp_path: Path) -> None:
    # Bags recorded before pgp_bag wrote its own mcap: every chunk CRC is 0 (unchecked).
    topics, messages = _source()
    with Writer(tmp_path / "old", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {t.name: writer.add_connection(t.name, t.msgtype, typestore=project_typestore(),
                                               offered_qos_profiles=t.offered_qos)
                 for t in topics.values()}
        for m in messages:
            writer.write(conns[m.topic], m.timestamp_ns, m.data)
    assert all(crc == 0 for _, _, crc in _chunks(tmp_path / "old" / "old.mcap"))
    with open_verified(tmp_path / "old") as reader:
        assert [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()] == [
            (m.topic, m.timestamp_ns, m.data) for m in messages]


def test_a_flipped_byte_is_refused_naming_file_topics_and_time_range(tmp_path: Path) -> None:
    _write(tmp_path / "bag", WriterConfig(chunk_size=8192))
    mcap = tmp_path / "bag" / "bag.mcap"
    offset, length, _ = _chunks(mcap)[2]
    data = bytearray(mcap.read_bytes())
    data[offset + 9 + length // 2] ^= 0x04
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagStorageError) as err:
        list(BagReader(tmp_path / "bag").messages())
    text = str(err.value)
    assert text.startswith(f"{mcap}: ") and f"the chunk at byte {offset} is damaged" in text
    assert "CRC-32" in text or "decompress" in text
    # The chunk's topics and receive times, read from the summary's chunk index.
    start, end = struct.unpack_from("<QQ", data, offset + 9)
    assert f"received {start / 1e9:.3f}..{end / 1e9:.3f} s" in text
    assert "/joint_states" in text or "/clock" in text or "/camera/color/image_raw" in text


def test_compression_shrinks_the_bag(tmp_path: Path) -> None:
    sizes = {}
    for compression in ("none", "zstd", "lz4"):
        _write(tmp_path / compression, WriterConfig(compression=compression))
        sizes[compression] = (tmp_path / compression / f"{compression}.mcap").stat().st_size
        assert _content(tmp_path / compression) == _content(tmp_path / "none")
    print(f"the same {len(_source()[1])} messages: {sizes} bytes")
    assert sizes["zstd"] < sizes["none"] / 2


def test_an_unclosed_bag_is_recovered_up_to_its_last_whole_chunk(tmp_path: Path) -> None:
    writer = _write(tmp_path / "live", WriterConfig(chunk_size=4096), close=False)
    # What a SIGKILL leaves: the flushed bytes, no metadata.yaml, no footer; and a last
    # chunk half written.
    bag = Path(shutil.copytree(tmp_path / "live", tmp_path / "killed"))
    mcap = bag / "live.mcap"
    chunks = _chunks(mcap)
    last_offset, last_length, _ = chunks[-1]
    mcap.write_bytes(mcap.read_bytes()[: last_offset + 9 + last_length // 2])
    writer.close()
    with BagReader(bag) as reader:
        assert reader.recovered
        recovered = [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()]
        assert reader.message_count == len(recovered)
        assert f"Recovered {len(recovered)} messages" in reader.warning
        assert "cut short" in reader.warning
    whole = _content(tmp_path / "live")
    assert 0 < len(recovered) < len(whole)
    assert recovered == whole[: len(recovered)]
    with pytest.raises(BagMetadataError, match="recorder was killed"):
        open_verified(bag)
    assert open_verified(bag, allow_recovered=True).recovered


def test_writer_flushes_chunks_as_they_close(tmp_path: Path) -> None:
    writer = _write(tmp_path / "live", WriterConfig(chunk_size=4096), close=False)
    on_disk = (tmp_path / "live" / "live.mcap").stat().st_size
    assert on_disk > 4096 and len(_chunks(tmp_path / "live" / "live.mcap")) >= 2
    writer.close()
    file = McapFile(tmp_path / "live" / "live.mcap")
    try:
        assert file.footer() is not None
    finally:
        file.close()


def test_rate_caps() -> None:
    assert parse_rate_caps(["/camera/color/image_raw:1", "/a/b:2.5"]) == {
        "/camera/color/image_raw": 1.0, "/a/b": 2.5}
    for bad in ("/x", "/x:0", "/x:fast", "x:1"):
        with pytest.raises(ValueError, match="TOPIC:HZ"):
            parse_rate_caps([bad])
    cap = RateCap(2.0)  # 5 Hz in, windows of 0.5 s: one message per window
    stamps = [i * 200_000_000 for i in range(25)]
    kept = [s for s in stamps if cap.admit(s)]
    assert kept == [0, 600_000_000, 1_000_000_000, 1_600_000_000, 2_000_000_000,
                    2_600_000_000, 3_000_000_000, 3_600_000_000, 4_000_000_000, 4_600_000_000]
    assert RateCap(2.0).admit(5) and cap.admit(0)  # a clock that went back starts over
    # Color and depth of one frame share a stamp: the same decision for both.
    _, messages = _source()
    image = next(m for m in messages if m.topic == "/camera/color/image_raw")
    header = project_typestore().deserialize_cdr(image.data, image.msgtype).header
    assert header_stamp_ns(image.data) == header.stamp.sec * 10**9 + header.stamp.nanosec
    assert header_stamp_ns(b"\x00\x01\x00\x00") is None
