#!/usr/bin/env python3
"""CPU share of each node of a graph at rest (no goal sent): the cost of the plumbing
alone (clock, joint states, camera images, executors' wake-ups), which on a 2-core
machine is taken from the planner's search.

Starts the graph with scripts/launch_graph.py (recording its bag, as `make run` does;
--no-record for the graph alone), waits --settle seconds, then reads each node process's
CPU time (/proc/<pid>/stat) over --window seconds and prints its share of one core.
Extra arguments go to the launcher, e.g.

python scripts/benchmark_idle_graph.py [--graph config/graph.yaml] [--no-record]
    [--param sim_bridge.clock_rate_hz=100.0 --param pgp_planner.use_sim_time=true]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
RECORDER_MODULE = "pgp_bag.recorder"


def node_processes() -> dict[str, int]:
    """module name (e.g. pgp_planner.node) -> pid, for every running `python -m *.node`
    and the bag recorder."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().decode().split("\0")
        except OSError:
            continue
        if "-m" in argv:
            module = argv[argv.index("-m") + 1] if argv.index("-m") + 1 < len(argv) else ""
            if module.endswith(".node") or module == RECORDER_MODULE:
                found[module] = int(entry)
    return found


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--graph", type=Path, default=REPO / "config" / "graph.yaml")
    parser.add_argument("--settle", type=float, default=25.0,
                        help="seconds after the start before measuring (models load)")
    parser.add_argument("--window", type=float, default=20.0, help="seconds measured")
    parser.add_argument("--no-record", action="store_true",
                        help="without the bag recorder (make run records)")
    args, launcher_args = parser.parse_known_args()
    duration = args.settle + args.window + 5.0
    launcher = subprocess.Popen(
        [sys.executable, str(REPO / "scripts" / "launch_graph.py"), str(args.graph),
         *(["--no-record"] if args.no_record else []), "--duration", str(duration),
         *launcher_args],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(args.settle)
        pids = node_processes()
        before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        start = time.monotonic()
        time.sleep(args.window)
        after = {name: cpu_seconds(pid) for name, pid in pids.items()}
        elapsed = time.monotonic() - start
    finally:
        launcher.wait(timeout=duration + 60)
    total = 0.0
    recording = "without recording" if args.no_record else "recording"
    print(f"{args.graph.name} at rest, {recording}, {elapsed:.0f} s, share of one core:")
    for name in sorted(pids):
        share = 100 * (after[name] - before[name]) / elapsed
        total += share
        print(f"  {name:24s} {share:5.1f} %")
    print(f"  {'all nodes':24s} {total:5.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
