"""Parameter-shared PPO on :class:`swarm_env.SwarmVecEnv` for learned repair.

Task design (README, "Learned repair"): every UAV is one slot of a shared policy; the
policy acts through an action layer (:mod:`swarm_env.envs.layers`; by default the residual
layer on the consensus law), so it learns the repair, not formation flight; episodes start
in formation and strike early; a curriculum trains on single holes first, then on several
holes per strike.

:func:`train` is what ``agents/train_ppo.py`` runs: it builds the vector env, logs the
env's own metrics to TensorBoard next to SB3's, evaluates on validation scenario seeds
(distinct from the held-out test seeds) during training, writes checkpoints and saves the
exact config beside the model.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from swarm_env.training.distribution import PhaseConfig
from swarm_env.training.sb3.callbacks import (
    EnvMetricsCallback,
    SummaryCallback,
    TrainingCurveCallback,
    ValidationEvalCallback,
)
from swarm_env.training.sb3.config import TrainConfig, save_config

__all__ = ["ResumeError", "make_vec_env", "train"]


class ResumeError(ValueError):
    """The model to resume from is missing, unreadable or does not fit the config's env."""


def make_vec_env(config: TrainConfig, phase: PhaseConfig, seed: int):
    """A seeded SwarmVecEnv for ``phase`` acting through the config's action layer."""
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.vec_env import SwarmVecEnv

    venv = SwarmVecEnv(num_swarms=config.num_swarms, seed=seed, **config.env_kwargs(phase))
    return LayerVecEnv(venv, config.action_layer_settings())


def _progress_bar_available() -> bool:
    """Whether SB3's progress bar can run (it imports tqdm and rich)."""
    import importlib.util
    return all(importlib.util.find_spec(name) is not None for name in ("tqdm", "rich"))


def _load_resume(path: str | Path, venv):
    """The PPO model at ``path`` bound to ``venv``; ResumeError naming the problem."""
    from swarm_env.policies.sb3 import load_model

    try:
        model, _ = load_model(path, "PPO", device="cpu", env=venv)
    except (FileNotFoundError, ValueError) as exc:
        raise ResumeError(f"cannot resume from {path}: {exc}") from exc
    return model


def train(config: TrainConfig, output: str | Path, resume: str | Path | None = None,
          progress: bool = True, verbose: int = 0) -> Path:
    """Train (or continue) parameter-shared PPO; return the path of the final model.

    The curriculum's phase ``k`` covers timesteps ``config.phase_boundaries()[k:k + 2]``;
    a run resumed from a model (``resume``) continues at the phase its ``num_timesteps``
    falls in, up to ``total_timesteps`` in all. Writes to ``output``: ``model.zip`` +
    ``model.json`` (the exact config), ``best_model`` (best validation hole-seconds),
    ``checkpoints/``, ``eval_history.json``, TensorBoard logs under ``tb/``,
    ``training_curve.json`` (timesteps, mean swarm return, hole-seconds, and the phases
    run: index, strikes, first and last timestep) and ``training_curve.png`` (with
    matplotlib). A bad config or resume model raises before anything is written.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed

    config = config.validate()
    if config.rounded_timesteps != config.total_timesteps:
        print(f"note: training {config.rounded_timesteps:,} agent-steps, not "
              f"{config.total_timesteps:,}: PPO collects whole rollouts of n_steps x slots = "
              f"{config.rollout_size:,}", file=sys.stderr)
    if progress and not _progress_bar_available():
        print("note: no progress bar (it needs tqdm and rich: pip install 'swarm-env[rl]')",
              file=sys.stderr)
        progress = False
    torch.set_num_threads(config.torch_threads)
    set_random_seed(config.seed)
    out = Path(output)
    venv = make_vec_env(config, config.curriculum[0], config.seed)
    if resume is not None:
        model = _load_resume(resume, venv)
        model.tensorboard_log = str(out / "tb")
    else:
        model = PPO(
            "MlpPolicy", venv, n_steps=config.n_steps, batch_size=config.batch_size,
            n_epochs=config.n_epochs, learning_rate=config.learning_rate, gamma=config.gamma,
            gae_lambda=config.gae_lambda, clip_range=config.clip_range,
            ent_coef=config.ent_coef, seed=config.seed, device="cpu", verbose=verbose,
            tensorboard_log=str(out / "tb"),
            policy_kwargs={"net_arch": list(config.net_arch),
                           "log_std_init": config.log_std_init})
    out.mkdir(parents=True, exist_ok=True)
    save_config(out / "model.json", config)
    evaluator = ValidationEvalCallback(config, out)
    curve = TrainingCurveCallback()
    callbacks = [EnvMetricsCallback(), evaluator, curve,
                 SummaryCallback(config.rounded_timesteps, curve)]
    if config.checkpoint_freq:
        callbacks.append(CheckpointCallback(
            max(config.checkpoint_freq // venv.num_envs, 1), str(out / "checkpoints"),
            name_prefix="ppo"))
    start = time.time()
    bounds = config.phase_boundaries()
    env_phase = 0  # the phase whose strikes the model's env has
    phases_run = []
    for k, phase in enumerate(config.curriculum):
        first = int(model.num_timesteps)
        steps = bounds[k + 1] - first  # SB3 runs whole rollouts, so it may overshoot
        if steps <= 0:
            continue
        if k != env_phase:
            model.set_env(make_vec_env(config, phase, config.seed + 1000 * k))
            env_phase = k
        model.learn(steps, callback=CallbackList(callbacks), progress_bar=progress,
                    reset_num_timesteps=False, tb_log_name="ppo")
        phases_run.append({"phase": k, "strikes": phase.strikes(), "from_timesteps": first,
                           "to_timesteps": int(model.num_timesteps)})
    model.save(out / "model")
    if config.eval_freq:
        evaluator.evaluate()
    curve.save(out / "training_curve.json", wall_time=time.time() - start, phases=phases_run)
    try:
        from swarm_env.evaluation.plots import plot_training_curve
        plot_training_curve(out)
    except ImportError:  # matplotlib is optional (the plot extra)
        pass
    return out / "model.zip"
