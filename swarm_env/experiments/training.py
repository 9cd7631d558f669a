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

import dataclasses
import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError("swarm_env.experiments.training needs stable-baselines3: "
                      "pip install 'swarm-env[rl]'") from exc

from swarm_env.envs.residual import ResidualSettings
from swarm_env.scenarios import VALIDATION_SEEDS

ACTION_LAYERS = ("residual", "residual-detach", "raw")


@dataclass(frozen=True)
class PhaseConfig:
    """One curriculum phase: its share of the timesteps and its strike process."""

    fraction: float
    uavs_per_strike: int = 1
    max_strikes: int = 1
    strike_rate: float = 0.5  # strikes/s after start_time
    start_time: float = 2.0  # s
    targeting: str = "interior"

    def strikes(self) -> dict:
        """The ``strikes`` argument of the env for this phase."""
        return {"rate": self.strike_rate, "uavs_per_strike": self.uavs_per_strike,
                "max_strikes": self.max_strikes, "start_time": self.start_time,
                "targeting": self.targeting}


DEFAULT_CURRICULUM = (PhaseConfig(0.4, uavs_per_strike=2, max_strikes=1),
                      PhaseConfig(0.6, uavs_per_strike=4, max_strikes=1))


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (saved as JSON beside the model)."""

    total_timesteps: int = 20_000_000
    num_swarms: int = 16
    seed: int = 0
    action_layer: str = "residual"
    residual_scale: float = 0.0
    max_cycles: int = 300  # 30 s episodes
    curriculum: tuple[PhaseConfig, ...] = DEFAULT_CURRICULUM
    # every term <= 0, so that a repair UAV that arrives (and turns passive, reward 0) is
    # better off arriving sooner: the shared +coverage term would reward staying surplus
    reward_weights: dict = field(default_factory=lambda: {"coverage": 0.0})
    n_steps: int = 64
    batch_size: int = 4608
    n_epochs: int = 5
    learning_rate: float = 5e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (128, 128)
    eval_freq: int = 500_000  # timesteps between validation evaluations (0: never)
    eval_scenarios: tuple[str, ...] = ("single", "several")
    eval_episodes: int = 4  # validation seeds per scenario during training
    checkpoint_freq: int = 1_000_000  # timesteps between checkpoints (0: never)
    torch_threads: int = 1

    def validate(self) -> TrainConfig:
        """Check the fields; ValueError naming the bad one."""
        for name in ("total_timesteps", "num_swarms", "max_cycles", "n_steps", "batch_size",
                     "n_epochs", "eval_episodes", "torch_threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"TrainConfig.{name} must be an integer >= 1 (got {value!r})")
        if self.action_layer not in ACTION_LAYERS:
            raise ValueError(f"TrainConfig.action_layer must be one of {ACTION_LAYERS} "
                             f"(got {self.action_layer!r})")
        if not self.curriculum or abs(sum(p.fraction for p in self.curriculum) - 1) > 1e-6:
            raise ValueError("TrainConfig.curriculum phase fractions must sum to 1")
        for name in ("learning_rate", "gamma", "gae_lambda", "clip_range"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"TrainConfig.{name} must be > 0 (got {value!r})")
        if self.eval_freq < 0 or self.checkpoint_freq < 0:
            raise ValueError("TrainConfig.eval_freq and checkpoint_freq must be >= 0")
        self.residual_settings()  # validates residual_scale
        self.env_kwargs(self.curriculum[0])  # validates reward weights and strikes
        return self

    def residual_settings(self) -> ResidualSettings | None:
        """The action layer's settings, None for raw acceleration actions."""
        if self.action_layer == "raw":
            return None
        detach = "action" if self.action_layer == "residual-detach" else "auto"
        return ResidualSettings(residual_scale=self.residual_scale, detach=detach).validate()

    def env_kwargs(self, phase: PhaseConfig) -> dict:
        """``parallel_env``/``SwarmVecEnv`` keyword arguments for a curriculum phase."""
        from swarm_env.config import make_config

        kwargs = {"max_cycles": self.max_cycles, "strikes": phase.strikes()}
        if self.reward_weights:
            kwargs["reward_weights"] = dict(self.reward_weights)
        make_config(**kwargs)  # raises on bad values before any training starts
        return kwargs

    def to_json(self) -> dict:
        """JSON-friendly dict of the config."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> TrainConfig:
        """Rebuild a config from :meth:`to_json` output; unknown keys raise."""
        data = dict(data)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown TrainConfig fields: {sorted(unknown)}")
        if "curriculum" in data:
            data["curriculum"] = tuple(PhaseConfig(**p) for p in data["curriculum"])
        for name in ("net_arch", "eval_scenarios"):
            if name in data:
                data[name] = tuple(data[name])
        return cls(**data).validate()


def make_vec_env(config: TrainConfig, phase: PhaseConfig, seed: int):
    """A seeded SwarmVecEnv for ``phase`` with the config's action layer."""
    from swarm_env.envs.vec_env import ResidualVecEnv, SwarmVecEnv

    venv = SwarmVecEnv(num_swarms=config.num_swarms, seed=seed, **config.env_kwargs(phase))
    settings = config.residual_settings()
    return venv if settings is None else ResidualVecEnv(venv, settings)


def save_config(path: Path, config: TrainConfig, extra: dict | None = None) -> None:
    """Write the exact config (plus versions and ``extra``) as JSON at ``path``."""
    import stable_baselines3
    import torch

    from swarm_env._version import __version__

    payload = {"train": config.to_json(),
               "versions": {"swarm_env": __version__,
                            "stable_baselines3": stable_baselines3.__version__,
                            "torch": torch.__version__, "numpy": np.__version__,
                            "python": platform.python_version()},
               **(extra or {})}
    path.write_text(json.dumps(payload, indent=2))


def load_config(path: str | Path) -> TrainConfig:
    """The TrainConfig saved beside a model (``model.json`` next to ``model.zip``)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read the training config {path}: {exc}") from exc
    return TrainConfig.from_json(data["train"] if "train" in data else data)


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
        from swarm_env.experiments.runner import run_scenario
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


def train(config: TrainConfig, output: str | Path, resume: str | Path | None = None,
          progress: bool = True, verbose: int = 0) -> Path:
    """Train (or continue) parameter-shared PPO; return the path of the final model.

    Writes to ``output``: ``model.zip`` + ``model.json`` (the exact config), ``best_model``
    (best validation hole-seconds), ``checkpoints/``, ``eval_history.json``, TensorBoard logs
    under ``tb/``, ``training_curve.json`` (timesteps, mean swarm return, hole-seconds) and
    ``training_curve.png`` (with matplotlib).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed

    config = config.validate()
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.torch_threads)
    set_random_seed(config.seed)
    save_config(out / "model.json", config)
    evaluator = ValidationEvalCallback(config, out)
    curve = CurveCallback()
    venv = make_vec_env(config, config.curriculum[0], config.seed)
    if resume is not None:
        model = PPO.load(str(resume), env=venv, device="cpu")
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
    callbacks = [EnvMetricsCallback(), evaluator, curve]
    if config.checkpoint_freq:
        callbacks.append(CheckpointCallback(
            max(config.checkpoint_freq // venv.num_envs, 1), str(out / "checkpoints"),
            name_prefix="ppo"))
    start = time.time()
    done = model.num_timesteps if resume is not None else 0
    remaining = max(config.total_timesteps - done, 0)
    for k, phase in enumerate(config.curriculum):
        steps = int(round(phase.fraction * config.total_timesteps))
        steps = min(steps, remaining)
        if steps <= 0:
            continue
        if k > 0 or resume is not None:
            model.set_env(make_vec_env(config, phase, config.seed + 1000 * k))
        model.learn(steps, callback=CallbackList(callbacks), progress_bar=progress,
                    reset_num_timesteps=False, tb_log_name="ppo")
        remaining -= steps
    model.save(out / "model")
    if config.eval_freq:
        evaluator.evaluate()
    curve.save(out / "training_curve.json", wall_time=time.time() - start)
    try:
        from swarm_env.experiments.plots import plot_training_curve
        plot_training_curve(out)
    except ImportError:  # matplotlib is optional (the plot extra)
        pass
    return out / "model.zip"
