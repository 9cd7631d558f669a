"""Long random episodes and memory at the largest accepted configs (``-m slow``)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import expect_error

import swarm_env

MEMORY_LIMIT_MB = 500


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["acceleration", "thrust_torque"])
@pytest.mark.parametrize("initial", ["scatter", "formed"])
def test_3000_random_steps_stay_finite(mode, initial):
    env = swarm_env.parallel_env(action_mode=mode, initial=initial, max_cycles=3000,
                                 strikes={"rate": 0.05, "start_time": 10.0})
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    steps = 0
    while env.agents:
        obs, rew, *_ = env.step({a: rng.uniform(-1, 1, env.action_space(a).shape)
                                 for a in env.agents})
        steps += 1
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())
    g = env.geometry
    assert np.isfinite(g.pos).all() and np.abs(g.pos).max() < 1e4
    json.dumps(env.episode_metrics(), allow_nan=False)
    assert steps > 0


@pytest.mark.slow
@pytest.mark.parametrize("kwargs", ["rows=64, cols=64", "rows=16, cols=16, backend='numpy'",
                                    "strikes={'rate': 100.0}",
                                    "max_cycles=10**7, strikes={'rate': 100.0}"])
def test_a_reset_at_the_largest_configs_stays_under_the_memory_limit(kwargs, tmp_path):
    code = ("import resource, swarm_env\n"
            "base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            f"env = swarm_env.parallel_env({kwargs})\n"
            "env.reset(seed=0)\n"
            "env.step({})\n"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1024)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert float(proc.stdout.split()[-1]) < MEMORY_LIMIT_MB


def test_a_strike_rate_above_its_bound_is_refused():
    expect_error(lambda: swarm_env.parallel_env(strikes={"rate": 1e9}), "StrikeConfig.rate")
