"""Learning regression: a short IPPO training on the easiest rung of the repair ladder
(``swarm/repair_one``) must raise the held-out return of its deterministic policy.

About 50,000 frames with the tuned recipe's loss and model, a higher learning rate and
120-step episodes, so that it fits about two minutes on two cores. At this budget the
policy does not restore the hole yet (that takes about 180,000 frames, docs/benchmark.md):
what it learns first is to stop drifting away and to move toward the hole, which the
roles' return (their progress potential and the unfilled-slot cost) measures. The seed is
fixed, so the numbers are reproducible; the assertion is on improvement, never on time.
"""

import numpy as np
import pytest

pytest.importorskip("benchmarl")

import swarm_env.benchmarl  # noqa: E402,F401  (registers the swarm tasks)
from swarm_env.evaluation.returns import role_return  # noqa: E402
from swarm_env.scenarios import EVAL_SEEDS  # noqa: E402
from swarm_env.training.benchmarl.benchmark import (  # noqa: E402
    BenchmarkSettings,
    algorithm_config,
    experiment_config,
    make_task,
    model_config,
)
from swarm_env.training.benchmarl.scoring import make_actor_policy  # noqa: E402
from swarm_env.training.distribution import REPAIR_REWARD_WEIGHTS, REPAIR_TASKS  # noqa: E402

HELD_OUT = list(EVAL_SEEDS[:4])
EPISODE_STEPS = 120


def _held_out_returns(experiment) -> np.ndarray:
    """The repair role's return of the experiment's deterministic policy per held-out seed."""
    task = REPAIR_TASKS["repair_one"]
    policy = make_actor_policy(experiment.policy, experiment.task)
    return np.array([role_return(policy, task.scenario, seed, task.team_size,
                                 REPAIR_REWARD_WEIGHTS, max_cycles=EPISODE_STEPS)[0]
                     for seed in HELD_OUT])


def test_ippo_on_repair_one_raises_the_held_out_return(tmp_path):
    import torch
    from benchmarl.experiment import Experiment

    torch.set_num_threads(1)
    settings = BenchmarkSettings.tuned(task="repair_one", algorithms=("ippo",), seeds=(0,),
                                       frames=48_000, frames_per_batch=3_000, n_envs=25,
                                       minibatch_size=1_000, lr=1e-3,
                                       max_cycles=EPISODE_STEPS, curve_points=1).validate()
    experiment = Experiment(task=make_task(settings),
                            algorithm_config=algorithm_config("ippo", settings),
                            model_config=model_config(settings), seed=0,
                            config=experiment_config(settings, tmp_path))
    before = _held_out_returns(experiment)
    experiment.run()
    after = _held_out_returns(experiment)
    # measured: mean -4.56 -> -3.05, every seed better (+0.16 to +3.1)
    assert after.mean() > before.mean() + 1.0, (before, after)
    assert np.all(after > before - 0.1), (before, after)
