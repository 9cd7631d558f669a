"""The one episode loop: any policy, on any env arguments or named scenario, seeded.

:func:`run_episode` plays one episode of ``parallel_env(**env_kwargs)`` seeded with
``seed``: it resets the env and the policy (``policy.reset(seed)``), then feeds each
step's observations of the live agents back to ``policy.act(observations, env)`` (the
protocol of :mod:`swarm_env.policies.base`) until the episode ends. :func:`run_scenario`
does the same for a named scenario of :mod:`swarm_env.scenarios`, and :func:`evaluate`
for a list of seeds. Every evaluation of the project (CCC's, the Fig. 13 comparison,
learned policies, RLlib checkpoints, validation during training, the MARL benchmark)
goes through this loop, so every policy meets the same seeded strikes the same way.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from swarm_env.config import EnvConfig, make_config
from swarm_env.envs.pettingzoo import parallel_env
from swarm_env.scenarios import get_scenario


@dataclass
class Trace:
    """Per-step history of one episode (T steps, N UAVs), world frame, SI units."""

    time: list = field(default_factory=list)
    position: list = field(default_factory=list)  # (N, 3) per step
    velocity: list = field(default_factory=list)
    attitude: list = field(default_factory=list)
    alive: list = field(default_factory=list)
    slot: list = field(default_factory=list)
    origin: list = field(default_factory=list)
    coverage: list = field(default_factory=list)
    holes: list = field(default_factory=list)  # number of holes
    hole_mask: list = field(default_factory=list)  # (S,) bool per step
    target: list = field(default_factory=list)  # (S,) bool per step
    min_distance: list = field(default_factory=list)
    formation_error_pct: list = field(default_factory=list)
    connected: list = field(default_factory=list)

    def record(self, env, rewards=None) -> None:
        """Append the env's current step (from its public geometry view)."""
        g = env.unwrapped.geometry
        self.time.append(float(g.time))
        self.position.append(g.pos.copy())
        self.velocity.append(g.vel.copy())
        self.attitude.append(g.att.copy())
        self.alive.append(g.alive.copy())
        self.slot.append(g.slot_of.copy())
        self.origin.append(g.origin.copy())
        self.coverage.append(float(g.coverage))
        self.holes.append(int(g.holes.sum()))
        self.hole_mask.append(g.holes.copy())
        self.target.append(g.target.copy())
        self.min_distance.append(float(g.min_distance))
        self.formation_error_pct.append(float(g.formation_error_pct))
        self.connected.append(bool(g.connected))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every field stacked into an array with a leading time axis."""
        return {k: np.asarray(v) for k, v in vars(self).items()}


@dataclass
class EpisodeResult:
    """Outcome of one episode: the env's episode metrics, the trace, the policy's plans."""

    scenario: str | None  # the named scenario, or None for plain env arguments
    seed: int
    metrics: dict  # env.episode_metrics() at the end (hole_seconds_after_strike, ...)
    trace: Trace | None  # with record=True
    plans: list = field(default_factory=list)  # planning policies' plans, in order
    events: list = field(default_factory=list)  # planning policies' decisions
    env_kwargs: dict = field(default_factory=dict)
    wall_time: float = 0.0  # s, the whole episode including the policy
    returns: dict = field(default_factory=dict)  # agent -> its summed reward


def run_episode(policy, env_kwargs: Mapping, seed: int, *, scenario: str | None = None,
                record: bool = False, wrap: Callable | None = None,
                on_step: Callable | None = None) -> EpisodeResult:
    """Play one episode of ``parallel_env(**env_kwargs)`` seeded with ``seed`` (module doc).

    ``wrap(env)`` puts a wrapper (an action layer) around the env before the episode;
    ``record`` keeps a :class:`Trace` of every step; ``on_step(env, rewards)`` is called
    after the reset (``rewards`` empty) and after every step with the step's rewards
    ``{agent: reward}`` (a video recorder, a role's return, say). The result's
    ``returns`` are every agent's summed rewards.
    """
    started = time.perf_counter()
    env = parallel_env(**env_kwargs)
    if wrap is not None:
        env = wrap(env)
    observations, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    trace = Trace() if record else None
    hooks = [h for h in (trace.record if trace is not None else None, on_step) if h]
    for hook in hooks:
        hook(env, {})
    returns = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        live = {agent: observations[agent] for agent in env.agents}
        observations, rewards, *_ = env.step(policy.act(live, env))
        for agent, reward in rewards.items():
            returns[agent] += float(reward)
        for hook in hooks:
            hook(env, rewards)
    return EpisodeResult(scenario, seed, env.unwrapped.episode_metrics(), trace,
                         list(getattr(policy, "history", [])),
                         list(getattr(policy, "events", [])), dict(env_kwargs),
                         time.perf_counter() - started, returns)


def run_scenario(policy, scenario: str, seed: int, *, record: bool = False,
                 wrap: Callable | None = None, **overrides) -> EpisodeResult:
    """One episode of the named ``scenario`` with ``seed`` (``overrides``: env arguments)."""
    kwargs = get_scenario(scenario).env_kwargs(seed, **overrides)
    return run_episode(policy, kwargs, seed, scenario=scenario, record=record, wrap=wrap)


def evaluate(make_policy: Callable[[EnvConfig, int], object], scenario: str,
             seeds: Iterable[int], *, record_first: bool = False,
             on_episode: Callable[[EpisodeResult], None] | None = None,
             **overrides) -> list[EpisodeResult]:
    """Episodes of ``scenario`` on ``seeds``, with ``make_policy(config, seed)`` building the
    policy of each (planners are config-bound); ``record_first`` traces the first one."""
    results = []
    for k, seed in enumerate(seeds):
        kwargs = get_scenario(scenario).env_kwargs(int(seed), **overrides)
        policy = make_policy(make_config(**kwargs), int(seed))
        result = run_episode(policy, kwargs, int(seed), scenario=scenario,
                             record=record_first and k == 0)
        results.append(result)
        if on_episode is not None:
            on_episode(result)
    return results


__all__ = ["EpisodeResult", "Trace", "evaluate", "run_episode", "run_scenario"]
