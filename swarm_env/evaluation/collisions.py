"""Who collides: each collision event of an episode, with what its two UAVs were doing.

The env counts a collision event (the episode metric ``collision_events``) at each onset of
a pair of alive UAVs closer than ``safe_distance`` (1 m by default): a step where the pair
is close and was not at the step before. :class:`CollisionLog` is an ``on_step`` hook of
:func:`swarm_env.evaluation.runner.run_episode` that records the same onsets, each with the
time, the pair's distance, altitudes and speeds, and the *activity* of each UAV at that
step (:data:`ACTIVITIES`), so that a policy's collisions can be told apart: a repair flight
grazing the formation, two repairs meeting at a hole, the formation itself; and whether
each UAV had the other in its observation (:func:`observes`).
:func:`collision_events` runs a policy's episodes and returns the log
(``agents/collisions.py`` prints it).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import numpy as np

from swarm_env.config import EnvConfig, make_config
from swarm_env.evaluation.runner import run_episode
from swarm_env.scenarios import get_scenario

ACTIVITIES = {
    "repairing": "surplus and matched to a hole by the env (its repair flight)",
    "surplus": "its slot left the target shape, matched to no hole",
    "off-slot": "its slot is in the target shape and is a hole: it is away from it",
    "formation": "in its own target slot, flying the formation",
}
"""What a UAV was doing at a collision event, as :func:`activities` names it."""


def activities(g) -> np.ndarray:
    """The activity (a key of :data:`ACTIVITIES`) of each UAV (N,) of one swarm's
    geometry view ``g`` (``env.unwrapped.geometry``); ``dead`` where not alive."""
    in_target = g.target[g.slot_of]
    own_hole = g.holes[g.slot_of]
    return np.select([~g.alive, g.assigned >= 0, ~in_target, own_hole],
                     ["dead", "repairing", "surplus", "off-slot"], "formation")


def observes(g, neighbours: np.ndarray, i: int, j: int) -> bool:
    """Whether UAV ``j`` is in UAV ``i``'s observation: it owns one of the grid-neighbour
    slots (``neighbours`` (S, 4), -1 for none) of ``i``'s own slot, the four neighbour blocks
    of the global observation (the local one holds the messages of those slots' owners,
    when heard). A surplus UAV's slot is its old one, so on a repair flight it sees its
    old neighbours, not the UAVs it passes."""
    slots = neighbours[g.slot_of[i]]
    return bool(np.any(g.owner[slots[slots >= 0]] == j))


@dataclass(frozen=True)
class CollisionEvent:
    """One onset of a pair closer than ``safe_distance``."""

    time: float  # s, episode time of the step
    uavs: tuple[int, int]  # the pair, lower index first
    activities: tuple[str, str]  # each UAV's activity (ACTIVITIES), in the order of uavs
    distance: float  # m, between the two at that step
    altitude: tuple[float, float]  # m
    speed: tuple[float, float]  # m/s
    observed: tuple[bool, bool]  # each UAV has the other in its observation (see observes)

    @property
    def kind(self) -> str:
        """The pair's activities, sorted: ``formation + repairing``, say."""
        return " + ".join(sorted(self.activities))


class CollisionLog:
    """An ``on_step(env, rewards)`` hook of ``run_episode`` recording every collision onset
    (module doc) of one episode in :attr:`events`, counted as the env's
    ``collision_events``; a new log for each episode."""

    def __init__(self) -> None:
        self.events: list[CollisionEvent] = []
        self._near = None  # the close pairs of the last step

    def __call__(self, env, rewards) -> None:
        g = env.unwrapped.geometry
        near = np.triu(g.near, 1)
        if self._near is None:  # the reset: pairs close already are no onset (as the env)
            self._near = near
        onsets = near & ~self._near
        self._near = near
        if not onsets.any():
            return
        doing = activities(g)
        neighbours = env.unwrapped.engine.grid.neighbours
        for i, j in zip(*np.nonzero(onsets)):
            self.events.append(CollisionEvent(
                float(g.time), (int(i), int(j)), (str(doing[i]), str(doing[j])),
                float(np.linalg.norm(g.pos[i] - g.pos[j])),
                (float(g.pos[i, 2]), float(g.pos[j, 2])),
                (float(np.linalg.norm(g.vel[i])), float(np.linalg.norm(g.vel[j]))),
                (observes(g, neighbours, i, j), observes(g, neighbours, j, i))))


def collision_events(make_policy: Callable[[EnvConfig, int], object],
                     scenarios: Iterable[str], seeds: Iterable[int], **overrides) -> dict:
    """Every collision event of the policy ``make_policy(config, seed)`` builds (as for
    :func:`~swarm_env.evaluation.runner.evaluate`) on each scenario and seed (``overrides``:
    env arguments, such as the grid): one dict per event (the fields of
    :class:`CollisionEvent` with ``scenario``, ``seed`` and ``kind``: ``events``), per
    episode the env's own ``collision_events`` beside the events logged (``episodes``), and
    the events per kind, most frequent first (``kinds``)."""
    events, episodes = [], []
    for scenario in scenarios:
        for seed in seeds:
            kwargs = get_scenario(scenario).env_kwargs(int(seed), **overrides)
            log = CollisionLog()
            result = run_episode(make_policy(make_config(**kwargs), int(seed)), kwargs,
                                 int(seed), scenario=scenario, on_step=log)
            episodes.append({"scenario": scenario, "seed": int(seed),
                             "collision_events": int(result.metrics["collision_events"]),
                             "logged": len(log.events)})
            events += [{"scenario": scenario, "seed": int(seed), "kind": e.kind, **asdict(e)}
                       for e in log.events]
    return {"events": events, "episodes": episodes,
            "kinds": dict(Counter(e["kind"] for e in events).most_common())}


def format_events(report: dict) -> str:
    """Markdown of a :func:`collision_events` report: the events, the env's count beside
    the logged one, the events per kind."""
    lines = ["| scenario | seed | time (s) | activities | distance (m) | altitudes (m) | "
             "speeds (m/s) | observed |", "|---|---:|---:|---|---:|---|---|---|"]
    for e in report["events"]:
        lines.append(f"| {e['scenario']} | {e['seed']} | {e['time']:.1f} | "
                     f"{e['activities'][0]}, {e['activities'][1]} | {e['distance']:.2f} | "
                     f"{e['altitude'][0]:.1f}, {e['altitude'][1]:.1f} | "
                     f"{e['speed'][0]:.1f}, {e['speed'][1]:.1f} | "
                     f"{', '.join('yes' if o else 'no' for o in e['observed'])} |")
    episodes = report["episodes"]
    counted = sum(e["collision_events"] for e in episodes)
    lines += ["", f"{len(report['events'])} collision events in {len(episodes)} episodes "
              f"(the env counted {counted})"]
    lines += [f"- {kind}: {n}" for kind, n in report["kinds"].items()]
    unseen = sum(not any(e["observed"]) for e in report["events"])
    lines.append(f"- neither UAV had the other in its observation: {unseen}")
    return "\n".join(lines) + "\n"


__all__ = ["ACTIVITIES", "CollisionEvent", "CollisionLog", "activities", "collision_events",
           "format_events", "observes"]
