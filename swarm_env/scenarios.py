"""Named strike scenarios with fixed held-out seeds, shared by every evaluation script.

A scenario turns a seed into ``parallel_env`` keyword arguments with an explicit strike
schedule, so every policy evaluated on ``(scenario, seed)`` meets exactly the same strikes,
initial state and disturbance phases. Victims are drawn from a generator seeded by
``(scenario, seed)``, independent of the env's own generator.

=============  ===================================================================
``paper``      eq. 31 start, the paper's zero-phase disturbance, UAV 26 struck at
               120 s once the formation has settled, 40 s more (the paper's case)
``single``     in formation, one random interior UAV struck at 5 s
``several``    in formation, three random interior UAVs (no two adjacent) at 5 s
``cluster``    in formation, a random interior UAV and its three nearest alive UAVs
``leading``    in formation, the two leading-edge UAVs nearest the leading corner
``overload``   in formation, eight random UAVs at once (beyond local repair)
``repeated``   in formation, one random interior UAV at 5 s, 25 s and 45 s
=============  ===================================================================
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_env.sim.coverage import heading_of, trailing_order
from swarm_env.sim.topology import slot_offsets

EVAL_SEEDS = tuple(range(10_000, 10_020))  # held out: never used for training or selection
VALIDATION_SEEDS = tuple(range(20_000, 20_020))  # model selection during training
ROWS = COLS = 6


@dataclass(frozen=True)
class Scenario:
    """A named strike scenario: env kwargs per seed and the episode length."""

    name: str
    description: str
    duration: float  # s

    def env_kwargs(self, seed: int, **overrides: Any) -> dict[str, Any]:
        """``parallel_env`` keyword arguments for ``seed`` (``overrides`` win)."""
        rng = np.random.default_rng([zlib.crc32(self.name.encode()), int(seed)])
        kwargs = dict(_BUILDERS[self.name](rng))
        control_dt = overrides.get("control_dt", 0.1)
        kwargs["max_cycles"] = int(round(self.duration / control_dt))
        kwargs.update(overrides)
        return kwargs


def _interior(rng: np.random.Generator, count: int, spaced: bool) -> list[int]:
    """``count`` distinct interior UAV numbers; with ``spaced`` no two are grid neighbours."""
    interior = [k for k in range(ROWS * COLS)
                if 0 < k % COLS < COLS - 1 and 0 < k // COLS < ROWS - 1]
    while True:
        picked = sorted(rng.choice(interior, size=count, replace=False).tolist())
        if not spaced or all(abs(a % COLS - b % COLS) + abs(a // COLS - b // COLS) > 1
                             for i, a in enumerate(picked) for b in picked[i + 1:]):
            return [k + 1 for k in picked]


def _paper(rng):
    return {"initial": "paper", "disturbance_phase": "zero", "strikes": [(120.0, ["uav_26"])]}


def _single(rng):
    return {"strikes": [(5.0, _interior(rng, 1, False))]}


def _several(rng):
    return {"strikes": [(5.0, _interior(rng, 3, True))]}


def _cluster(rng):
    centre = _interior(rng, 1, False)[0] - 1
    offsets = slot_offsets(ROWS, COLS, 1.0)
    dist = np.linalg.norm(offsets - offsets[centre], axis=1)
    nearest = np.argsort(dist + rng.uniform(0, 1e-3, dist.size), kind="stable")[:4]
    return {"strikes": [(5.0, sorted(int(k) + 1 for k in nearest))]}


def _leading(rng):
    order = trailing_order(slot_offsets(ROWS, COLS, 1.0), heading_of((4.0, 4.0)))
    lead = order[::-1][:3]  # the leading corner and its two neighbours
    picked = rng.choice(lead[1:], size=1).tolist() + [lead[0]]
    return {"strikes": [(5.0, sorted(int(k) + 1 for k in picked))]}


def _overload(rng):
    picked = rng.choice(ROWS * COLS, size=8, replace=False)
    return {"strikes": [(5.0, sorted(int(k) + 1 for k in picked))]}


def _repeated(rng):
    victims = _interior(rng, 3, False)
    return {"strikes": [(t, [k]) for t, k in zip((5.0, 25.0, 45.0), victims)]}


_BUILDERS = {"paper": _paper, "single": _single, "several": _several, "cluster": _cluster,
             "leading": _leading, "overload": _overload, "repeated": _repeated}

SCENARIOS: dict[str, Scenario] = {
    "paper": Scenario("paper", "eq. 31 start, UAV 26 struck at 120 s (the paper's case)",
                      160.0),
    "single": Scenario("single", "one random interior UAV struck at 5 s", 35.0),
    "several": Scenario("several", "three non-adjacent interior UAVs struck at 5 s", 40.0),
    "cluster": Scenario("cluster", "an interior UAV and its 3 nearest neighbours at 5 s",
                        45.0),
    "leading": Scenario("leading", "two leading-edge UAVs struck at 5 s", 40.0),
    "overload": Scenario("overload", "eight random UAVs struck at 5 s", 60.0),
    "repeated": Scenario("repeated", "one interior UAV at 5 s, 25 s and 45 s", 70.0),
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; ValueError listing the valid names otherwise."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose from "
                         f"{', '.join(SCENARIOS)}") from None


def scenario_kwargs(name: str, seed: int, **overrides: Any) -> dict[str, Any]:
    """``parallel_env`` keyword arguments of scenario ``name`` for ``seed``."""
    return get_scenario(name).env_kwargs(seed, **overrides)
