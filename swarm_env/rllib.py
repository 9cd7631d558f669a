"""Ray RLlib for swarm-env in one namespace: the env face, PPO training, the trained policy.

Needs the ``rllib`` extra (``pip install -e ".[rllib]"``); the core never imports Ray. The
code lives in the layer it belongs to (:mod:`swarm_env.envs.rllib`,
:mod:`swarm_env.training.rllib.trainer`, :mod:`swarm_env.policies.rllib`); this module
gathers their public names (each module's ``__all__``) and the episode summary of
:mod:`swarm_env.evaluation.metrics`::

    from swarm_env import rllib
    config = rllib.build_ppo_config({"max_cycles": 300}, num_env_runners=1)
    run = rllib.train(config, "runs/rllib", iterations=20)
    policy = rllib.load_policy(run.checkpoint)
    episodes = rllib.evaluate_policy(policy, policy.env_kwargs, seeds=range(10000, 10020))
    print(rllib.format_summary(rllib.summarize_episodes(episodes, rllib.EPISODE_METRICS)))

RLlib checkpoints contain pickles: load only checkpoints from a source you trust.
"""

from swarm_env.envs import rllib as _env
from swarm_env.envs.rllib import *  # noqa: F403
from swarm_env.evaluation.metrics import summarize_episodes  # noqa: F401  (in __all__)
from swarm_env.policies import rllib as _policy
from swarm_env.policies.rllib import *  # noqa: F403
from swarm_env.training.rllib import trainer as _training
from swarm_env.training.rllib.trainer import *  # noqa: F403

__all__ = sorted({*_env.__all__, *_training.__all__, *_policy.__all__, "summarize_episodes"})
