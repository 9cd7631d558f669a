"""The training distribution: the strike curricula every trainer draws its episodes from.

A curriculum is a tuple of :class:`PhaseConfig` (a share of the run and its strike
process); :data:`DEFAULT_CURRICULUM` is SB3's default (:class:`~swarm_env.training.sb3.
config.TrainConfig`), :data:`SUITE_CURRICULUM` cycles through the suite's strike patterns.
Episodes last :data:`TRAINING_MAX_CYCLES` steps with :data:`TRAINING_REWARD_WEIGHTS`;
:func:`training_env_kwargs` turns a phase into ``parallel_env`` arguments. This is the one
definition: the BenchMARL task ``swarm/train`` (its yaml, written by ``tools/gen_docs.py``
from :func:`train_task_env`) is the default curriculum's final phase. Imports no learning
library.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from swarm_env.config import RANGES, TARGETING_MODES
from swarm_env.validation import PlainFields, check_choice, check_int, check_real

TRAINING_MAX_CYCLES = 300
"""Steps of a training episode (30 s)."""
TRAINING_REWARD_WEIGHTS = {"coverage": 0.0}
"""Reward weights of training (the env's defaults for the rest). Every term <= 0, so that
a repair UAV that arrives (and turns passive, reward 0) is better off arriving sooner: the
shared +coverage term would reward staying surplus."""


@dataclass(frozen=True)
class PhaseConfig(PlainFields):
    """One curriculum phase: its share of the timesteps and its strike process."""

    fraction: float
    uavs_per_strike: int = 1
    max_strikes: int = 1
    strike_rate: float = 0.5  # strikes/s after start_time
    start_time: float = 2.0  # s
    targeting: str = "interior"

    def strikes(self) -> dict:
        """The ``strikes`` argument of the env for this phase."""
        return {"rate": self.strike_rate, "uavs_per_strike": self.uavs_per_strike,
                "max_strikes": self.max_strikes, "start_time": self.start_time,
                "targeting": self.targeting}

    def validate(self) -> PhaseConfig:
        """Check the fields (the strike rules of StrikeConfig); return self."""
        owner = "PhaseConfig"
        check_real(owner, "fraction", self.fraction, low=0.0, high=1.0, low_open=True)
        check_int(owner, "uavs_per_strike", self.uavs_per_strike, low=1)
        check_int(owner, "max_strikes", self.max_strikes, low=0, optional=True)
        check_real(owner, "strike_rate", self.strike_rate, **RANGES["StrikeConfig.rate"].bounds)
        check_real(owner, "start_time", self.start_time,
                   **RANGES["StrikeConfig.start_time"].bounds)
        check_choice(owner, "targeting", self.targeting, TARGETING_MODES)
        return self


DEFAULT_CURRICULUM = (PhaseConfig(0.4, uavs_per_strike=2, max_strikes=1),
                      PhaseConfig(0.6, uavs_per_strike=4, max_strikes=1))

SUITE_CURRICULUM = (PhaseConfig(0.2, uavs_per_strike=2, max_strikes=1),
                    PhaseConfig(0.2, uavs_per_strike=4, max_strikes=1, targeting="cluster"),
                    PhaseConfig(0.2, uavs_per_strike=2, max_strikes=1, targeting="leading"),
                    PhaseConfig(0.2, uavs_per_strike=8, max_strikes=1, targeting="random"),
                    PhaseConfig(0.2, uavs_per_strike=3, max_strikes=1))
"""The suite's strike patterns in turn: several, cluster, leading, overload, several."""
CURRICULA = {"default": DEFAULT_CURRICULUM, "suite": SUITE_CURRICULUM}


def training_env_kwargs(phase: PhaseConfig, max_cycles: int = TRAINING_MAX_CYCLES,
                        reward_weights: Mapping = TRAINING_REWARD_WEIGHTS) -> dict:
    """``parallel_env``/``SwarmVecEnv`` keyword arguments of a curriculum ``phase``
    (empty ``reward_weights``: the env's own)."""
    kwargs = {"max_cycles": max_cycles, "strikes": phase.strikes()}
    if reward_weights:
        kwargs["reward_weights"] = dict(reward_weights)
    return kwargs


def train_task_env() -> dict:
    """The env arguments of the BenchMARL task ``swarm/train``: the final phase of
    :data:`DEFAULT_CURRICULUM` with the training episode length and reward weights."""
    return training_env_kwargs(DEFAULT_CURRICULUM[-1])


REPAIR_REWARD_WEIGHTS = {"coverage": 0.0, "holes": 0.0, "formation": 0.0, "collision": 1.0,
                         "connectivity": 0.0, "effort": 0.0, "repair": 1.0, "unfilled": 0.05,
                         "rematch": 1.0}
"""Reward weights of the repair ladder: each repair role pays its own share of the
hole-seconds (``unfilled``: 0.05 per step, 0.5 per second its slot is not filled), is paid
its potential-based progress to the hole the env matched it to (``repair``) and the
potential left when its match changes or its repair ends (``rematch``: with both, the
shaping sums to the potential at the start, whatever the flight), and pays for near
misses (``collision``). Everything shared (holes, coverage, connectivity) is off: a
shared term pays a role for the others' repairs and, for connectivity, charges it for the
split a repair flight makes (docs/learning.md)."""


@dataclass(frozen=True)
class RepairTask:
    """One rung of the repair ladder: a training scenario and the roles per swarm."""

    scenario: str  # a name of swarm_env.scenarios.TRAINING_SCENARIOS
    team_size: int  # repair roles per swarm: the most surplus UAVs that fly at once
    neighbour_sets: bool = False  # local information: the heard messages as a set

    def env(self) -> dict:
        """The task's ``SwarmTorchRLEnv`` keyword arguments (besides the scenario)."""
        env = {"learners": "repair", "team_size": self.team_size,
               "action_layer": "residual", "layer_settings": {"residual_scale": 0.0},
               "stop_when_restored": True, "reward_weights": dict(REPAIR_REWARD_WEIGHTS)}
        if self.neighbour_sets:
            env["neighbour_sets"] = True
        return env


REPAIR_TASKS = {"repair_one": RepairTask("repair-one", 1),
                "repair_three": RepairTask("repair-three", 3),
                "repair_cluster": RepairTask("repair-cluster", 4),
                "repair_suite": RepairTask("repair-suite", 8),
                "repair_local": RepairTask("repair-local", 3, neighbour_sets=True)}
"""The repair ladder, easiest first: BenchMARL task name -> rung (module docstring).
``repair_local`` is the degraded-link rung under local information: its roles are the
UAVs that believe themselves surplus, and each role observes its own entries and the set
of messages its heard neighbours sent (``SwarmTorchRLEnv(neighbour_sets=True)``), the
input of a graph network over the sim's links (docs/decentralised.md)."""


def repair_task_env(name: str) -> dict:
    """The task config (scenario, seeds, env) of the repair rung ``name``."""
    task = REPAIR_TASKS[name]
    return {"scenario": task.scenario, "seeds": None, "env": task.env()}


__all__ = ["CURRICULA", "REPAIR_REWARD_WEIGHTS", "REPAIR_TASKS", "RepairTask",
           "repair_task_env", "DEFAULT_CURRICULUM", "SUITE_CURRICULUM", "TRAINING_MAX_CYCLES",
           "TRAINING_REWARD_WEIGHTS", "PhaseConfig", "train_task_env", "training_env_kwargs"]
