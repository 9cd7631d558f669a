"""Ray RLlib integration: PPO with one policy shared by every UAV, and its evaluation.

This module needs the ``rllib`` extra (``pip install -e ".[rllib]"``); the core package
never imports it. ``agents/train_rllib.py`` is its command line.

- :class:`SwarmRLlibEnv`: RLlib's ``ParallelPettingZooEnv`` over
  ``swarm_env.parallel_env(**env_config)``, with the episode-end flags fixed (below).
- :func:`build_ppo_config`: a multi-agent ``PPOConfig`` mapping every agent to the one
  policy ``"shared"``, with :class:`SwarmMetricsCallback` logging the env's episode
  metrics (coverage, holes, reconfiguration, ...) under ``env_runners/swarm/`` and
  :class:`TimeLimitCallback` keeping time-outs bootstrapped (RLlib relabels them).
- :func:`train`: runs it on an embedded local Ray (default) or an existing cluster
  (``address``), writing checkpoints, ``progress.jsonl`` and TensorBoard files.
- :func:`load_policy`: a checkpoint -> :class:`RLlibPolicy`, a deterministic callable
  ``policy(obs_dict) -> action_dict`` (and ``policy.act(obs_array)``) that runs without Ray
  started, for comparison with CCC on the same seeds (:func:`evaluate_policy`).

RLlib checkpoints contain pickles: load only checkpoints from a source you trust.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

try:
    import ray
    import torch
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.callbacks.callbacks import RLlibCallback
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModule, RLModuleSpec
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "swarm_env.rllib needs Ray RLlib and torch: pip install -e '.[rllib]' "
        f"(missing: {exc.name})"
    ) from exc

import swarm_env

try:
    import numba
except ImportError:  # pragma: no cover - numba is a core dependency
    numba = None

POLICY_ID = "shared"
"""The id of the one RLModule (policy) that every agent maps to."""

ENV_CONFIG_FILE = "swarm_env.json"
"""Written into every checkpoint folder: the env keyword arguments it was trained on."""

EPISODE_METRICS = (
    "coverage_mean", "coverage_final", "hole_seconds", "holes_final",
    "reconfiguration_time_mean", "unrestored_strikes", "uavs_lost", "min_distance",
    "collision_events", "disconnected_seconds", "formation_error_pct_mean", "energy",
)
"""Per-episode env metrics logged during training and summarised by evaluation."""

_RLMODULE_SUBDIR = Path("learner_group", "learner", "rl_module")
_RAY_WORKER_ENV = {"NUMBA_NUM_THREADS": "1"}


# ------------------------------------------------------------------------- environment
class SwarmRLlibEnv(ParallelPettingZooEnv):
    """RLlib's ``ParallelPettingZooEnv`` over ``swarm_env.parallel_env(**env_config)``.

    Fixes over the stock wrapper (Ray 2.60.1 and 2.61.0): agent lists keep the env's
    order (the stock one goes through a ``set``, so the order differs between processes)
    and ``agents`` shrinks as UAVs are struck; when the time limit ends the episode,
    ``truncateds["__all__"]`` is True even if a UAV was struck on that last step (the
    stock wrapper then sets neither flag), and each agent's last info gets
    ``"terminated"``, the env's own flag, so that :func:`restore_time_limit_truncation`
    can undo RLlib's relabelling. Struck UAVs report ``terminated=True`` once, then leave
    the dicts.
    """

    def __init__(self, env_config: Mapping[str, Any] | None = None):
        super().__init__(swarm_env.parallel_env(**dict(env_config or {})))
        self.possible_agents = list(self.par_env.possible_agents)
        self.agents = list(self.par_env.agents)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the swarm env; ``seed`` fixes initial state, disturbances and strikes."""
        observations, infos = super().reset(seed=seed, options=options)
        self.agents = list(self.par_env.agents)
        return observations, infos

    def step(self, action_dict: dict):
        """Step the swarm env; ``__all__`` flags say how the episode ended, if it did."""
        obs, rewards, terminateds, truncateds, infos = self.par_env.step(action_dict)
        self.agents = list(self.par_env.agents)
        over = not self.agents
        truncated = over and any(truncateds.values())
        if truncated:
            infos = {a: {**info, "terminated": bool(terminateds[a])}
                     for a, info in infos.items()}
        terminateds["__all__"] = over and not truncated
        truncateds["__all__"] = truncated
        return obs, rewards, terminateds, truncateds, infos


def restore_time_limit_truncation(episode) -> list[str]:
    """Mark the survivors of a timed-out ``MultiAgentEpisode`` truncated, not terminated.

    Once every agent is done, RLlib's ``MultiAgentEpisode`` declares the episode
    terminated (Ray 2.60: always; 2.61: when any agent terminated), and the survivors
    inherit ``is_terminated=True``: in every struck episode that hits the time limit PPO
    would not bootstrap their values (the time-limit bug DESIGN.md section 5 warns about).
    Uses the ``"terminated"`` entry that :class:`SwarmRLlibEnv` puts into the last infos;
    returns the agents it changed.
    """
    if not episode.is_truncated:
        return []
    changed = []
    for agent_id, agent_episode in episode.agent_episodes.items():
        if not (agent_episode.is_terminated and agent_episode.is_truncated):
            continue
        info = agent_episode.get_infos(-1) if len(agent_episode) else {}
        if info.get("terminated") is False:
            agent_episode.is_terminated = False
            changed.append(agent_id)
    if changed:
        episode.is_terminated = False
    return changed


def _to_shared_policy(agent_id, episode=None, **kwargs) -> str:
    """RLlib policy_mapping_fn: every agent uses the one shared policy."""
    return POLICY_ID


# --------------------------------------------------------------------------- metrics
def episode_summary(info: Mapping[str, Any]) -> dict[str, float]:
    """The :data:`EPISODE_METRICS` of one agent's last-step info dict (NaN when absent)."""
    episode = info.get("episode")
    if episode is None:
        raise ValueError("info has no 'episode' entry: pass the info of an episode's last step")
    values = {name: float(episode[name]) for name in EPISODE_METRICS
              if episode.get(name) is not None}
    values["holes_final"] = float(info["metrics"]["holes"])
    return values


class TimeLimitCallback(RLlibCallback):
    """Applies :func:`restore_time_limit_truncation` to every finished episode."""

    def on_episode_end(self, *, episode, **kwargs):
        """Relabel timed-out survivors as truncated before the episode goes to PPO."""
        restore_time_limit_truncation(episode)


class SwarmMetricsCallback(RLlibCallback):
    """Logs the env's episode metrics under ``env_runners/swarm/<name>`` (windowed means)."""

    def on_episode_end(self, *, episode, env_runner=None, metrics_logger=None, **kwargs):
        """Read the last step's ``infos[agent]["episode"]`` and log its metrics."""
        if metrics_logger is None:
            return
        last_infos = episode.get_infos(-1)
        info = next((i for i in last_infos.values() if i and "episode" in i), None)
        if info is None:
            return
        window = 100
        if env_runner is not None:
            config = env_runner.config
            window = max(1, math.ceil(config.metrics_num_episodes_for_smoothing
                                      / max(1, config.num_env_runners)))
        for name, value in episode_summary(info).items():
            if math.isfinite(value):
                metrics_logger.log_value(("swarm", name), value, reduce="mean", window=window)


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
    swarm_env.parallel_env(**env_kwargs)  # validate now: raises TypeError / ValueError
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
        .debugging(seed=seed)
    )


def _check_ints(**checks: tuple[Any, int]) -> None:
    for name, (value, minimum) in checks.items():
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or value < minimum:
            raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


# ----------------------------------------------------------------------------- Ray
@contextlib.contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[bool]:
    """Use a running Ray, join the cluster at ``address``, or start an embedded local one.

    The local Ray has no dashboard and ``num_cpus`` logical CPUs (default: this machine's);
    it is shut down on exit. Yields True when this call started or joined Ray.
    Ray worker processes get ``NUMBA_NUM_THREADS=1`` (see :func:`single_numba_thread`)
    and this process's ``PYTHONHASHSEED``, if set (runs repeat only with it set).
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
            "iteration": iteration, "swarm_env_version": swarm_env.__version__,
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


# ------------------------------------------------------------------------ the policy
class RLlibPolicy:
    """Deterministic actions of a trained shared RLlib policy: ``policy(obs_dict) -> actions``.

    ``policy({"uav_1": obs, ...})`` returns ``{"uav_1": action, ...}`` (float32 arrays in
    the action space, the Gaussian's mean clipped to [-1, 1]); ``policy.act(obs)`` does
    the same for an array ``(..., obs_dim)``. ``env_kwargs`` are the env keyword arguments
    it was trained with (None when the checkpoint does not record them).
    """

    def __init__(self, module: RLModule, env_kwargs: Mapping[str, Any] | None = None,
                 checkpoint: Path | None = None):
        self.module = module
        self.env_kwargs = None if env_kwargs is None else dict(env_kwargs)
        self.checkpoint = checkpoint
        self.observation_shape = tuple(module.observation_space.shape)
        self._low = np.asarray(module.action_space.low, dtype=np.float32)
        self._high = np.asarray(module.action_space.high, dtype=np.float32)
        self._dist_cls = module.get_inference_action_dist_cls()

    def act(self, observations: np.ndarray) -> np.ndarray:
        """Actions for an observation array of shape ``(..., obs_dim)``."""
        obs = np.asarray(observations, dtype=np.float32)
        if obs.shape[-len(self.observation_shape):] != self.observation_shape:
            raise ValueError(f"observations must end in shape {self.observation_shape}, "
                             f"got {obs.shape}")
        lead = obs.shape[:-len(self.observation_shape)]
        flat = torch.from_numpy(obs.reshape((-1,) + self.observation_shape))
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: flat})
            dist = self._dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
            actions = dist.to_deterministic().sample().numpy()
        actions = np.clip(actions, self._low, self._high).astype(np.float32)
        return actions.reshape(lead + self._low.shape)

    def __call__(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Actions for a dict agent -> observation (all agents in one forward pass)."""
        if not observations:
            return {}
        agents = list(observations)
        actions = self.act(np.stack([np.asarray(observations[a]) for a in agents]))
        return dict(zip(agents, actions))


def load_policy(checkpoint: str | Path) -> RLlibPolicy:
    """Load the shared policy of an RLlib checkpoint folder (from :func:`train`).

    Accepts the algorithm checkpoint folder or its RLModule folder
    (``learner_group/learner/rl_module/shared``). Raises FileNotFoundError when the path
    does not exist and ValueError when it is not a readable RLlib checkpoint. The files are
    pickles: load only checkpoints from a source you trust.
    """
    path = Path(checkpoint).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"no RLlib checkpoint at {path}")
    if not path.is_dir():
        raise ValueError(f"{path} is not an RLlib checkpoint: expected a folder written by "
                         "train() (with rllib_checkpoint.json)")
    module_dir, root = path / _RLMODULE_SUBDIR / POLICY_ID, path
    if not module_dir.is_dir():
        module_dir, root = path, path.parents[3] if len(path.parents) > 3 else path
    if not (module_dir / "metadata.json").is_file() or \
            not (module_dir / "class_and_ctor_args.pkl").is_file():
        raise ValueError(f"{path} is not an RLlib checkpoint of a '{POLICY_ID}' policy: "
                         f"expected {_RLMODULE_SUBDIR / POLICY_ID} with metadata.json and "
                         "class_and_ctor_args.pkl in it")
    try:
        module = RLModule.from_checkpoint(str(module_dir))
    except Exception as exc:  # RLlib raises many types for broken files; name the file
        raise ValueError(f"cannot read the RLlib checkpoint {module_dir}: "
                         f"{type(exc).__name__}: {exc}") from exc
    env_kwargs = None
    meta_file = root / ENV_CONFIG_FILE
    if meta_file.is_file():
        try:
            env_kwargs = json.loads(meta_file.read_text())["env_kwargs"]
        except (ValueError, KeyError) as exc:
            raise ValueError(f"cannot read {meta_file}: {exc}") from exc
    return RLlibPolicy(module, env_kwargs, path)


# ------------------------------------------------------------------------ evaluation
def run_episode(policy: Callable[[dict], dict], env, seed: int) -> dict[str, Any]:
    """Play one episode of ``env`` seeded with ``seed``; return its episode metrics."""
    observations, _ = env.reset(seed=seed)
    infos = {}
    while env.agents:
        actions = policy({a: observations[a] for a in env.agents})
        observations, _, _, _, infos = env.step(actions)
    info = next(i for i in infos.values() if "episode" in i)
    return {**info["episode"], **episode_summary(info)}


def evaluate_policy(policy: Callable[[dict], dict], env_kwargs: Mapping[str, Any] | None,
                    seeds: Iterable[int]) -> list[dict[str, Any]]:
    """Episode metrics of ``policy`` (obs_dict -> action_dict) on one episode per seed."""
    env = swarm_env.parallel_env(**dict(env_kwargs or {}))
    with single_numba_thread():
        return [run_episode(policy, env, int(seed)) for seed in seeds]


def summarize(episodes: Sequence[Mapping[str, Any]],
              names: Sequence[str] = EPISODE_METRICS) -> dict[str, dict[str, float]]:
    """Mean and 95% t-interval of the mean of each metric over episodes (NaNs skipped).

    Returns ``{name: {"mean", "low", "high", "n"}}``; the interval is NaN with n < 2.
    """
    from scipy import stats

    summary = {}
    for name in names:
        values = np.array([float(e[name]) for e in episodes if e.get(name) is not None],
                      dtype=float)
        values = values[np.isfinite(values)]
        n = values.size
        mean = float(values.mean()) if n else float("nan")
        half = float("nan")
        if n >= 2:
            half = float(stats.t.ppf(0.975, n - 1) * values.std(ddof=1) / math.sqrt(n))
        summary[name] = {"mean": mean, "low": mean - half, "high": mean + half, "n": n}
    return summary


def format_summary(summary: Mapping[str, Mapping[str, float]]) -> str:
    """A text table of :func:`summarize`'s output."""
    lines = [f"{'metric':<26} {'mean':>12}   {'95% interval':<27} {'n':>3}"]
    for name, s in summary.items():
        interval = "-" if not math.isfinite(s["low"]) else f"[{s['low']:.4g}, {s['high']:.4g}]"
        lines.append(f"{name:<26} {s['mean']:>12.4g}   {interval:<27} {s['n']:>3}")
    return "\n".join(lines)


__all__ = [
    "ENV_CONFIG_FILE", "EPISODE_METRICS", "POLICY_ID", "RLlibPolicy", "SwarmMetricsCallback",
    "SwarmRLlibEnv", "TimeLimitCallback", "TrainingRun", "build_ppo_config",
    "episode_summary", "evaluate_policy", "flatten_result", "format_summary", "load_policy",
    "ray_session", "restore_time_limit_truncation", "run_episode", "save_checkpoint",
    "single_numba_thread", "stop_algorithm", "summarize", "train",
]
