"""A node process as the launcher starts it: its niceness, with a real child process."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import psutil

from pgp_launch.config import NodeSpec
from pgp_launch.process import NodeProcess


def test_a_node_runs_at_its_configured_niceness(tmp_path: Path) -> None:
    command = [sys.executable, "-c", "import time; time.sleep(30)"]
    procs = {n: NodeProcess(NodeSpec(f"n{n}", "m", nice=n), command, dict(os.environ),
                            tmp_path / f"n{n}.log", tmp_path) for n in (0, 7)}
    try:
        for proc in procs.values():
            proc.start()
        base = os.nice(0)
        assert {n: psutil.Process(p.pid).nice() for n, p in procs.items()} == \
            {0: base, 7: min(19, base + 7)}
    finally:
        for proc in procs.values():
            proc.signal_group(9)
            proc.wait(5.0)
