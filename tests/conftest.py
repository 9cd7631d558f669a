"""Shared fixtures and helpers for the test suite."""

import os

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

from swarm_env.config import make_config  # noqa: E402
from swarm_env.sim.engine import SwarmEngine  # noqa: E402


def make_engine(num_swarms=1, seed=0, **kwargs):
    """A reset engine built from parallel_env-style keyword arguments."""
    engine = SwarmEngine(make_config(**kwargs), num_swarms)
    engine.reset(seeds=seed)
    return engine


def zero_actions(engine):
    """Hover actions for every UAV of every swarm."""
    return np.zeros((engine.num_swarms, engine.num_uavs, engine.act_dim))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
