"""Plan requests the search could not answer, kept for replay off-line.

A request that ends in NoFeasibleActionError or NonFiniteValueError depends on a belief
that only existed mid-episode (after the filter's updates), so the log line alone cannot
say why nothing was feasible. The node saves the checked request and the error as a
pickle; scripts/replay_plan_request.py plans it again and tests every particle.
"""

from __future__ import annotations

import os
import pickle
import time
from dataclasses import dataclass
from pathlib import Path

from pgp_planner.plan_request import PlanRequest


@dataclass(frozen=True)
class FailedRequest:
    request: PlanRequest
    error: str
    scenario: str


def failed_request_folder(template: str) -> Path:
    """The folder a template such as "${ROS_LOG_DIR}/failed_plans" names: environment
    variables expanded, an unset ROS_LOG_DIR taken as ROS's default ~/.ros/log."""
    log_dir = os.environ.get("ROS_LOG_DIR") or str(Path.home() / ".ros" / "log")
    return Path(os.path.expandvars(template.replace("${ROS_LOG_DIR}", log_dir)))


def save_failed_request(folder: Path, failed: FailedRequest) -> Path:
    """Write failed under folder (created), named by time and seed; returns the path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"plan_{time.strftime('%Y%m%d-%H%M%S')}_seed{failed.request.seed}.pkl"
    with path.open("wb") as file:
        pickle.dump(failed, file)
    return path


def load_failed_request(path: Path) -> FailedRequest:
    """A file save_failed_request wrote (pickle: open only files of your own runs)."""
    with Path(path).open("rb") as file:
        failed = pickle.load(file)
    if not isinstance(failed, FailedRequest):
        raise ValueError(f"{path}: not a saved Plan request")
    return failed
