"""Enemy strike process of one swarm: scheduled events and a seeded Poisson process.

Strike times are checked at control steps: an event at ``t`` fires at the first step whose
time is >= ``t`` (several events may fire in one step; a scheduled event fires before a
random one at the same time). Random strike times are drawn one at a time: the first at
reset, each next one when the one before fires (then its targets are drawn), all from the
swarm's own ``np.random.Generator``. So a seed fixes the whole episode, and memory and reset
time do not depend on the rate (``StrikeConfig.rate`` is bounded by
``config.MAX_STRIKE_RATE`` so that the events of one step stay few).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from swarm_env.config import StrikeConfig

_DUE = 1e-9  # s, tolerance of "the step's time is >= the event's time"


class StrikeProcess:
    """Strike events of one swarm's episode (see :class:`swarm_env.config.StrikeConfig`)."""

    def __init__(self, config: StrikeConfig, rows: int, cols: int, slot_along: np.ndarray,
                 horizon: float):
        self.config = config
        self.horizon = float(horizon)
        s = np.arange(rows * cols)
        col, row = s % cols, s // cols
        self._border = (col == 0) | (col == cols - 1) | (row == 0) | (row == rows - 1)
        self._region = np.zeros(rows * cols, dtype=bool)
        self._region[np.asarray(config.region, dtype=np.int64) - 1] = True
        self._along = np.asarray(slot_along, dtype=float)
        self._schedule = sorted(((float(t), tuple(n - 1 for n in targets))
                                 for t, targets in config.schedule), key=lambda e: e[0])
        self._scheduled_next = len(self._schedule)  # index of the next scheduled event
        self._random_time = math.inf  # time (s) of the next random strike, inf: none left
        self._random_count = 0  # random strikes fired this episode
        self._rng = np.random.default_rng()

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new episode: rewind the schedule, draw the first random strike time."""
        self._rng = rng
        self._scheduled_next = 0
        self._random_count = 0
        self._random_time = self.config.start_time
        self._draw_random_time()

    def _draw_random_time(self) -> None:
        """The next random strike time after the last one (inf past the horizon or cap)."""
        cfg = self.config
        if cfg.rate <= 0 or (cfg.max_strikes is not None
                             and self._random_count >= cfg.max_strikes):
            self._random_time = math.inf
            return
        t = self._random_time + float(self._rng.exponential(1.0 / cfg.rate))
        self._random_time = t if t <= self.horizon else math.inf

    def _scheduled_time(self) -> float:
        if self._scheduled_next < len(self._schedule):
            return self._schedule[self._scheduled_next][0]
        return math.inf

    @property
    def next_time(self) -> float:
        """Time of the next pending event (s), inf when none is left."""
        return min(self._scheduled_time(), self._random_time)

    @property
    def pending(self) -> list[tuple[float, tuple[int, ...] | None]]:
        """Pending scheduled events and the next random one, ``(t, 0-based UAV indices or
        None for a random draw)``, by time (later random strikes are not drawn yet)."""
        events = list(self._schedule[self._scheduled_next:])
        if math.isfinite(self._random_time):
            events.append((self._random_time, None))
        return sorted(events, key=lambda e: e[0])

    def fire(self, t: float, alive: np.ndarray, slot_of: np.ndarray,
             positions: np.ndarray) -> np.ndarray:
        """Pop the events due at time ``t``; return the sorted 0-based UAV indices they hit.

        ``alive`` (N,) bool, ``slot_of`` (N,) owned slots, ``positions`` (N, 3). UAVs that
        are already dead are ignored; a random strike with too few candidates hits them all.
        """
        hit = np.zeros(alive.shape[0], dtype=bool)
        while True:
            scheduled = self._scheduled_time()
            if min(scheduled, self._random_time) > t + _DUE:
                break
            if scheduled <= self._random_time:
                chosen = np.asarray(self._schedule[self._scheduled_next][1], dtype=np.int64)
                self._scheduled_next += 1
            else:
                chosen = self._draw_targets(alive & ~hit, slot_of, positions)
                self._random_count += 1
                self._draw_random_time()
            hit[chosen] = True
        return np.flatnonzero(hit & alive)

    def _draw_targets(self, alive, slot_of, positions) -> np.ndarray:
        cfg, rng = self.config, self._rng
        slots = slot_of
        if cfg.targeting == "interior":
            candidates = alive & ~self._border[slots]
        elif cfg.targeting == "region":
            candidates = alive & self._region[slots]
        elif cfg.targeting == "leading":
            along = np.where(alive, self._along[slots], -np.inf)
            candidates = alive & (along >= along.max() - 1e-6)
        else:
            candidates = alive.copy()
        idx = np.flatnonzero(candidates)
        k = min(cfg.uavs_per_strike, idx.size)
        if k == 0:
            return idx
        if cfg.targeting != "cluster":
            return np.sort(rng.choice(idx, size=k, replace=False))
        centre = rng.choice(idx)
        dist = np.linalg.norm(positions[idx] - positions[centre], axis=-1)
        return np.sort(idx[np.argsort(dist, kind="stable")[:k]])


def per_swarm_strikes(strikes, count: int, num_uavs: int) -> list[StrikeConfig | None]:
    """Validated strike configs for ``count`` swarms of ``num_uavs`` UAVs (None: keep the
    swarm's) from None, one StrikeConfig for all, or a sequence of StrikeConfig/None per
    swarm (``SwarmEngine.reset(strikes=...)``); ValueError naming ``strikes[k]`` and the
    field otherwise."""
    if strikes is None or isinstance(strikes, StrikeConfig):
        configs = [strikes] * count
    elif isinstance(strikes, (str, bytes, Mapping)) or not hasattr(strikes, "__len__"):
        raise ValueError(f"strikes must be None, a StrikeConfig or a sequence of "
                         f"StrikeConfig/None per swarm, got {strikes!r}")
    else:
        configs = list(strikes)
        if len(configs) != count:
            raise ValueError(f"got {len(configs)} strike configs for {count} swarms")
    for k, config in enumerate(configs):
        what = "strikes" if isinstance(strikes, StrikeConfig) else f"strikes[{k}]"
        if config is not None and not isinstance(config, StrikeConfig):
            raise ValueError(f"{what} must be a StrikeConfig or None, got {config!r}")
        if config is not None:
            try:
                config.validate(num_uavs)
            except ValueError as exc:
                raise type(exc)(f"{what}: {exc}") from None
    return configs
