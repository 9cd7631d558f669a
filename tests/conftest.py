"""Shared fixtures and helpers for the test suite."""

import importlib.util
import os
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

from swarm_env.config import make_config  # noqa: E402
from swarm_env.sim.engine import SwarmEngine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCRIPT_FOLDERS = ("agents", "baselines", "bench", "tools")
"""The folders of the command-line scripts (thin CLIs over the package)."""


def script_paths() -> list[str]:
    """Every command-line script, as a path relative to the repository root."""
    return sorted(str(p.relative_to(ROOT)) for folder in SCRIPT_FOLDERS
                  for p in (ROOT / folder).glob("*.py"))


_SCRIPTS: dict[str, object] = {}


def load_script(path: str):
    """The script at ``path`` (relative to the repository root) as a module, loaded once
    from its file (scripts are not packages); environment variables it sets on import are
    undone, so that it cannot change the tests that follow."""
    if path not in _SCRIPTS:
        name = "script_" + path.removesuffix(".py").replace("/", "_")
        spec = importlib.util.spec_from_file_location(name, ROOT / path)
        module = importlib.util.module_from_spec(spec)
        with mock.patch.dict(os.environ):
            spec.loader.exec_module(module)
        _SCRIPTS[path] = module
    return _SCRIPTS[path]


def expect_error(fn, *words: str, errors=(ValueError, TypeError)) -> None:
    """``fn()`` must raise one of ``errors`` whose message names every word."""
    try:
        fn()
    except errors as exc:
        text = str(exc)
        missing = [w for w in words if w not in text]
        assert not missing, f"error {text!r} does not name {missing}"
        return
    raise AssertionError(f"no error (expected one naming {words})")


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
