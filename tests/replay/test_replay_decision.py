"""Replay test: the committed demo-frames bag, played into real perception, belief and
planner processes with the recorded seeds and budget, reproduces the recorded decision.

The bag and bags/demo_frames/decision.json are made by scripts/record_replay_bag.py
(bags/README.md); after retraining a model, re-run it and commit both.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pgp_bag.reader import open_verified
from pgp_launch.replay_decision import DECISION_FILE, Decision

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
BAG = REPO / "bags" / "demo_frames"
TOLERANCE = 1e-6  # the same inputs and seeds give the same floats; this only absorbs printing


@pytest.fixture(scope="module")
def recorded() -> Decision:
    return Decision.load(BAG / DECISION_FILE)


def test_the_bag_is_short_and_whole() -> None:
    with open_verified(BAG) as reader:
        counts = {t.name: t.count for t in reader.topics.values()}
    assert counts["/camera/camera_info"] >= 1 and counts["/clock"] > 0
    assert 1 <= counts["/camera/color/image_raw"] == counts["/camera/depth/image_raw"] <= 3
    assert sum(f.stat().st_size for f in BAG.iterdir()) < 2_000_000


def test_replay_reproduces_the_recorded_decision(recorded: Decision, tmp_path: Path) -> None:
    out = tmp_path / "decision.json"
    run = subprocess.run([sys.executable, "-m", "pgp_launch.replay_decision", str(BAG),
                          "--like", str(BAG / DECISION_FILE), "--out", str(out),
                          "--log-root", str(tmp_path / "logs")],
                         cwd=REPO, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-3000:]
    replayed = Decision.load(out)
    print(f"recorded {recorded.kind} {recorded.object_index} value {recorded.value:.4f}; "
          f"replayed {replayed.kind} {replayed.object_index} value {replayed.value:.4f}")
    # The belief came from the same frame, so any difference below is nondeterminism.
    assert replayed.belief_stamp_ns == recorded.belief_stamp_ns
    assert replayed.particles == recorded.particles
    assert replayed.settings == recorded.settings
    assert (replayed.kind, replayed.object_index) == (recorded.kind, recorded.object_index)
    for name, values in recorded.numbers().items():
        assert replayed.numbers()[name] == pytest.approx(values, abs=TOLERANCE), name
