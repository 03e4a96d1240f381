"""``scripts/launch_graph.py``: run a graph until Ctrl-C, SIGTERM or ``--duration``."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

import yaml

from pgp_launch.config import GraphConfig, GraphConfigError, load_graph_config
from pgp_launch.graph import Graph, NodesNotReadyError


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _apply_param(config: GraphConfig, item: str) -> GraphConfig:
    target, sep, text = item.partition("=")
    node, dot, key = target.partition(".")
    if not (sep and dot and node and key):
        raise GraphConfigError(f"--param {item!r}: expected NODE.KEY=VALUE")
    return config.with_parameter(node, key, yaml.safe_load(text))


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, run the graph, return the exit status."""
    parser = argparse.ArgumentParser(description="Start the pgp-fetch node graph.")
    parser.add_argument("config", type=Path, help="graph YAML, e.g. config/graph.yaml")
    record = parser.add_mutually_exclusive_group()
    record.add_argument("--record", action="store_true", default=None,
                        help="record a bag (overrides record.enable)")
    record.add_argument("--no-record", dest="record", action="store_false")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: run until Ctrl-C)")
    parser.add_argument("--log-root", type=Path, default=None, help="default: the config's")
    parser.add_argument("--bag", type=Path, default=None,
                        help="record into exactly this new bag folder (implies --record)")
    parser.add_argument("--param", action="append", default=[], metavar="NODE.KEY=VALUE",
                        help="override a node parameter (VALUE is read as YAML); repeatable")
    args = parser.parse_args(argv)
    try:
        config = load_graph_config(args.config)
        for item in args.param:
            config = _apply_param(config, item)
    except GraphConfigError as err:
        print(f"launch_graph: {err}", file=sys.stderr)
        return 2
    if args.record is not None or args.bag is not None:
        config = config.with_record(args.record is not False)
    # Explicit for SIGINT too: a shell starting us in the background sets it to SIG_IGN.
    signal.signal(signal.SIGINT, _raise_interrupt)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    graph = Graph(config, log_root=args.log_root, bag_path=args.bag)
    status = 0
    try:
        graph.start()
        graph.wait_ready()
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2 if deadline is None else min(0.2, max(0.0, deadline - time.monotonic())))
    except KeyboardInterrupt:
        print("[launcher] stopping", file=sys.stderr, flush=True)
    except NodesNotReadyError as err:
        print(f"launch_graph: {err}", file=sys.stderr)
        status = 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        graph.stop()
    if graph.bag_path is not None:
        print(f"[launcher] bag: {graph.bag_path}", file=sys.stderr, flush=True)
    return status
