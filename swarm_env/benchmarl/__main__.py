"""BenchMARL's hydra runner with the swarm tasks: ``python -m swarm_env.benchmarl
algorithm=mappo task=swarm/train [BenchMARL overrides ...]`` (what ``benchmarl/run.py``
does, with ``swarm_env/benchmarl/conf`` as the primary config folder)."""

from __future__ import annotations

import warnings

try:
    import hydra
    from benchmarl.hydra_config import load_experiment_from_hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import DictConfig, OmegaConf
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("python -m swarm_env.benchmarl needs BenchMARL and hydra: pip install "
                      f"-e '.[marl]' (missing: {exc.name})") from exc

from swarm_env.benchmarl import CONF_DIR, lock_env_specs


@hydra.main(version_base=None, config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> None:
    """Build the experiment from the hydra config and run it."""
    # BenchMARL looks for task schemas only inside its own package and warns; the swarm
    # schema (TaskConfig) is in hydra's config store, so hydra has checked the task already
    warnings.filterwarnings("ignore", message="TaskConfig python dataclass not found")
    choices = HydraConfig.get().runtime.choices
    print(f"\nAlgorithm: {choices.algorithm}, Task: {choices.task}\n")
    print(OmegaConf.to_yaml(cfg))
    experiment = load_experiment_from_hydra(cfg, task_name=choices.task)
    lock_env_specs(experiment)
    experiment.run()


if __name__ == "__main__":
    main()
