"""Batched swarm engine: B independent swarms stepped by one set of array operations.

Every array has a leading swarm axis ``B`` and a UAV axis ``N``. ``swarm_env.parallel_env``
is the ``B = 1`` case of this engine; the SB3 vector env runs it with large ``B``. The
engine knows nothing of PettingZoo: it takes normalised actions ``(B, N, act_dim)`` in
[-1, 1] and returns arrays.

One control step (``control_dt``): the backend checks and clips the actions and makes the
physics commands, runs ``substeps`` RK4 physics steps with them held and advances the
clocks; the engine fires due strikes; the backend updates the formation frame, lets UAVs
that arrived on a vacant slot take it over (topology reconstruction), recomputes topology,
holes and coverage (:class:`~swarm_env.sim.geometry.Geometry`), then rewards and episode
accumulators.

The engine orchestrates (seeds, strike processes, the strike log, episode metrics as
Python numbers); all array work is the backend's (:mod:`swarm_env.sim.backends`):
``numpy``, the readable reference, ``numba`` (the default when installed), compiled
kernels, or ``torch``, tensors on a CPU or GPU. All give the same results to float
rounding (``tests/test_kernels.py``, ``tests/test_torch_backend.py``).

Host and device. Everything the engine returns is a numpy array in host memory: the array
properties (``state``, ``alive``, ...) and ``geometry`` through the backend's
``host_view``/``view`` (the live arrays for numpy and numba, and for torch on the CPU;
read-only copies from a GPU), step results, observations and the global state through
``backend.to_host``. ``step(actions, host=False)``, ``observations(host=False)`` and
``global_state(host=False)`` return the backend's own arrays instead (device tensors for
torch: no copy), for device-side consumers such as a TorchRL env; ``engine.backend.arrays``
and ``engine.backend.geometry`` are the device arrays themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_env.config import EnvConfig, StrikeConfig
from swarm_env.sim.backends import Grid, make_backend
from swarm_env.sim.backends.base import DEATH_CAUSES, STRUCK
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.initial import initial_states
from swarm_env.sim.inputs import MAX_SEED, check_num_swarms, check_seed, real_array
from swarm_env.sim.metric_tables import EPISODE_METRICS, MESSAGE_COUNTS, STEP_METRICS
from swarm_env.sim.reward import REWARD_TERMS
from swarm_env.sim.strikes import StrikeProcess, per_swarm_strikes
from swarm_env.validation import scalar


@dataclass
class StepResult:
    """What one engine step returns (B swarms, N UAVs): numpy arrays, or with
    ``step(actions, host=False)`` the backend's own arrays (tensors for torch)."""

    rewards: np.ndarray  # (B, N) float, zero for agents dead before the step
    terms: dict[str, np.ndarray]  # reward term name -> (B, N), weighted
    died: np.ndarray  # (B, N) bool, died during this step (struck, crashed, out of bounds)
    truncated: np.ndarray  # (B,) bool, time limit reached
    done: np.ndarray  # (B,) bool, episode over (time limit or no UAV left)
    cause: np.ndarray  # (B, N) int8, why: index into DEATH_CAUSES (0 for the living)


def loss_key(rng: np.random.Generator) -> np.uint64:
    """The packet-loss key (uint64) of an episode, from a child of the swarm's seed
    sequence: the generator's own draws (initial states, strikes) stay as they were."""
    return rng.bit_generator.seed_seq.spawn(1)[0].generate_state(1, np.uint64)[0]


class SwarmEngine:
    """B swarms of N quadrotors under strikes; see the module docstring."""

    def __init__(self, config: EnvConfig, num_swarms: int = 1):
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        config.validate()
        self.config = cfg = config
        self.num_swarms = B = check_num_swarms(num_swarms, cfg.num_uavs)
        self.num_uavs = cfg.num_uavs
        self.grid = grid = Grid.of(cfg)
        self.offsets = grid.offsets
        self.backend = make_backend(cfg, B, grid)
        self.act_dim = self.backend.act_dim
        self.obs_dim = self.backend.obs_dim
        self.state_dim = self.backend.state_dim
        self.max_cycles = cfg.max_cycles
        self.horizon = cfg.max_cycles * cfg.control_dt
        self._rngs: list[np.random.Generator | None] = [None] * B
        self._strikes = [self._strike_process(cfg.strikes) for _ in range(B)]
        self._next_strike = np.full(B, np.inf)
        self.strike_log: list[list[dict]] = [[] for _ in range(B)]
        # why each UAV of the current episodes died, index into DEATH_CAUSES (0: alive)
        self.death_cause = np.zeros((B, self.num_uavs), dtype=np.int8)
        # per swarm: strikes whose reconfiguration time is not final yet
        self._open_strikes: list[list[int]] = [[] for _ in range(B)]
        self._started = False

    # ------------------------------------------------------------ array views
    @property
    def geometry(self) -> Geometry:
        """Read-only live view of every swarm's geometry (:mod:`swarm_env.sim.geometry`)."""
        return self.backend.view

    @property
    def state(self) -> np.ndarray:
        """UAV 12-states (B, N, 12) (layout: :mod:`swarm_env.sim.dynamics`)."""
        return self.backend.host_view(self.backend.arrays.state)

    @property
    def alive(self) -> np.ndarray:
        """(B, N) bool."""
        return self.backend.host_view(self.backend.arrays.alive)

    @property
    def slot_of(self) -> np.ndarray:
        """Slot each UAV owns (B, N) (the last one when dead)."""
        return self.backend.host_view(self.backend.arrays.slot_of)

    @property
    def time(self) -> np.ndarray:
        """Episode time of each swarm (B,) s."""
        return self.backend.to_host(self.backend.arrays.time)

    @property
    def steps(self) -> np.ndarray:
        """Control steps since each swarm's reset (B,)."""
        return self.backend.to_host(self.backend.arrays.steps)

    @property
    def energy(self) -> np.ndarray:
        """Integral of |U|^2 per UAV (B, N) since the reset."""
        return self.backend.host_view(self.backend.arrays.energy)

    @property
    def phase_cos(self) -> np.ndarray:
        """cos of the disturbance phases (B, N, 6)."""
        return self.backend.host_view(self.backend.arrays.phase_cos)

    @property
    def phase_sin(self) -> np.ndarray:
        """sin of the disturbance phases (B, N, 6)."""
        return self.backend.host_view(self.backend.arrays.phase_sin)

    # ------------------------------------------------------------------ reset
    def reset(self, seeds=None, indices=None, strikes=None) -> None:
        """Start new episodes for the swarms ``indices`` (all by default).

        ``seeds``: None, one int (swarm ``k`` of ``indices`` gets ``seed + k``), or a
        sequence of ints/None per swarm. A swarm without a seed keeps drawing from its
        generator (fresh entropy on its first reset), as Gymnasium does.

        ``strikes``: the enemy strikes of the new episodes. None keeps each swarm's (the
        config's ``strikes`` until changed); one :class:`~swarm_env.config.StrikeConfig`
        for every swarm of ``indices``; or a sequence with a StrikeConfig (or None: keep)
        per swarm. The swarms keep them for later resets. Every swarm gets a strike process
        of its own, so two swarms with one config and one seed share no strike state.

        Everything is checked before anything changes: a rejected reset (a bad seed, index
        or strike config, named in the ValueError) leaves every swarm as it was.
        """
        idx = np.arange(self.num_swarms) if indices is None else self._swarm_indices(indices)
        seed_list = self._seed_list(seeds, idx.size)
        processes = [None if c is None else self._strike_process(c)
                     for c in per_swarm_strikes(strikes, idx.size, self.num_uavs)]
        cfg, N = self.config, self.num_uavs
        states = np.empty((idx.size, N, 12))
        phases = np.zeros((idx.size, N, 6))
        keys = np.empty(idx.size, dtype=np.uint64)
        for k, (b, seed) in enumerate(zip(idx, seed_list)):
            if seed is not None:
                self._rngs[b] = np.random.default_rng(seed)
            elif self._rngs[b] is None:
                self._rngs[b] = np.random.default_rng()
            rng = self._rngs[b]
            if cfg.disturbance_phase == "random":
                phases[k] = rng.uniform(0.0, 2.0 * np.pi, (N, 6))
            states[k] = initial_states(cfg, self.offsets, rng)
            keys[k] = loss_key(rng)
            if processes[k] is not None:
                self._strikes[b] = processes[k]
            self._strikes[b].reset(rng)
            self._next_strike[b] = self._strikes[b].next_time
            self.strike_log[b] = []
            self._open_strikes[b] = []
        self.death_cause[idx] = 0
        self.backend.set_keys(idx, keys)
        self.backend.set_jamming(idx, [self._strikes[b].config.jamming for b in idx])
        self.backend.reset(idx, states, np.cos(phases), np.sin(phases))
        self._started = True

    def _seed_list(self, seeds, count: int) -> list[int | None]:
        """Validated per-swarm seeds (see :meth:`reset`)."""
        seeds = scalar(seeds)
        if seeds is None or isinstance(seeds, (int, np.integer, bool, np.bool_)):
            first = check_seed(seeds)
            if first is not None and first + count - 1 > MAX_SEED:
                raise ValueError(f"seed {first} + {count - 1} swarms exceeds {MAX_SEED}")
            return [None if first is None else first + k for k in range(count)]
        if isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__len__"):
            raise ValueError(f"seeds must be None, an integer or a sequence of integers/None, "
                             f"got {seeds!r}")
        seed_list = [check_seed(s, f"seeds[{k}]") for k, s in enumerate(seeds)]
        if len(seed_list) != count:
            raise ValueError(f"got {len(seed_list)} seeds for {count} swarms")
        return seed_list

    def _strike_process(self, config: StrikeConfig) -> StrikeProcess:
        """A new strike process of ``config`` on this engine's grid and horizon."""
        cfg, grid = self.config, self.grid
        return StrikeProcess(config, cfg.rows, cfg.cols, grid.offsets @ grid.heading,
                             self.horizon)

    @property
    def strikes(self) -> tuple[StrikeProcess, ...]:
        """Each swarm's strike process (read-only; change them with ``reset(strikes=...)``)."""
        return tuple(self._strikes)

    @property
    def next_strike_time(self) -> np.ndarray:
        """Time (s) of each swarm's next pending strike, inf when none is left (B,)."""
        return self._next_strike.copy()

    def _swarm_indices(self, indices) -> np.ndarray:
        """Validated 1-D int64 array of swarm numbers; ValueError when out of range."""
        idx = np.atleast_1d(np.asarray(indices))
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            raise ValueError(f"swarm indices must be a 1-D sequence of integers, got {indices!r}")
        idx = idx.astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.num_swarms):
            raise ValueError(f"swarm indices must be in 0..{self.num_swarms - 1}, "
                             f"got {indices!r}")
        return idx

    # ------------------------------------------------------------------- step
    def step(self, actions: np.ndarray, host: bool = True) -> StepResult:
        """Advance every swarm by one control step with normalised actions (B, N, act_dim).

        Raises ValueError, before changing anything, for a wrong shape or type, a
        non-finite action of an alive UAV, or a swarm whose episode is over (reset it
        first). Finite actions are clipped to [-1, 1]; actions of dead UAVs are ignored.
        ``actions`` may also be the backend's own array (a tensor for torch). With
        ``host=False`` every array of the result is the backend's own (module docstring).
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        backend = self.backend
        a = actions if backend.native(actions) else real_array(actions)
        expected = (self.num_swarms, self.num_uavs, self.act_dim)
        if tuple(a.shape) != expected:
            raise ValueError(f"actions must have shape {expected}, got {tuple(a.shape)}")
        bad = backend.prepare(a)
        if bad >= 0:
            b, i = divmod(bad, self.num_uavs)
            raise ValueError(f"non-finite action for uav_{i + 1} in swarm {b}: {a[b, i]}")
        finished = self.finished()
        if finished.any():
            raise ValueError(f"swarm(s) {np.flatnonzero(finished).tolist()} finished their "
                             "episode; reset them before stepping")
        backend.advance()
        struck = self._fire_strikes()
        out = backend.update()
        cause = np.where(struck, np.int8(STRUCK), backend.to_host(out.lost)).astype(np.int8)
        died = cause > 0
        self.death_cause[died] = cause[died]
        if not host:
            died, truncated, done, native_cause = backend.step_flags(out.lost, self.max_cycles)
            return StepResult(out.rewards, dict(zip(REWARD_TERMS, out.terms)), died,
                              truncated, done, native_cause)
        truncated = self.steps >= self.max_cycles
        done = truncated | ~self.alive.any(axis=-1)
        host_array = backend.to_host
        return StepResult(host_array(out.rewards),
                          dict(zip(REWARD_TERMS, host_array(out.terms))), died, truncated,
                          done, cause)

    def finished(self) -> np.ndarray:
        """Swarms whose episode is over (time limit or no UAV left), (B,) bool."""
        return (self.steps >= self.max_cycles) | ~self.alive.any(axis=-1)

    # ---------------------------------------------------------------- strikes
    def _fire_strikes(self) -> np.ndarray:
        died = np.zeros((self.num_swarms, self.num_uavs), dtype=bool)
        time = self.time
        due = np.flatnonzero(self._next_strike <= time + 1e-9)
        if due.size == 0:
            return died
        host, a = self.backend.to_host, self.backend.arrays  # only the due swarms' rows
        alive, slot_of = host(a.alive[due]), host(a.slot_of[due])
        positions = host(a.state[due, :, :3])
        since = host(self.backend.metrics.restored_since[due])
        for k, b in enumerate(due):
            t = float(time[b])
            hit = self._strikes[b].fire(t, alive[k], slot_of[k], positions[k])
            self._next_strike[b] = self._strikes[b].next_time
            if hit.size == 0:
                continue
            died[b, hit] = True
            log = self.strike_log[b]
            # strikes restored before this one are final; this one opens a new repair
            if np.isfinite(since[k]):
                for j in self._open_strikes[b]:
                    log[j]["reconfiguration_time"] = float(since[k] - log[j]["time"])
                self._open_strikes[b] = []
            self.backend.kill(b, hit)
            log.append({"time": t, "uavs": [f"uav_{i + 1}" for i in hit],
                        "slots": (slot_of[k, hit] + 1).tolist(),
                        "positions": positions[k, hit].tolist(),
                        "reconfiguration_time": None})
            self._open_strikes[b].append(len(log) - 1)
        return died

    def strike_records(self, b: int) -> list[dict]:
        """Strikes of swarm ``b`` so far: ``time`` (s), ``uavs``, the ``slots`` they owned
        (1-based), ``positions`` (m) and
        ``reconfiguration_time`` (s; None while the holes are not restored, or when a
        restoration was lost again). See the README's metric definitions."""
        since = float(self.backend.host_metrics().restored_since[b])
        records = [dict(rec) for rec in self.strike_log[b]]
        if np.isfinite(since):
            for j in self._open_strikes[b]:
                records[j]["reconfiguration_time"] = since - records[j]["time"]
        return records

    # ---------------------------------------------------------------- metrics
    def observations(self, indices=None, host: bool = True) -> np.ndarray:
        """Per-agent observations (B, N, obs_dim) float32 (a dead UAV sees its frozen state).

        With ``indices`` (swarm numbers), only those swarms: (len(indices), N, obs_dim).
        ``host=False``: the backend's own array (a device tensor for torch).
        """
        idx = np.arange(self.num_swarms) if indices is None else self._swarm_indices(indices)
        obs = self.backend.observe(idx)
        return self.backend.to_host(obs) if host else obs

    def global_state(self, host: bool = True) -> np.ndarray:
        """Global state (B, state_dim) float32 (layout in :mod:`swarm_env.sim.observation`);
        ``host=False``: the backend's own array."""
        state = self.backend.global_state()
        return self.backend.to_host(state) if host else state

    def formation_error_pct(self) -> np.ndarray:
        """Mean horizontal distance of UAVs in target slots to their slot, % of spacing (B,)."""
        return np.array(self.geometry.formation_error_pct)

    def step_metrics(self, b: int) -> dict:
        """Per-step metrics of swarm ``b`` (plain Python numbers)."""
        g = self.geometry.swarm(b)
        closest = float(g.min_distance)
        return {
            "time": float(g.time),
            "coverage": float(g.coverage),
            "holes": int(g.holes.sum()),
            "connected": bool(g.connected),
            "num_alive": int(g.alive.sum()),
            "min_distance": closest if np.isfinite(closest) else None,
            "formation_error_pct": float(g.formation_error_pct),
            "partitions": int(g.partitions),
            **{name: int(getattr(g, name)) for name in MESSAGE_COUNTS},
        }

    def episode_metrics(self, b: int) -> dict:
        """Episode metrics of swarm ``b`` so far (README, 'Metrics'); no NaN or inf: a
        value that does not exist (no restored strike, fewer than two UAVs) is None."""
        m = self.backend.host_metrics()  # host arrays (one copy per step from a GPU)
        steps = int(self.steps[b])
        strikes = [{k: v for k, v in rec.items() if k != "positions"}
                   for rec in self.strike_records(b)]
        times = [r["reconfiguration_time"] for r in strikes
                 if r["reconfiguration_time"] is not None]
        g = self.geometry.swarm(b)
        closest = float(m.min_distance[b])
        return {
            "length": steps,
            "time": float(self.time[b]),
            "hole_seconds": float(m.hole_seconds[b]),
            "hole_seconds_after_strike": float(m.hole_seconds_after_strike[b]),
            "disconnected_seconds": float(m.disconnected_seconds[b]),
            "min_distance": closest if np.isfinite(closest) else None,
            "collision_events": int(m.collision_events[b]),
            "energy": float(self.energy[b].sum()),
            "coverage_mean": float(m.coverage_sum[b] / max(steps, 1)),
            "coverage_final": float(g.coverage),
            "formation_error_pct": float(g.formation_error_pct),
            "formation_error_pct_mean": float(m.formation_error_sum[b] / max(steps, 1)),
            "holes_final": int(g.holes.sum()),
            "uavs_lost": int(self.num_uavs - g.alive.sum()),
            **{name: int(np.count_nonzero(self.death_cause[b] == code))
               for code, name in enumerate(DEATH_CAUSES) if code},
            "strikes": strikes,
            "reconfiguration_time_mean": float(np.mean(times)) if times else None,
            "unrestored_strikes": len(strikes) - len(times),
            "connected_fraction": float(1.0 - m.disconnected_seconds[b]
                                        / (steps * self.config.control_dt)) if steps else 1.0,
            "partitions_mean": float(m.partitions_sum[b] / max(steps, 1)),
            "partitions_max": int(m.partitions_max[b]),
            **{name: int(getattr(m, name)[b]) for name in MESSAGE_COUNTS},
        }


__all__ = ["DEATH_CAUSES", "EPISODE_METRICS", "MAX_SEED", "REWARD_TERMS", "STEP_METRICS",
           "StepResult", "SwarmEngine", "check_seed", "loss_key", "real_array"]
