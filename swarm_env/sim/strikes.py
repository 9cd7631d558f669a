"""Enemy strike process of one swarm: scheduled events and a seeded Poisson process.

Strike times are checked at control steps: an event at ``t`` fires at the first step whose
time is >= ``t``. Random strike times are drawn at reset and targets when the strike fires,
both from the swarm's own ``np.random.Generator``, so a seed fixes the whole episode.
"""

from __future__ import annotations

import numpy as np

from swarm_env.config import StrikeConfig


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
        self._events: list[tuple[float, tuple[int, ...] | None]] = []
        self._rng = np.random.default_rng()

    def reset(self, rng: np.random.Generator) -> None:
        """Start a new episode: draw the random strike times from ``rng``."""
        self._rng = rng
        cfg = self.config
        events: list[tuple[float, tuple[int, ...] | None]] = [
            (t, tuple(n - 1 for n in targets)) for t, targets in cfg.schedule]
        if cfg.rate > 0:
            limit = np.inf if cfg.max_strikes is None else cfg.max_strikes
            t, count = cfg.start_time, 0
            while count < limit:
                t += rng.exponential(1.0 / cfg.rate)
                if t > self.horizon:
                    break
                events.append((t, None))
                count += 1
        events.sort(key=lambda e: e[0])
        self._events = events

    @property
    def next_time(self) -> float:
        """Time of the next pending event (s), inf when none is left."""
        return self._events[0][0] if self._events else np.inf

    @property
    def pending(self) -> list[tuple[float, tuple[int, ...] | None]]:
        """Pending events ``(t, 0-based UAV indices or None for a random draw)``."""
        return list(self._events)

    def fire(self, t: float, alive: np.ndarray, slot_of: np.ndarray,
             positions: np.ndarray) -> np.ndarray:
        """Pop the events due at time ``t``; return the sorted 0-based UAV indices they hit.

        ``alive`` (N,) bool, ``slot_of`` (N,) owned slots, ``positions`` (N, 3). UAVs that
        are already dead are ignored; a random strike with too few candidates hits them all.
        """
        hit = np.zeros(alive.shape[0], dtype=bool)
        while self._events and self._events[0][0] <= t + 1e-9:
            _, targets = self._events.pop(0)
            if targets is None:
                chosen = self._draw_targets(alive & ~hit, slot_of, positions)
            else:
                chosen = np.asarray(targets, dtype=np.int64)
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
