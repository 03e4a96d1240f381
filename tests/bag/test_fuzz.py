"""Property: a damaged copy of a bag is refused with the right BagError subclass and a
message, or it reads back exactly the original messages; a bag without metadata.yaml
reads back, flagged as recovered, a prefix of them. Never changed bytes, never another
exception type.

The bag is small (one topic's and /clock's messages from the smoke bag, 2 KiB chunks)
so that each example takes milliseconds; every test draws at most 60 examples.
"""

from __future__ import annotations

import shutil
import struct
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pgp_bag.errors import BagError, BagMetadataError, BagStorageError
from pgp_bag.reader import BagReader
from pgp_bag.writer import BagWriter, WriterConfig

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "bags" / "sim_bridge_smoke"
FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
_ROOT = Path(tempfile.mkdtemp(prefix="pgp_bag_fuzz_"))

Messages = list[tuple[str, int, bytes]]


@cache
def original() -> tuple[Path, Messages]:
    """The bag every example damages a copy of, and its messages."""
    with BagReader(SMOKE) as reader:
        topics = [reader.topics["/joint_states"], reader.topics["/clock"]]
        messages = list(reader.messages([t.name for t in topics]))[:60]
    bag = _ROOT / "original"
    writer = BagWriter(bag, WriterConfig(chunk_size=2048))
    for t in topics:
        writer.add_topic(t.name, t.msgtype, t.offered_qos)
    for m in messages:
        writer.write(m.topic, m.timestamp_ns, m.data)
    writer.close()
    return bag, [(m.topic, m.timestamp_ns, m.data) for m in messages]


@cache
def chunk_regions() -> list[tuple[int, int]]:
    """[start, end) of every chunk record's body in the original .mcap."""
    data = _mcap(original()[0]).read_bytes()
    pos, regions = 8, []
    while True:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x0F:
            return regions
        if opcode == 0x06:
            regions.append((pos + 9, pos + 9 + length))
        pos += 9 + length


def _mcap(bag: Path) -> Path:
    return bag / f"{bag.name}.mcap" if (bag / f"{bag.name}.mcap").exists() else next(
        bag.glob("*.mcap"))


@contextmanager
def damaged_copy() -> Iterator[Path]:
    tmp = Path(tempfile.mkdtemp(dir=_ROOT))
    try:
        yield Path(shutil.copytree(original()[0], tmp / "original"))
    finally:
        shutil.rmtree(tmp)


def read(bag: Path) -> tuple[bool, Messages] | BagError:
    """(recovered, messages), or the BagError it was refused with (any other exception
    fails the test)."""
    try:
        with BagReader(bag) as reader:
            messages = [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()]
            assert reader.message_count == len(messages) or not reader.recovered
            return reader.recovered, messages
    except BagError as err:
        assert str(err).strip(), "an empty error message"
        return err


def assert_refused_or_whole(outcome: tuple[bool, Messages] | BagError,
                            error: type[BagError]) -> None:
    if isinstance(outcome, BagError):
        assert isinstance(outcome, error), f"{type(outcome).__name__}: {outcome}"
        return
    recovered, messages = outcome
    assert not recovered
    assert messages == original()[1], "changed messages returned without an error"


@FUZZ
@given(data=st.data())
def test_flipped_bytes_in_chunks(data: st.DataObject) -> None:
    start, end = data.draw(st.sampled_from(chunk_regions()))
    flips = data.draw(st.lists(st.tuples(st.integers(start, end - 1), st.integers(1, 255)),
                               min_size=1, max_size=3))
    with damaged_copy() as bag:
        path = _mcap(bag)
        raw = bytearray(path.read_bytes())
        for position, mask in flips:
            raw[position] ^= mask
        path.write_bytes(bytes(raw))
        outcome = read(bag)
        assert_refused_or_whole(outcome, BagStorageError)
        if isinstance(outcome, BagError):
            assert "chunk at byte" in str(outcome) or "CRC" in str(outcome), str(outcome)


@FUZZ
@given(data=st.data())
def test_flipped_bytes_anywhere_in_the_mcap(data: st.DataObject) -> None:
    size = _mcap(original()[0]).stat().st_size
    position = data.draw(st.integers(0, size - 1))
    mask = data.draw(st.integers(1, 255))
    with damaged_copy() as bag:
        path = _mcap(bag)
        raw = bytearray(path.read_bytes())
        raw[position] ^= mask
        path.write_bytes(bytes(raw))
        assert_refused_or_whole(read(bag), BagStorageError)


@FUZZ
@given(fraction=st.floats(0.0, 1.0), keep_metadata=st.booleans())
def test_truncated_mcap(fraction: float, keep_metadata: bool) -> None:
    with damaged_copy() as bag:
        path = _mcap(bag)
        raw = path.read_bytes()
        path.write_bytes(raw[: round(len(raw) * fraction)])
        if not keep_metadata:
            (bag / "metadata.yaml").unlink()
        outcome = read(bag)
        if keep_metadata or isinstance(outcome, BagError):
            assert_refused_or_whole(outcome, BagStorageError)
            return
        recovered, messages = outcome
        assert recovered
        assert messages == original()[1][: len(messages)], "recovered messages differ"


_METADATA_DAMAGE = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10**6), st.integers(1, 255)),
    st.tuples(st.just("cut"), st.integers(0, 10**6), st.just(0)),
    st.tuples(st.just("garble"), st.integers(0, 10**6), st.binary(min_size=1, max_size=12)),
)


@FUZZ
@given(damage=_METADATA_DAMAGE)
def test_damaged_metadata(damage: tuple) -> None:
    kind, position, value = damage
    with damaged_copy() as bag:
        path = bag / "metadata.yaml"
        raw = bytearray(path.read_bytes())
        position %= len(raw)
        if kind == "flip":
            raw[position] ^= value
        elif kind == "cut":
            raw = raw[:position]
        else:
            raw[position:position + len(value)] = value
        path.write_bytes(bytes(raw))
        assert_refused_or_whole(read(bag), BagMetadataError)


def test_deleted_metadata_recovers_everything_from_the_summary() -> None:
    with damaged_copy() as bag:
        (bag / "metadata.yaml").unlink()
        assert read(bag) == (True, original()[1])
