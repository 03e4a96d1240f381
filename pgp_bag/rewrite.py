"""Rewrite a bag with pgp_bag's writer: same topics, types, QoS, receive times and
message bytes, in a new .mcap that carries chunk and data CRCs (and zstd chunks).

``python -m pgp_bag.rewrite SOURCE TARGET`` writes TARGET (which must not exist);
``--in-place`` replaces SOURCE's metadata.yaml and .mcap and keeps its other files
(e.g. demo_frames/decision.json). Either way the result is read back and compared
message by message with the source before anything is replaced.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from pgp_bag.errors import BagError
from pgp_bag.metadata import METADATA
from pgp_bag.reader import BagReader, open_verified
from pgp_bag.writer import BagWriter, WriterConfig


def _content(reader: BagReader) -> list[tuple[str, str, int, bytes]]:
    return [(m.topic, m.msgtype, m.timestamp_ns, m.data) for m in reader.messages()]


def rewrite(source: Path, target: Path, config: WriterConfig | None = None) -> int:
    """Write ``target`` from ``source``; the number of messages. Raises BagError if the
    copy does not read back identical."""
    with open_verified(source) as reader:
        topics = list(reader.topics.values())
        messages = _content(reader)
    writer = BagWriter(target, config)
    for topic in topics:
        writer.add_topic(topic.name, topic.msgtype, topic.offered_qos)
    for topic, _, stamp, data in messages:
        writer.write(topic, stamp, data)
    writer.close()
    with open_verified(target) as copy:
        same_topics = [(t.name, t.msgtype, t.count, t.offered_qos) for t in topics] == [
            (t.name, t.msgtype, t.count, t.offered_qos) for t in copy.topics.values()]
        if not same_topics or _content(copy) != messages:
            raise BagError(f"{target}: the rewritten bag differs from {source}")
    return len(messages)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path, nargs="?")
    parser.add_argument("--in-place", action="store_true",
                        help="replace SOURCE's metadata.yaml and .mcap")
    args = parser.parse_args(argv)
    if args.in_place == (args.target is not None):
        parser.error("give TARGET or --in-place, not both")
    try:
        if not args.in_place:
            count = rewrite(args.source, args.target)
            print(f"{args.target}: {count} messages", file=sys.stderr)
            return 0
        with tempfile.TemporaryDirectory(dir=args.source.parent) as tmp:
            fresh = Path(tmp) / args.source.name
            count = rewrite(args.source, fresh)
            for old in [args.source / METADATA, *args.source.glob("*.mcap")]:
                old.unlink()
            for new in fresh.iterdir():
                shutil.move(str(new), args.source / new.name)
        size = sum(f.stat().st_size for f in args.source.iterdir())
        print(f"{args.source}: {count} messages rewritten, {size} bytes", file=sys.stderr)
    except BagError as err:
        print(f"rewrite: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
