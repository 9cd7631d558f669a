"""The return a policy earns in a learning task, measured through the one episode loop.

A learning task rewards its agents, and its return ranks policies; it should rank them the
way the metric does (fewer hole-seconds, higher return), or a return-maximising learner is
told to do something else. :func:`role_return` plays any policy (CCC, the scripted repair,
no repair, a learned actor) on a rung of the repair ladder
(:data:`swarm_env.training.distribution.REPAIR_TASKS`) and sums what its repair roles would
have been paid: per step, the rewards (the rung's reward weights) of the UAVs holding roles
(:class:`~swarm_env.envs.roles.RepairRoles`, the same table the TorchRL env keeps), until
the episode ends. ``tests/test_learning_tasks.py`` checks the ranking on every rung.
"""

from __future__ import annotations

import numpy as np

from swarm_env.envs.roles import RepairRoles, candidates_of
from swarm_env.evaluation.runner import EpisodeResult, run_episode
from swarm_env.scenarios import get_scenario


class RoleReturn:
    """An ``on_step`` hook of :func:`~swarm_env.evaluation.runner.run_episode`: the summed
    rewards of the UAVs holding repair roles, ``total``, with ``team_size`` roles."""

    def __init__(self, team_size: int):
        self.team_size = team_size
        self.roles: RepairRoles | None = None
        self.total = 0.0

    def __call__(self, env, rewards: dict) -> None:
        """After the reset: start the roles; after a step: pay the roles held during it."""
        geo = env.unwrapped.geometry.batched()
        if self.roles is None:
            agents = env.unwrapped.possible_agents
            config = env.unwrapped.config
            self.roles = RepairRoles(1, len(agents), self.team_size,
                                     config.formation_velocity,
                                     candidates_of(config, charged=True))
            self.roles.reset(np.arange(1), geo)
            self._names = list(agents)
            return
        for uav in self.roles.member[0]:
            if uav >= 0:
                self.total += float(rewards.get(self._names[uav], 0.0))
        self.roles.update(geo)


def role_return(policy, scenario: str, seed: int, team_size: int, reward_weights: dict,
                **overrides) -> tuple[float, EpisodeResult]:
    """The repair roles' return (summed over roles) and the episode of ``policy`` on
    ``scenario`` (a training scenario of a rung, say) with ``seed`` and the rung's
    ``reward_weights`` (module docstring)."""
    kwargs = get_scenario(scenario).env_kwargs(seed, reward_weights=reward_weights,
                                               **overrides)
    hook = RoleReturn(team_size)
    result = run_episode(policy, kwargs, seed, scenario=scenario, on_step=hook)
    return hook.total, result


__all__ = ["RoleReturn", "role_return"]
