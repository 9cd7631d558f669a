"""Throughput of swarm-env's parallel_env next to its bare physics and MPE2 (same run).

    python bench/bench_env.py            # full run
    python bench/bench_env.py --quick    # a few seconds, for smoke tests

Reports medians over repeats (these shared machines are noisy: compare ratios, measured in
the same process, rather than absolute numbers).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

import swarm_env
from swarm_env import physics


def median_rate(step, steps: int, repeats: int) -> float:
    """Median steps per second of ``step()`` over ``repeats`` timed runs of ``steps`` calls."""
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        rates.append(steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench_parallel_env(steps: int, repeats: int) -> float:
    """env-steps/s of swarm_env.parallel_env() with random actions, resetting when done."""
    env = swarm_env.parallel_env(max_cycles=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def step():
        env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})

    for _ in range(20):
        step()
    return median_rate(step, steps, repeats)


def bench_physics(steps: int, repeats: int) -> float:
    """Control steps/s of the bare physics (all substeps of one env step, 36 UAVs)."""
    env = swarm_env.parallel_env()
    env.reset(seed=0)
    e = env.engine
    n = e.num_uavs
    state = e.state.reshape(n, 12).copy()
    cmd = e.commands(np.zeros((1, n, 3))).reshape(n, 4)
    alive = np.ones(n, bool)
    t = np.zeros(n)
    energy = np.zeros(n)
    pc, ps = e.phase_cos.reshape(n, 6), e.phase_sin.reshape(n, 6)
    cfg = e.config

    def step():
        physics.integrate(state, cmd, alive, t, pc, ps, e.mode, cfg.substeps, cfg.sim_dt,
                          cfg.quad.disturbance_amplitude, cfg.quad.disturbance_frequency,
                          e.params, energy, e.backend)

    step()
    return median_rate(step, steps, repeats)


def bench_mpe2(steps: int, repeats: int) -> float | None:
    """env-steps/s of MPE2 simple_spread with N=36 continuous actions, or None if absent."""
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    env = simple_spread_v3.parallel_env(N=36, continuous_actions=True, max_cycles=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    space = env.action_space(env.agents[0])

    def step():
        env.step({a: rng.uniform(space.low, space.high).astype(np.float32)
                  for a in env.agents})

    step()
    return median_rate(step, steps, repeats)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny run for smoke tests")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per entry")
    args = parser.parse_args(argv)
    steps = 50 if args.quick else 1000
    repeats = 2 if args.quick else args.repeats
    n = 36
    par = bench_parallel_env(steps, repeats)
    phys = bench_physics(steps, repeats)
    mpe = bench_mpe2(max(steps // 20, 10), repeats)
    print(f"swarm-env {swarm_env.__version__}, numpy {np.__version__}, physics backend "
          f"{physics.resolve_backend('auto')}, Python {platform.python_version()}, "
          f"{platform.machine()}")
    print(f"{'entry':<38}{'env-steps/s':>14}{'agent-steps/s':>16}")
    print(f"{'swarm_env.parallel_env (N=36)':<38}{par:>14,.0f}{par * n:>16,.0f}")
    print(f"{'bare physics, 10 substeps (N=36)':<38}{phys:>14,.0f}{phys * n:>16,.0f}")
    if mpe is not None:
        print(f"{'MPE2 simple_spread (N=36, continuous)':<38}{mpe:>14,.0f}{mpe * n:>16,.0f}")
        print(f"parallel_env / MPE2 = {par / mpe:.1f}x (goal >= 20x)")
    else:
        print("MPE2 not installed (pip install 'swarm-env[bench]') - skipped")
    print(f"env.step() cost / physics cost = {phys / par:.2f}x (goal <= 1.5x)")
    return {"parallel_env": par, "physics": phys, "mpe2": mpe}


if __name__ == "__main__":
    main()
