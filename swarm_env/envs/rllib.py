"""Ray RLlib face of the env: the PettingZoo env as an RLlib ``MultiAgentEnv``, episode fixes.

Needs the ``rllib`` extra (``pip install -e ".[rllib]"``); the core never imports Ray.

- :class:`SwarmRLlibEnv`: RLlib's ``ParallelPettingZooEnv`` over
  ``swarm_env.parallel_env(**env_config)``, with the episode-end flags fixed (below).
- :class:`TimeLimitCallback` keeps time-outs bootstrapped (RLlib relabels them) and
  :class:`SwarmMetricsCallback` logs the env's episode metrics under ``env_runners/swarm/``.

Training lives in :mod:`swarm_env.training.rllib.trainer`, the trained policy in
:mod:`swarm_env.policies.rllib`; :mod:`swarm_env.rllib` gathers all three.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

try:
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("swarm_env.envs.rllib needs Ray RLlib: pip install -e '.[rllib]' "
                      f"(missing: {exc.name})") from exc

from swarm_env.envs.pettingzoo import parallel_env

POLICY_ID = "shared"
"""The id of the one RLModule (policy) that every agent maps to."""

ENV_CONFIG_FILE = "swarm_env.json"
"""Written into every checkpoint folder: the env keyword arguments it was trained on."""

EPISODE_METRICS = (
    "coverage_mean", "coverage_final", "hole_seconds", "hole_seconds_after_strike",
    "holes_final", "reconfiguration_time_mean", "unrestored_strikes", "uavs_lost",
    "min_distance", "collision_events", "disconnected_seconds", "formation_error_pct_mean",
    "energy",
)
"""Per-episode env metrics logged during training and summarised by evaluation."""


# ------------------------------------------------------------------------- environment
class SwarmRLlibEnv(ParallelPettingZooEnv):
    """RLlib's ``ParallelPettingZooEnv`` over ``swarm_env.parallel_env(**env_config)``.

    Fixes over the stock wrapper (Ray 2.60.1 and 2.61.0): agent lists keep the env's
    order (the stock one goes through a ``set``, so the order differs between processes);
    ``agents`` is the set of agents in the dicts the last ``reset``/``step`` returned (a
    UAV struck on a step is still in it, with its final observation, as RLlib's env
    checker requires, and leaves it at the next step); when the time limit ends the episode,
    ``truncateds["__all__"]`` is True even if a UAV was struck on that last step (the
    stock wrapper then sets neither flag), and each agent's last info gets
    ``"terminated"``, the env's own flag, so that :func:`restore_time_limit_truncation`
    can undo RLlib's relabelling. Struck UAVs report ``terminated=True`` once, then leave
    the dicts.
    """

    def __init__(self, env_config: Mapping[str, Any] | None = None):
        super().__init__(parallel_env(**dict(env_config or {})))
        self.possible_agents = list(self.par_env.possible_agents)
        self.agents = list(self.par_env.agents)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the swarm env; ``seed`` fixes initial state, disturbances and strikes."""
        observations, infos = super().reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        return observations, infos

    def step(self, action_dict: dict):
        """Step the swarm env; ``__all__`` flags say how the episode ended, if it did."""
        obs, rewards, terminateds, truncateds, infos = self.par_env.step(action_dict)
        self.agents = list(obs)  # what RLlib sees in this step's dicts, in the env's order
        over = not self.par_env.agents
        truncated = over and any(truncateds.values())
        if truncated:
            infos = {a: {**info, "terminated": bool(terminateds[a])}
                     for a, info in infos.items()}
        terminateds["__all__"] = over and not truncated
        truncateds["__all__"] = truncated
        return obs, rewards, terminateds, truncateds, infos


def restore_time_limit_truncation(episode) -> list[str]:
    """Mark the survivors of a timed-out ``MultiAgentEpisode`` truncated, not terminated.

    Once every agent is done, RLlib's ``MultiAgentEpisode`` declares the episode
    terminated (Ray 2.60: always; 2.61: when any agent terminated), and the survivors
    inherit ``is_terminated=True``: in every struck episode that hits the time limit PPO
    would not bootstrap their values (a time-out is not a terminal state).
    Uses the ``"terminated"`` entry that :class:`SwarmRLlibEnv` puts into the last infos;
    returns the agents it changed.
    """
    if not episode.is_truncated:
        return []
    changed = []
    for agent_id, agent_episode in episode.agent_episodes.items():
        if not (agent_episode.is_terminated and agent_episode.is_truncated):
            continue
        info = agent_episode.get_infos(-1) if len(agent_episode) else {}
        if info.get("terminated") is False:
            agent_episode.is_terminated = False
            changed.append(agent_id)
    if changed:
        episode.is_terminated = False
    return changed


# --------------------------------------------------------------------------- metrics
def episode_summary(info: Mapping[str, Any]) -> dict[str, float]:
    """The :data:`EPISODE_METRICS` of one agent's last-step info dict (those that exist)."""
    episode = info.get("episode")
    if episode is None:
        raise ValueError("info has no 'episode' entry: pass the info of an episode's last step")
    return {name: float(episode[name]) for name in EPISODE_METRICS
            if episode.get(name) is not None}


class TimeLimitCallback(RLlibCallback):
    """Applies :func:`restore_time_limit_truncation` to every finished episode."""

    def on_episode_end(self, *, episode, **kwargs):
        """Relabel timed-out survivors as truncated before the episode goes to PPO."""
        restore_time_limit_truncation(episode)


class SwarmMetricsCallback(RLlibCallback):
    """Logs the env's episode metrics under ``env_runners/swarm/<name>`` (windowed means)."""

    def on_episode_end(self, *, episode, env_runner=None, metrics_logger=None, **kwargs):
        """Read the last step's ``infos[agent]["episode"]`` and log its metrics."""
        if metrics_logger is None:
            return
        last_infos = episode.get_infos(-1)
        info = next((i for i in last_infos.values() if i and "episode" in i), None)
        if info is None:
            return
        window = 100
        if env_runner is not None:
            config = env_runner.config
            window = max(1, math.ceil(config.metrics_num_episodes_for_smoothing
                                      / max(1, config.num_env_runners)))
        for name, value in episode_summary(info).items():
            if math.isfinite(value):
                metrics_logger.log_value(("swarm", name), value, reduce="mean", window=window)


__all__ = ["ENV_CONFIG_FILE", "EPISODE_METRICS", "POLICY_ID", "SwarmMetricsCallback",
           "SwarmRLlibEnv", "TimeLimitCallback", "episode_summary",
           "restore_time_limit_truncation"]
