"""Parameter-shared PPO on :class:`swarm_env.SwarmVecEnv` for learned repair.

Task design (README, "Learned repair"): every UAV is one slot of a shared policy; the
policy acts through the residual consensus layer (:mod:`swarm_env.envs.residual`), so it learns
the repair, not formation flight; episodes start in formation and strike early; a
curriculum trains on single holes first, then on several holes per strike.

:func:`train` is what ``agents/train_ppo.py`` runs: it builds the vector env, logs the
env's own metrics to TensorBoard next to SB3's, evaluates on validation scenario seeds
(distinct from the held-out test seeds) during training, writes checkpoints and saves the
exact config beside the model.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError("swarm_env.training.sb3.trainer needs stable-baselines3: "
                      "pip install 'swarm-env[rl]'") from exc

from swarm_env.scenarios import VALIDATION_SEEDS
from swarm_env.training.sb3.config import (
    ACTION_LAYERS,
    DEFAULT_CURRICULUM,
    PhaseConfig,
    TrainConfig,
    load_config,
    save_config,
)

__all__ = ["ACTION_LAYERS", "DEFAULT_CURRICULUM", "PhaseConfig", "ResumeError", "TrainConfig",
           "load_config", "make_vec_env", "save_config", "train"]


class ResumeError(ValueError):
    """The model to resume from is missing, unreadable or does not fit the config's env."""


def make_vec_env(config: TrainConfig, phase: PhaseConfig, seed: int):
    """A seeded SwarmVecEnv for ``phase`` with the config's action layer."""
    from swarm_env.envs.shift import ShiftSettings
    from swarm_env.envs.shift_vec_env import ShiftVecEnv
    from swarm_env.envs.vec_env import ResidualVecEnv, SwarmVecEnv

    venv = SwarmVecEnv(num_swarms=config.num_swarms, seed=seed, **config.env_kwargs(phase))
    settings = config.residual_settings()
    if isinstance(settings, ShiftSettings):
        return ShiftVecEnv(venv, settings)
    return venv if settings is None else ResidualVecEnv(venv, settings)


class EnvMetricsCallback(BaseCallback):
    """Logs the env's episode metrics (one entry per swarm episode) and per-step coverage."""

    def _on_step(self) -> bool:
        venv = self.training_env
        while hasattr(venv, "venv"):
            venv = venv.venv
        geo = venv.geometry
        self.logger.record_mean("env/coverage_step", float(geo.coverage.mean()))
        self.logger.record_mean("env/holes_step", float(geo.holes.sum(axis=1).mean()))
        for info in self.locals.get("infos", []):
            ep = info.get("episode")
            if not ep or "metrics" not in ep:
                continue
            m = ep["metrics"]
            for key in ("hole_seconds", "coverage_mean", "collision_events",
                        "unrestored_strikes", "min_distance"):
                self.logger.record_mean(f"env/{key}", m[key])
            if m["reconfiguration_time_mean"] is not None:
                self.logger.record_mean("env/reconfiguration_time",
                                        m["reconfiguration_time_mean"])
        return True


class ValidationEvalCallback(BaseCallback):
    """Every ``eval_freq`` timesteps: the current policy on validation scenario seeds.

    The validation seeds (``scenarios.VALIDATION_SEEDS``) are neither trained on nor used
    for the final evaluation (``EVAL_SEEDS``), so picking the best model does not bias the
    reported numbers. Logs ``eval/...`` to TensorBoard, appends to ``eval_history.json``
    and keeps the model with the lowest mean hole-seconds as ``best_model.zip`` (+ .json).
    """

    def __init__(self, config: TrainConfig, out: Path):
        super().__init__()
        self.config, self.out = config, out
        self.next_eval = config.eval_freq
        self.best = np.inf
        self.history: list[dict] = []

    def _on_step(self) -> bool:
        if self.config.eval_freq and self.num_timesteps >= self.next_eval:
            self.next_eval += self.config.eval_freq
            self.evaluate()
        return True

    def evaluate(self) -> dict:
        """Run the validation evaluation now; return its row."""
        from swarm_env.evaluation.runner import run_scenario
        from swarm_env.policies.sb3 import SB3Policy

        cfg = self.config
        policy = SB3Policy(self.model, residual=cfg.residual_settings())
        row = {"timesteps": int(self.num_timesteps)}
        scores = []
        for scenario in cfg.eval_scenarios:
            results = [run_scenario(policy, scenario, s)
                       for s in VALIDATION_SEEDS[:cfg.eval_episodes]]
            for key in ("hole_seconds", "unrestored_strikes", "collision_events"):
                row[f"{scenario}/{key}"] = float(np.mean([r.metrics[key] for r in results]))
                self.logger.record(f"eval/{scenario}/{key}", row[f"{scenario}/{key}"])
            scores.append(row[f"{scenario}/hole_seconds"])
        score = float(np.mean(scores))
        self.logger.record("eval/hole_seconds", score)
        self.history.append(row)
        (self.out / "eval_history.json").write_text(json.dumps(self.history, indent=2))
        if score < self.best:
            self.best = score
            self.model.save(self.out / "best_model")
            save_config(self.out / "best_model.json", cfg, {"eval": row})
        return row


class SummaryCallback(BaseCallback):
    """Prints one line at every tenth of the run: timesteps, wall time, swarm episodes and
    the mean hole-seconds of the last 100 (to stderr, so it mixes with a progress bar)."""

    def __init__(self, total: int, curve: CurveCallback):
        super().__init__()
        self.total, self.curve = total, curve
        self.started = time.time()
        self.next_mark = 1

    def _on_rollout_end(self) -> None:
        done = self.num_timesteps / self.total
        if done * 10 < self.next_mark - 1e-9:
            return
        self.next_mark = int(done * 10) + 1
        rows = self.curve.rows[-100:]
        holes = f"{np.mean([r[2] for r in rows]):.1f}" if rows else "-"
        print(f"timesteps {self.num_timesteps:,}/{self.total:,} ({100 * done:.0f}%), "
              f"{time.time() - self.started:.0f} s, swarm episodes {len(self.curve.rows)}, "
              f"hole-seconds (last {len(rows)}) {holes}", file=sys.stderr, flush=True)

    def _on_step(self) -> bool:
        return True


class CurveCallback(BaseCallback):
    """Collects (timesteps, swarm return per UAV, hole-seconds) of finished swarm episodes."""

    def __init__(self):
        super().__init__()
        self.rows: list[tuple[int, float, float]] = []

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            ep = info.get("episode")
            if ep and "metrics" in ep:
                self.rows.append((int(self.num_timesteps), float(ep["r"]),
                                  float(ep["metrics"]["hole_seconds"])))
        return True

    def save(self, path: Path, **extra: Any) -> None:
        """Write the curve as JSON."""
        path.write_text(json.dumps({"columns": ["timesteps", "swarm_return_per_uav",
                                                "hole_seconds"], "rows": self.rows, **extra}))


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
    curve = CurveCallback()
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
