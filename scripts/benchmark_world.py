"""Time the world-model operations the planner leans on; prints a table of figures.

Usage: .venv/bin/python scripts/benchmark_world.py [--repeats N]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from pgp_world import CameraConfig, World

DOWN = np.array([1.0, 0.0, 0.0, 0.0])


def _time(action: Callable[[], object], repeats: int) -> float:
    """Median seconds per call."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        action()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="samples per figure")
    args = parser.parse_args()
    n = args.repeats
    start = time.perf_counter()
    world = World()
    construct = time.perf_counter() - start
    rows: list[tuple[str, float, str]] = [("World() construction", construct * 1e3, "ms")]
    for scenario in ("known_classes", "unknown_classes"):
        seeds = iter(range(n))
        reset = _time(lambda s=scenario, i=seeds: world.reset(s, next(i)), n)
        rows.append((f"reset {scenario}", reset * 1e3, "ms (median over seeds)"))
    world.reset("known_classes", 0)
    for width, height in ((64, 64), (320, 240), (640, 480)):
        camera = CameraConfig(width=width, height=height)
        rows.append((f"capture {width}x{height}", _time(lambda c=camera: world.capture(c), n) * 1e3,
                     "ms"))
    state_id = world.save_state()
    rows.append(("save_state + remove_state",
                 _time(lambda: world.remove_state(world.save_state()), n) * 1e3, "ms"))
    rows.append(("restore_state", _time(lambda: world.restore_state(state_id), n) * 1e6, "us"))
    rng = np.random.default_rng(0)
    goals = [np.array([rng.uniform(0.45, 0.7), rng.uniform(-0.15, 0.15), 0.7]) for _ in range(n)]
    targets = iter(goals)
    rows.append(("inverse_kinematics (top grasp)",
                 _time(lambda: world.inverse_kinematics(next(targets), DOWN), n) * 1e6, "us"))
    rows.append(("tool_pose(q)", _time(lambda: world.tool_pose(world.rest_positions), n) * 1e6,
                 "us"))
    steps = 2400
    elapsed = _time(lambda: world.step(steps), 3)
    rows.append(("step rate (3 objects, arm held)", steps / elapsed, "steps/s"))
    rows.append(("  = real-time factor", steps * world.config.time_step / elapsed, "x"))
    world.close()
    width = max(len(name) for name, _, _ in rows)
    print(f"{'operation':<{width}}  {'value':>10}  unit")
    for name, value, unit in rows:
        print(f"{name:<{width}}  {value:>10.2f}  {unit}")


if __name__ == "__main__":
    main()
