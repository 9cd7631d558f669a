"""Ray RLlib for swarm-env in one namespace: the env face, PPO training, the trained policy.

Needs the ``rllib`` extra (``pip install -e ".[rllib]"``); the core never imports Ray. The
code lives in the layer it belongs to (:mod:`swarm_env.envs.rllib`,
:mod:`swarm_env.experiments.rllib_training`, :mod:`swarm_env.policies.rllib`); this module
gathers their names::

    from swarm_env import rllib
    config = rllib.build_ppo_config({"max_cycles": 300}, num_env_runners=1)
    run = rllib.train(config, "runs/rllib", iterations=20)
    policy = rllib.load_policy(run.checkpoint)
    episodes = rllib.evaluate_policy(policy, policy.env_kwargs, seeds=range(10000, 10020))
    print(rllib.format_summary(rllib.summarize(episodes)))

RLlib checkpoints contain pickles: load only checkpoints from a source you trust.
"""

from swarm_env.envs.rllib import (
    ENV_CONFIG_FILE,
    EPISODE_METRICS,
    POLICY_ID,
    SwarmMetricsCallback,
    SwarmRLlibEnv,
    TimeLimitCallback,
    episode_summary,
    restore_time_limit_truncation,
)
from swarm_env.experiments.rllib_training import (
    TrainingRun,
    build_ppo_config,
    evaluate_policy,
    flatten_result,
    format_summary,
    ray_session,
    save_checkpoint,
    single_numba_thread,
    stop_algorithm,
    summarize,
    train,
)
from swarm_env.policies.rllib import RLlibPolicy, load_policy

__all__ = [
    "ENV_CONFIG_FILE", "EPISODE_METRICS", "POLICY_ID", "RLlibPolicy", "SwarmMetricsCallback",
    "SwarmRLlibEnv", "TimeLimitCallback", "TrainingRun", "build_ppo_config",
    "episode_summary", "evaluate_policy", "flatten_result", "format_summary", "load_policy",
    "ray_session", "restore_time_limit_truncation", "save_checkpoint",
    "single_numba_thread", "stop_algorithm", "summarize", "train",
]
