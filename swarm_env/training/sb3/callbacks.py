"""The SB3 training run's callbacks: env metrics to TensorBoard, validation evaluation
with the best model kept, progress lines and the training curve (stable-baselines3).

:func:`swarm_env.training.sb3.trainer.train` installs all four.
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
    raise ImportError("swarm_env.training.sb3 needs stable-baselines3: "
                      "pip install 'swarm-env[rl]'") from exc

from swarm_env.scenarios import VALIDATION_SEEDS
from swarm_env.training.sb3.config import TrainConfig, save_config

__all__ = ["EnvMetricsCallback", "SummaryCallback", "TrainingCurveCallback",
           "ValidationEvalCallback"]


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
        policy = SB3Policy(self.model, layer=cfg.action_layer_settings())
        row = {"timesteps": int(self.num_timesteps)}
        scores = []
        for scenario in cfg.eval_scenarios:
            results = [run_scenario(policy, scenario, s, **cfg.grid())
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

    def __init__(self, total: int, curve: TrainingCurveCallback):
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


class TrainingCurveCallback(BaseCallback):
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
