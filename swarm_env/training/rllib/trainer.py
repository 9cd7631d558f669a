"""Ray RLlib training: PPO with one policy shared by every UAV, and its evaluation.

Needs the ``rllib`` extra (``pip install -e ".[rllib]"``); ``agents/train_rllib.py`` is its
command line.

- :func:`build_ppo_config`: a multi-agent ``PPOConfig`` mapping every agent to the one
  policy ``"shared"`` over :class:`swarm_env.envs.rllib.SwarmRLlibEnv`, with the episode
  callbacks of :mod:`swarm_env.envs.rllib`.
- :func:`train`: runs it on an embedded local Ray (default) or an existing cluster
  (``address``), writing checkpoints, ``progress.jsonl`` and TensorBoard files.
- :func:`evaluate_policy`: any policy (the protocol of :mod:`swarm_env.policies.base`:
  a loaded :class:`~swarm_env.policies.rllib.RLlibPolicy`, CCC, ...) on one episode per
  seed through the project's one episode runner;
  :func:`~swarm_env.evaluation.metrics.summarize_episodes` and :func:`format_summary`
  report them with :mod:`swarm_env.evaluation.stats`.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

try:
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("swarm_env.training.rllib.trainer needs Ray RLlib: pip install -e "
                      f"'.[rllib]' (missing: {exc.name})") from exc

from swarm_env._version import __version__
from swarm_env.envs.pettingzoo import parallel_env
from swarm_env.envs.rllib import (
    ENV_CONFIG_FILE,
    POLICY_ID,
    SwarmMetricsCallback,
    SwarmRLlibEnv,
    TimeLimitCallback,
)
from swarm_env.evaluation import stats
from swarm_env.evaluation.runner import run_episode
from swarm_env.sim.jit import numba

_RAY_WORKER_ENV = {"NUMBA_NUM_THREADS": "1"}


def _to_shared_policy(agent_id, episode=None, **kwargs) -> str:
    """RLlib policy_mapping_fn: every agent uses the one shared policy."""
    return POLICY_ID


# ------------------------------------------------------------------------ PPO config
def build_ppo_config(
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    seed: int = 0,
    num_env_runners: int = 1,
    num_envs_per_env_runner: int = 1,
    num_learners: int = 0,
    train_batch_size: int = 2000,
    minibatch_size: int = 1024,
    num_epochs: int = 5,
    lr: float = 3e-4,
    gamma: float = 0.99,
    lambda_: float = 0.95,
    hidden: Sequence[int] = (256, 256),
) -> PPOConfig:
    """A multi-agent PPO config: one policy shared by all UAVs of ``parallel_env(**env_kwargs)``.

    ``train_batch_size`` counts env steps (each holds one sample per live UAV), while
    ``minibatch_size`` counts those per-UAV samples (RLlib still wants it <=
    ``train_batch_size``). ``num_env_runners=0`` samples in the driver process (3-5x
    slower than one remote env runner on 2 cores, measured); ``num_learners=0`` updates
    there. Bad arguments raise here, before Ray starts.
    """
    env_kwargs = dict(env_kwargs or {})
    parallel_env(**env_kwargs)  # validate now: raises TypeError / ValueError
    _check_ints(num_env_runners=(num_env_runners, 0), num_learners=(num_learners, 0),
                num_envs_per_env_runner=(num_envs_per_env_runner, 1),
                train_batch_size=(train_batch_size, 1), minibatch_size=(minibatch_size, 1),
                num_epochs=(num_epochs, 1))
    if minibatch_size > train_batch_size:
        raise ValueError(f"minibatch_size ({minibatch_size}) must be <= train_batch_size "
                         f"({train_batch_size})")
    hidden = [int(h) for h in hidden]
    if not hidden or min(hidden) < 1:
        raise ValueError(f"hidden must be a non-empty list of positive layer sizes, got {hidden}")
    module = RLModuleSpec(model_config=DefaultModelConfig(fcnet_hiddens=hidden))
    return (
        PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        # The action space is already [-1, 1] and the env clips: unsquashing would be the
        # identity, and skipping it saves a per-agent pass over every action.
        .environment(SwarmRLlibEnv, env_config=env_kwargs, normalize_actions=False,
                     clip_actions=False)
        .env_runners(num_env_runners=num_env_runners,
                     num_envs_per_env_runner=num_envs_per_env_runner)
        .learners(num_learners=num_learners)
        .multi_agent(policies={POLICY_ID}, policy_mapping_fn=_to_shared_policy)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY_ID: module}))
        .training(train_batch_size_per_learner=train_batch_size,
                  minibatch_size=minibatch_size, num_epochs=num_epochs, lr=lr, gamma=gamma,
                  lambda_=lambda_)
        .callbacks([TimeLimitCallback, SwarmMetricsCallback])
        .debugging(seed=seed, log_level="ERROR")  # RLlib warns about its own defaults
    )


def _check_ints(**checks: tuple[Any, int]) -> None:
    for name, (value, minimum) in checks.items():
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or value < minimum:
            raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


# ----------------------------------------------------------------------------- Ray
RAY_CONNECT_TIMEOUT_S = 5.0
"""How long :func:`check_ray_address` waits for a cluster's port to answer (s)."""


def check_ray_address(address: str | None, timeout: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Before ``ray.init``, which retries a dead address for minutes: for ``HOST:PORT`` and
    ``ray://HOST:PORT``, ConnectionError naming the address unless a TCP connection opens
    there within ``timeout`` s; ValueError for another form. None, ``"auto"`` and
    ``"local"`` are Ray's to resolve."""
    if address is None or address in ("auto", "local"):
        return
    host, sep, port = str(address).removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"address must be 'auto', 'local', HOST:PORT or ray://HOST:PORT, "
                         f"got {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        reason = "no answer" if isinstance(exc, TimeoutError) else exc.strerror or str(exc)
        raise ConnectionError(f"no Ray cluster at {address}: {reason} (waited up to "
                              f"{timeout:g} s; start one with 'ray start --head' or leave the "
                              "address out for a local Ray)") from None


@contextlib.contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[bool]:
    """Use a running Ray, join the cluster at ``address``, or start an embedded local one.

    The local Ray has no dashboard and ``num_cpus`` logical CPUs (default: this machine's);
    it is shut down on exit. Yields True when this call started or joined Ray. A
    ``HOST:PORT`` address that does not answer is refused at once (:func:`check_ray_address`).
    Ray worker processes get ``NUMBA_NUM_THREADS=1`` (see :func:`single_numba_thread`)
    and this process's ``PYTHONHASHSEED``, if set (runs repeat only with it set).

    One error-level line of Ray's C++ core about actor restarts is printed on every run
    (harmless: docs/troubleshooting.md); :func:`build_ppo_config` sets RLlib's log level
    to ERROR, which silences its warnings about its own deprecated defaults.
    """
    if ray.is_initialized():
        yield False
        return
    env_vars = dict(_RAY_WORKER_ENV)
    if "PYTHONHASHSEED" in os.environ:  # RLlib orders agents through sets: see README
        env_vars["PYTHONHASHSEED"] = os.environ["PYTHONHASHSEED"]
    runtime_env = {"env_vars": env_vars}
    if address is None:  # "local": never attach to a cluster found on this machine
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1, num_gpus=0,
                 include_dashboard=False, runtime_env=runtime_env, logging_level="warning")
    else:
        check_ray_address(address)
        ray.init(address=address, runtime_env=runtime_env, logging_level="warning")
    try:
        yield True
    finally:
        ray.shutdown()


@contextlib.contextmanager
def single_numba_thread() -> Iterator[None]:
    """Run the env's numba kernel on one thread in this thread, for the ``with`` block.

    With one swarm (B = 1) the parallel kernel gains nothing and its OpenMP pool competes
    with torch's: on 2 cores an env step plus a policy forward pass (N = 36) took 1.1-1.4 ms
    wall but 2.2-2.6 ms CPU with numba's default pool (one run in three collapsed to
    13.7 ms), and 1.2 ms wall and CPU with one numba thread.
    """
    if numba is None:
        yield
        return
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


# -------------------------------------------------------------------------- training
@dataclass
class TrainingRun:
    """What :func:`train` produced: checkpoint folders and the last iteration's metrics."""

    output: Path
    checkpoints: list[Path] = field(default_factory=list)
    last_metrics: dict[str, float] = field(default_factory=dict)

    @property
    def checkpoint(self) -> Path:
        """The final checkpoint folder."""
        return self.checkpoints[-1]


def train(
    config: PPOConfig,
    output: str | Path,
    *,
    iterations: int | None = None,
    timesteps: int | None = None,
    checkpoint_every: int = 10,
    address: str | None = None,
    num_cpus: int | None = None,
    verbose: bool = True,
) -> TrainingRun:
    """Train ``config`` (from :func:`build_ppo_config`) and write results under ``output``.

    Stops after ``iterations`` training iterations or ``timesteps`` sampled env steps,
    whichever is given (at least one). Writes ``output/checkpoints/iteration_NNNNNN``
    every ``checkpoint_every`` iterations and at the end (each with :data:`ENV_CONFIG_FILE`),
    ``output/progress.jsonl`` (one line of flat metrics per iteration) and TensorBoard
    files in ``output/tensorboard``. Ray: see :func:`ray_session`; a local Ray gets at
    least as many logical CPUs as the env runners and learners ask for (more than the
    machine's cores means they share them).
    """
    if iterations is None and timesteps is None:
        raise ValueError("give iterations or timesteps (or both) to say when to stop")
    for name, value in (("iterations", iterations), ("timesteps", timesteps)):
        if value is not None:
            _check_ints(**{name: (value, 1)})
    _check_ints(checkpoint_every=(checkpoint_every, 1))
    output = Path(output)
    (output / "checkpoints").mkdir(parents=True, exist_ok=True)
    env_kwargs = dict(config.env_config)
    if num_cpus is None and address is None:  # a local Ray would wait forever for more
        num_cpus = max(os.cpu_count() or 1, _cpus_requested(config))
    run = TrainingRun(output=output)
    from tensorboardX import SummaryWriter

    with ray_session(address, num_cpus), single_numba_thread():
        algo = config.build_algo()
        writer = SummaryWriter(str(output / "tensorboard"))
        try:
            with open(output / "progress.jsonl", "a") as progress:
                iteration, steps = 0, 0
                while (iterations is None or iteration < iterations) and \
                        (timesteps is None or steps < timesteps):
                    t0 = time.perf_counter()
                    result = algo.train()
                    iteration = int(result["training_iteration"])
                    metrics = flatten_result(result)
                    metrics["iteration_wall_s"] = time.perf_counter() - t0
                    steps = int(metrics.get("env_steps_sampled_lifetime", 0))
                    progress.write(json.dumps({"iteration": iteration, **metrics}) + "\n")
                    progress.flush()
                    for name, value in metrics.items():
                        writer.add_scalar(name, value, global_step=steps)
                    run.last_metrics = metrics
                    if verbose:
                        print(_progress_line(iteration, metrics), flush=True)
                    done = (iterations is not None and iteration >= iterations) or \
                        (timesteps is not None and steps >= timesteps)
                    if done or iteration % checkpoint_every == 0:
                        run.checkpoints.append(save_checkpoint(algo, output, iteration,
                                                               env_kwargs))
                        if verbose:
                            print(f"checkpoint: {run.checkpoints[-1]}", flush=True)
        finally:
            writer.close()
            stop_algorithm(algo)
    return run


def stop_algorithm(algo) -> None:
    """``algo.stop()``, then remove the empty folder Ray made for it in ~/ray_results."""
    logdir = Path(algo.logdir)
    algo.stop()
    with contextlib.suppress(OSError):  # only if still empty
        logdir.rmdir()


def _cpus_requested(config: PPOConfig) -> int:
    """Logical CPUs the env runner and learner actors of ``config`` ask Ray for."""
    def per_actor(value) -> float:
        return float(value) if isinstance(value, (int, float)) else 1.0  # "auto": 1 on CPU
    return math.ceil(config.num_env_runners * per_actor(config.num_cpus_per_env_runner)
                     + config.num_learners * per_actor(config.num_cpus_per_learner))


def save_checkpoint(algo, output: Path, iteration: int, env_kwargs: Mapping) -> Path:
    """Save ``algo`` to ``output/checkpoints/iteration_NNNNNN`` with its env kwargs."""
    path = Path(output, "checkpoints", f"iteration_{iteration:06d}").resolve()
    algo.save_to_path(str(path))
    meta = {"env_kwargs": dict(env_kwargs), "policy_id": POLICY_ID,
            "iteration": iteration, "swarm_env_version": __version__,
            "ray_version": ray.__version__}
    (path / ENV_CONFIG_FILE).write_text(json.dumps(meta, indent=2) + "\n")
    return path


_RESULT_GROUPS = {
    "env_runners": ("episode_return_mean", "episode_len_mean", "num_episodes",
                    "num_env_steps_sampled", "num_agent_steps_sampled_lifetime",
                    "env_step_timer", "sample"),
    "learners": ("policy_loss", "vf_loss", "entropy", "mean_kl_loss", "total_loss",
                 "num_module_steps_trained"),
}


def flatten_result(result: Mapping[str, Any]) -> dict[str, float]:
    """The scalars of one ``algo.train()`` result worth plotting, as a flat dict."""
    runners = result.get("env_runners", {})
    learner = result.get("learners", {}).get(POLICY_ID, {})
    flat = {}
    for name in _RESULT_GROUPS["env_runners"]:
        if name in runners and np.isscalar(runners[name]):
            flat[f"rllib/{name}"] = float(runners[name])
    for name in _RESULT_GROUPS["learners"]:
        if name in learner and np.isscalar(learner[name]):
            flat[f"rllib/learner/{name}"] = float(learner[name])
    for name, value in runners.get("swarm", {}).items():
        flat[f"swarm/{name}"] = float(value)
    flat["env_steps_sampled_lifetime"] = float(result.get("num_env_steps_sampled_lifetime", 0))
    flat["time_this_iter_s"] = float(result.get("time_this_iter_s", 0.0))
    sampled = runners.get("num_env_steps_sampled")
    if sampled and flat["time_this_iter_s"] > 0:
        flat["env_steps_per_s"] = float(sampled) / flat["time_this_iter_s"]
    return {k: v for k, v in flat.items() if math.isfinite(v)}


def _progress_line(iteration: int, m: Mapping[str, float]) -> str:
    def get(name, fmt):
        return format(m[name], fmt) if name in m else "-"
    return (f"iter {iteration:4d}  env steps {get('env_steps_sampled_lifetime', '.0f'):>8}  "
            f"return {get('rllib/episode_return_mean', '.2f')}  "
            f"coverage {get('swarm/coverage_mean', '.3f')}  "
            f"hole-s {get('swarm/hole_seconds', '.2f')}  "
            f"{get('env_steps_per_s', '.0f')} env steps/s")


# ------------------------------------------------------------------------ evaluation
def evaluate_policy(policy, env_kwargs: Mapping[str, Any] | None,
                    seeds: Iterable[int]) -> list[dict[str, Any]]:
    """Episode metrics of ``policy`` on one episode of ``parallel_env(**env_kwargs)`` per
    seed, through :func:`swarm_env.evaluation.runner.run_episode`."""
    env_kwargs = dict(env_kwargs or {})
    with single_numba_thread():
        return [run_episode(policy, env_kwargs, int(seed)).metrics for seed in seeds]


def format_summary(summary: Mapping[str, Mapping]) -> str:
    """A text table of :func:`~swarm_env.evaluation.metrics.summarize_episodes`'s output
    (no interval below 3 episodes)."""
    lines = [f"{'metric':<26} {'mean [95% interval]':<34} {'n':>3}"]
    for name, s in summary.items():
        lines.append(f"{name:<26} {stats.format_estimate(s):<34} {s['n']:>3}")
    return "\n".join(lines)


__all__ = ["RAY_CONNECT_TIMEOUT_S", "TrainingRun", "build_ppo_config", "check_ray_address",
           "evaluate_policy", "flatten_result",
           "format_summary", "ray_session", "save_checkpoint", "single_numba_thread",
           "stop_algorithm", "train"]
