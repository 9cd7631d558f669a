"""How the MARL benchmark scores a policy: per-episode metrics, suite scores through the
episode runner, the cached reference policies, and a trained actor as a swarm policy.

Per-episode metrics (``METRICS``): ``hole_seconds`` (slot-seconds of coverage holes from
the first strike on, lower is better), ``restored_fraction`` (strikes restored by the end
/ strikes) and ``collision_events``: the env's episode metrics, as in
``agents/evaluate.py``. The references (``REFERENCES``) are CCC, no repair, the scripted
repair and the shift layer's guidance, built by the policy registry.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

from swarm_env.evaluation.runner import evaluate
from swarm_env.training.benchmarl.runs import write_json

REFERENCES = ("ccc", "no-repair", "scripted", "guidance")
LOCAL_REFERENCES = ("ccc", "distributed-ccc", "local-scripted", "no-repair")
"""The references of a policy under local information: the oracle CCC, the distributed
CCC and the scripted local rule (docs/communication.md), and no repair."""
METRICS = ("hole_seconds", "restored_fraction", "collision_events")


def make_actor_policy(actor, task) -> object:
    """The swarm policy of a trained actor on ``task`` (a BenchMARL task of
    :func:`make_task`): :class:`swarm_env.policies.torchrl.TorchRLPolicy` with the action
    layer and learners the task trained it through (none on the PettingZoo wrapper)."""
    from swarm_env.policies.torchrl import TorchRLPolicy

    env = dict(getattr(task, "config", {}).get("env", {}))
    if "action_layer" not in env:
        return TorchRLPolicy(actor)
    return TorchRLPolicy(actor, action_layer=env["action_layer"],
                         layer_settings=env.get("layer_settings"),
                         learners=env.get("learners", "uav"), team_size=env.get("team_size"))


def episode_scores(metrics: dict) -> dict:
    """``METRICS`` of one episode from the env's episode metrics."""
    strikes = len(metrics["strikes"])
    restored = strikes - int(metrics["unrestored_strikes"])
    return {"hole_seconds": float(metrics["hole_seconds_after_strike"]),
            "restored_fraction": restored / strikes if strikes else 1.0,
            "collision_events": float(metrics["collision_events"])}


def suite_scores(make_policy: Callable, scenarios, seeds, **overrides) -> dict:
    """``{scenario: {metric: [per-episode values]}}`` of the policy built by
    ``make_policy(config, seed)`` on ``seeds`` of every scenario (the runner's
    :func:`~swarm_env.evaluation.runner.evaluate`); ``overrides``: env arguments (the grid)."""
    out = {}
    for scenario in scenarios:
        values = {m: [] for m in METRICS}
        for result in evaluate(make_policy, scenario, [int(seed) for seed in seeds],
                               **overrides):
            for key, value in episode_scores(result.metrics).items():
                values[key].append(value)
        out[scenario] = values
    return out


def reference_key(settings) -> dict:
    """What the references' scores depend on: scenarios, the three seed sets, the grid and
    the reference names (the cache key of ``references.json``)."""
    return {"scenarios": list(settings.scenarios),
            "seeds": {"final": settings.eval_seeds(), "curve": settings.curve_seeds(),
                      "validation": settings.validation_seeds()},
            "grid": settings.grid(), "references": list(settings.references)}


def reference_scores(settings, out: str | Path | None = None,
                     progress: Callable[[str], None] | None = None) -> dict:
    """``{"final": {reference: {scenario: {metric: [..]}}}, "curve": ..., "validation":
    ...}``: the policies ``settings.references`` (CCC, no-repair, scripted and guidance;
    under local information :data:`LOCAL_REFERENCES`) on the final evaluation's, the
    curve's and the validation seeds, cached in ``out/references.json`` (recomputed when the seeds,
    scenarios, grid or references differ)."""
    from swarm_env.policies.registry import make_policy

    path = Path(out) / "references.json" if out is not None else None
    key = reference_key(settings)
    sets = key["seeds"]
    if path is not None and path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("key") == key:
            return cached["scores"]
    scores = {name: {} for name in sets}
    for name in settings.references:
        started = time.perf_counter()
        for which, seeds in sets.items():
            scores[which][name] = suite_scores(
                lambda config, seed, n=name: make_policy(n, config, seed), settings.scenarios,
                seeds, **settings.grid())
        if progress:
            progress(f"reference {name}: {time.perf_counter() - started:.1f} s")
    if path is not None:
        write_json(path, {"key": key, "scores": scores})
    return scores



__all__ = ["LOCAL_REFERENCES", "METRICS", "REFERENCES", "episode_scores",
           "make_actor_policy", "reference_key", "reference_scores", "suite_scores"]
