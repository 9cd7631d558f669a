"""Every policy by name: the one place that turns a method name into a policy.

``POLICIES`` maps a name to a factory ``factory(config, *, seed, quick, model, algo)``
that builds the policy for an env made with ``config`` (an :class:`~swarm_env.config.EnvConfig`):
``seed`` seeds the planners and the random baseline, ``quick`` gives the PSO its small test
budget (:data:`QUICK_PSO`), ``model`` names a saved model and ``algo`` its SB3 algorithm
(methods ``sb3``, ``benchmarl`` and ``rllib``, one per format of
:mod:`swarm_env.policies.models`). :func:`make_policy` looks a name up; the Fig. 13 comparison
(:mod:`swarm_env.evaluation.comparison`), ``agents/evaluate.py`` and the MARL benchmark's
references all build their policies through it. Adding a policy is one entry here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from swarm_env.config import EnvConfig
from swarm_env.planning.pso import PSOSettings
from swarm_env.planning.rrt import RRTSettings
from swarm_env.policies.ccc import CCCPolicy, NoRepairPolicy, RandomPolicy
from swarm_env.policies.distributed_ccc import DistributedCCCPolicy
from swarm_env.policies.local_scripted import LocalScriptedPolicy
from swarm_env.policies.reconfiguration import (
    CollocationPolicy,
    PSOPolicy,
    RRTPolicy,
    WholeFormationPolicy,
)
from swarm_env.policies.scripted import ScriptedRepairPolicy, ScriptedShiftPolicy

QUICK_PSO = PSOSettings(particles=20, iterations=20)
"""The PSO budget of quick (test) runs: 20 particles x 20 iterations."""

PolicyFactory = Callable[..., object]
"""``factory(config, *, seed, quick, model, algo)`` -> a policy (module docstring)."""


def _pso(config: EnvConfig, *, seed: int, quick: bool, **_) -> PSOPolicy:
    base = QUICK_PSO if quick else PSOSettings()
    return PSOPolicy(config, dataclasses.replace(base, seed=seed))


def _scripted_shift(shifts: bool) -> PolicyFactory:
    def build(config: EnvConfig, **_):
        return ScriptedShiftPolicy(config, shifts=shifts)
    return build


def _saved(kind: str) -> PolicyFactory:
    """The factory of a saved model of format ``kind`` (:mod:`swarm_env.policies.models`)."""
    def build(config: EnvConfig, *, model: str | None, algo: str, **_):
        if model is None:
            raise ValueError(f"method {kind!r} needs a model path")
        from swarm_env.policies.models import load_model
        return load_model(model, algo, kind)
    return build


POLICIES: dict[str, PolicyFactory] = {
    "ccc": lambda config, **_: CCCPolicy(config),  # the centralised oracle
    "distributed-ccc": lambda config, **_: DistributedCCCPolicy(config),
    "local-scripted": lambda config, **_: LocalScriptedPolicy(config),
    "whole-formation": lambda config, **_: WholeFormationPolicy(config),
    "pso": _pso,
    "rrt": lambda config, *, seed, **_: RRTPolicy(config, RRTSettings(seed=seed)),
    "collocation": lambda config, **_: CollocationPolicy(config),
    "no-repair": lambda config, **_: NoRepairPolicy(config),
    "random": lambda config, *, seed, **_: RandomPolicy(config, seed=seed),
    "scripted": lambda config, **_: ScriptedRepairPolicy(config),
    "shift-scripted": _scripted_shift(shifts=True),
    "guidance": _scripted_shift(shifts=False),  # the shift layer's guidance, no shifts
    "sb3": _saved("sb3"),  # an SB3 model file (``model``), loaded with ``algo``
    "benchmarl": _saved("benchmarl"),  # a BenchMARL checkpoint or model folder (``model``)
    "rllib": _saved("rllib"),  # an RLlib checkpoint folder (``model``)
}
"""Policy name -> factory (module docstring), in the order the error messages list them."""
LOCAL_INFORMATION_METHODS = ("distributed-ccc", "local-scripted")
"""Methods that act on each UAV's relayed knowledge: their env must keep the tables
(``observation="local"`` or ``comm={"knowledge": True}``; the communication scenarios do)."""


def policy_names() -> str:
    """The registered names as a reader's list: ``a, b, ... or z``."""
    names = list(POLICIES)
    return f"{', '.join(names[:-1])} or {names[-1]}"


def check_policy_name(method: str) -> str:
    """``method`` if it is registered; ValueError naming the registered methods if not."""
    if method not in POLICIES:
        raise ValueError(f"unknown method {method!r}; choose from {policy_names()}")
    return method


def make_policy(method: str, config: EnvConfig, seed: int = 0, quick: bool = False,
                model: str | None = None, algo: str = "PPO"):
    """The policy called ``method`` for an env built with ``config`` (seeded planners)."""
    factory = POLICIES[check_policy_name(method)]
    return factory(config, seed=seed, quick=quick, model=model, algo=algo)


__all__ = ["LOCAL_INFORMATION_METHODS", "POLICIES", "QUICK_PSO", "PolicyFactory",
           "check_policy_name", "make_policy", "policy_names"]
