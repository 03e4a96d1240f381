"""Benchmark unguided POMCPOW on the light-dark room: simulations per second and the time
of one planning call, plus the scalar-maths comparison behind the float-tuple states.

    .venv/bin/python scripts/benchmark_planner.py [--simulations 100 1000] [--calls 20]
"""

from __future__ import annotations

import argparse
import math
import time
import timeit

import numpy as np

from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.pomcpow import POMCPOW, FastRng, POMCPOWOptions


def planning_calls(simulations: int, calls: int) -> tuple[float, float, float]:
    """(simulations per second, mean and max seconds per call) over first-step searches
    from `calls` random problems."""
    times = []
    for seed in range(calls):
        setup = sample_light_dark(np.random.default_rng(seed))
        planner = POMCPOW(setup.domain, POMCPOWOptions(num_simulations=simulations,
                                                       seed=seed))
        result = planner.search(setup.belief)
        times.append(result.elapsed_s)
    return simulations * calls / sum(times), sum(times) / calls, max(times)


def step_costs() -> tuple[float, float]:
    """Microseconds of one light-dark step with float tuples vs small numpy arrays."""
    setup = sample_light_dark(np.random.default_rng(0))
    domain, rng = setup.domain, FastRng(0)
    generator = np.random.default_rng(0)
    state, action = (1.0, 4.0), (-0.5, 0.3)
    s_array, a_array = np.array(state), np.array(action)

    def numpy_step() -> tuple[np.ndarray, np.ndarray]:
        nxt = s_array + a_array
        std = math.sqrt(domain.noise_variance(float(nxt[0])))
        return nxt, nxt + std * generator.standard_normal(2)

    n = 100_000
    floats = timeit.timeit(lambda: domain.step(state, action, rng), number=n) / n * 1e6
    arrays = timeit.timeit(numpy_step, number=n) / n * 1e6
    return floats, arrays


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--simulations", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--calls", type=int, default=20)
    args = parser.parse_args()
    floats, arrays = step_costs()
    print(f"light-dark step: {floats:.2f} us with float tuples, {arrays:.2f} us with numpy "
          "arrays")
    for simulations in args.simulations:
        start = time.perf_counter()
        rate, mean, worst = planning_calls(simulations, args.calls)
        print(f"{simulations:5d} simulations/call: {rate:8.0f} simulations/s, "
              f"{mean * 1e3:7.1f} ms/call (max {worst * 1e3:.1f} ms, {args.calls} calls, "
              f"{time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
