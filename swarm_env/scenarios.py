"""Named strike scenarios with fixed held-out seeds, shared by every evaluation script.

A scenario turns a seed into ``parallel_env`` keyword arguments with an explicit strike
schedule, so every policy evaluated on ``(scenario, seed)`` meets exactly the same strikes,
initial state and disturbance phases. Victims are drawn from a generator seeded by
``(scenario, seed)``, independent of the env's own generator, on the grid the overrides
give (``rows``, ``cols``; ``formation_velocity`` sets the leading edge; the env's defaults
otherwise): *interior* means not on the border of that grid. Where the grid is too small for
a rule (``several`` needs three interior slots no two adjacent: none on a 4 x 4 grid, whose
interior is 2 x 2) the victims come from the whole grid under the same rule; a grid with
too few UAVs for the scenario's strikes is a ValueError. ``paper`` is the paper's 6 x 6
case only. The durations are the 6 x 6 formation's; a larger formation's repair flights are
longer (a repair UAV flying forward through a formation moving at (4, 4) m/s gains only
2.3 m/s on it), so its episodes last longer in proportion to the formation's diagonal in
metres (:meth:`ScenarioGrid.duration_scale`: 1.8 times on 10 x 10, never shorter).

=============  ===================================================================
``paper``      eq. 31 start, the paper's zero-phase disturbance, UAV 26 struck at
               120 s once the formation has settled, 40 s more (the paper's case)
``single``     in formation, one random interior UAV struck at 5 s
``several``    in formation, three random interior UAVs (no two adjacent) at 5 s
``cluster``    in formation, a random interior UAV and its three nearest alive UAVs
``leading``    in formation, the two leading-edge UAVs nearest the leading corner
``overload``   in formation, eight random UAVs at once (beyond local repair)
``repeated``   in formation, one random interior UAV at 5 s, 25 s and 45 s
=============  ===================================================================

Training distributions (:data:`TRAINING_SCENARIOS`, the rungs of the learning ladder): each
seed picks one member scenario and plays its strikes with the first one moved to
``first_strike`` (0.5 s: no control step is spent waiting), the episode shortened by the
same amount. They draw their seeds from :data:`TRAIN_SEEDS`, disjoint from the validation
and held-out seeds, and :func:`get_scenario` finds them too.

================  ===============================================================
``repair-one``    ``single``: one hole
``repair-three``  ``several``: three holes, no two adjacent
``repair-cluster`` ``cluster``: four adjacent holes
``repair-suite``  the six suite scenarios (``single`` ... ``overload``) in equal shares
``repair-local``  ``lossy``, ``jammed``, ``partitioned`` (communication scenarios below)
                  in equal shares, all under packet loss 0.3; first strike at 1.5 s
================  ===============================================================

Communication scenarios (:data:`COMM_SCENARIOS`, docs/communication.md), all under local
information (``observation="local"``), on the held-out seeds:

=================  ==============================================================
``lossy``          ``several``'s strikes; packet loss 0.3, a message used 5 steps
``delayed``        ``several``'s strikes; latency 5 steps per hop
``jammed``         ``several``'s strikes; a jamming zone (1.6 spacings) over the first
                   victim's slot, moving with the formation, from 4 s to 14 s
``partitioned``    the three slots two hops from a random corner: its three UAVs are
                   cut off from the rest (two partitions)
``local-<name>``   each suite scenario (``single`` ... ``overload``) with its own
                   strikes on the same seeds, under local information
=================  ==============================================================
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.sim.coverage import heading_of, trailing_order
from swarm_env.sim.topology import slot_offsets

EVAL_SEEDS = tuple(range(10_000, 10_020))  # held out: never used for training or selection
VALIDATION_SEEDS = tuple(range(20_000, 20_020))  # model selection during training
TRAIN_SEEDS = range(0, 10_000)  # training episodes: disjoint from the two sets above


@dataclass(frozen=True)
class ScenarioGrid:
    """The formation a scenario draws its victims on: ``rows`` x ``cols`` slots, moving at
    ``velocity`` (m/s, for the leading edge)."""

    rows: int
    cols: int
    velocity: tuple[float, float]
    spacing: float = EnvConfig.spacing

    @classmethod
    def of(cls, overrides: dict[str, Any]) -> ScenarioGrid:
        """The grid of a scenario's env overrides (the env's defaults where absent)."""
        rows, cols = overrides.get("rows", EnvConfig.rows), overrides.get("cols", EnvConfig.cols)
        for name, value in (("rows", rows), ("cols", cols)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        return cls(int(rows), int(cols),
                   tuple(overrides.get("formation_velocity", EnvConfig.formation_velocity)),
                   overrides.get("spacing", EnvConfig.spacing))

    @property
    def size(self) -> int:
        """Number of slots (and UAVs)."""
        return self.rows * self.cols

    def duration_scale(self) -> float:
        """How many times longer this formation's episodes last than the default 6 x 6
        one's: the ratio of their diagonals in metres, at least 1 (module docstring)."""
        default = math.hypot(EnvConfig.rows - 1, EnvConfig.cols - 1) * EnvConfig.spacing
        mine = math.hypot(self.rows - 1, self.cols - 1) * float(self.spacing)
        return max(1.0, mine / default)

    def interior(self) -> list[int]:
        """0-based slots not on the grid's border, in slot order."""
        return [k for k in range(self.size)
                if 0 < k % self.cols < self.cols - 1 and 0 < k // self.cols < self.rows - 1]

    def need(self, scenario: str, count: int) -> None:
        """ValueError unless the grid has more than ``count`` UAVs (one must survive)."""
        if self.size <= count:
            raise ValueError(f"scenario {scenario!r} strikes {count} UAVs: a {self.rows} x "
                             f"{self.cols} grid has only {self.size}")


@dataclass(frozen=True)
class Scenario:
    """A named strike scenario: env kwargs per seed and the episode length; ``build(rng,
    grid)`` draws one seed's env kwargs (the strikes) on a :class:`ScenarioGrid`."""

    name: str
    description: str
    duration: float  # s, on the default 6 x 6 formation (longer on larger ones)
    build: Callable[[np.random.Generator, ScenarioGrid], dict[str, Any]]

    def env_kwargs(self, seed: int, **overrides: Any) -> dict[str, Any]:
        """``parallel_env`` keyword arguments for ``seed`` (``overrides`` win; the grid they
        give sets the victims and the episode length, module docstring)."""
        rng = np.random.default_rng([zlib.crc32(self.name.encode()), int(seed)])
        grid = ScenarioGrid.of(overrides)
        kwargs = dict(self.build(rng, grid))
        control_dt = overrides.get("control_dt", 0.1)
        kwargs["max_cycles"] = int(round(self.duration * grid.duration_scale() / control_dt))
        kwargs.update(overrides)
        return kwargs


def _spaced(picked: list[int], cols: int) -> bool:
    """Whether no two of the 0-based slots ``picked`` are grid neighbours."""
    return all(abs(a % cols - b % cols) + abs(a // cols - b // cols) > 1
               for i, a in enumerate(picked) for b in picked[i + 1:])


def _interior(rng: np.random.Generator, grid: ScenarioGrid, count: int, spaced: bool) -> list[int]:
    """``count`` distinct interior UAV numbers of ``grid``; with ``spaced`` no two are grid
    neighbours. From the whole grid when its interior cannot hold them (module docstring)."""
    pool = grid.interior()
    inner_rows, inner_cols = max(grid.rows - 2, 0), max(grid.cols - 2, 0)
    # the most pairwise non-adjacent slots of an r x c block is ceil(r c / 2)
    if len(pool) < count or (spaced and math.ceil(inner_rows * inner_cols / 2) < count):
        pool = list(range(grid.size))
        if spaced and math.ceil(grid.size / 2) < count:
            raise ValueError(f"no {count} non-adjacent UAVs on a {grid.rows} x {grid.cols} "
                             f"grid")
    while True:
        picked = sorted(rng.choice(pool, size=count, replace=False).tolist())
        if not spaced or _spaced(picked, grid.cols):
            return [k + 1 for k in picked]


def _paper(rng, grid):
    return {"initial": "paper", "disturbance_phase": "zero", "strikes": [(120.0, ["uav_26"])]}


def _single(rng, grid):
    grid.need("single", 1)
    return {"strikes": [(5.0, _interior(rng, grid, 1, False))]}


def _several(rng, grid):
    grid.need("several", 3)
    return {"strikes": [(5.0, _interior(rng, grid, 3, True))]}


def _cluster(rng, grid):
    grid.need("cluster", 4)
    centre = _interior(rng, grid, 1, False)[0] - 1
    offsets = slot_offsets(grid.rows, grid.cols, 1.0)
    dist = np.linalg.norm(offsets - offsets[centre], axis=1)
    nearest = np.argsort(dist + rng.uniform(0, 1e-3, dist.size), kind="stable")[:4]
    return {"strikes": [(5.0, sorted(int(k) + 1 for k in nearest))]}


def _leading(rng, grid):
    grid.need("leading", 2)
    order = trailing_order(slot_offsets(grid.rows, grid.cols, 1.0), heading_of(grid.velocity))
    lead = order[::-1][:3]  # the leading corner and its two neighbours
    picked = rng.choice(lead[1:], size=1).tolist() + [lead[0]]
    return {"strikes": [(5.0, sorted(int(k) + 1 for k in picked))]}


def _overload(rng, grid):
    grid.need("overload", 8)
    picked = rng.choice(grid.size, size=8, replace=False)
    return {"strikes": [(5.0, sorted(int(k) + 1 for k in picked))]}


def _repeated(rng, grid):
    grid.need("repeated", 3)
    victims = _interior(rng, grid, 3, False)
    return {"strikes": [(t, [k]) for t, k in zip((5.0, 25.0, 45.0), victims)]}


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("paper", "eq. 31 start, UAV 26 struck at 120 s (the paper's case)", 160.0,
             _paper),
    Scenario("single", "one random interior UAV struck at 5 s", 35.0, _single),
    Scenario("several", "three non-adjacent interior UAVs struck at 5 s", 40.0, _several),
    Scenario("cluster", "an interior UAV and its 3 nearest neighbours at 5 s", 45.0,
             _cluster),
    Scenario("leading", "two leading-edge UAVs struck at 5 s", 40.0, _leading),
    Scenario("overload", "eight random UAVs struck at 5 s", 60.0, _overload),
    Scenario("repeated", "one interior UAV at 5 s, 25 s and 45 s", 70.0, _repeated),
)}
"""Scenario name -> :class:`Scenario` (adding one is one entry here and a builder)."""


FIRST_STRIKE = 5.0
"""s: the first strike of every suite scenario (the formation has flown 5 s)."""


def _member(name: str):
    """A training distribution's member: a strike or a communication scenario."""
    return SCENARIOS[name] if name in SCENARIOS else COMM_SCENARIOS[name]


def _earlier(strikes, shift: float):
    """A scenario's ``strikes`` (a schedule, or a dict with its ``schedule`` and
    ``jamming`` zones) ``shift`` s earlier; a moving zone starts where it would have been
    at its new start, so it covers the same part of the formation."""
    if not isinstance(strikes, dict):
        return [(t - shift, v) for t, v in strikes]
    zones = [{**z, "time": z["time"] - shift,
              "centre": tuple(c - v * shift for c, v in zip(z["centre"], z["velocity"]))}
             for z in strikes.get("jamming", ())]
    return {**strikes, "schedule": _earlier(strikes["schedule"], shift), "jamming": zones}


@dataclass(frozen=True)
class TrainingScenario:
    """A training distribution over member scenarios (module docstring), with the
    interface of :class:`Scenario`."""

    name: str
    description: str
    members: tuple[str, ...]
    first_strike: float = 0.5  # s, when the first strike of every member fires
    comm: tuple[tuple[str, Any], ...] | None = None  # one link model for every member

    @property
    def duration(self) -> float:
        """Longest episode (s) on the default formation."""
        return max(_member(m).duration for m in self.members) - self.shift

    @property
    def shift(self) -> float:
        """How much earlier (s) the members' strikes fire."""
        return FIRST_STRIKE - self.first_strike

    def member(self, seed: int) -> str:
        """The member scenario ``seed`` plays (uniform over the members)."""
        rng = np.random.default_rng([zlib.crc32(self.name.encode()), int(seed)])
        return self.members[int(rng.integers(len(self.members)))]

    def env_kwargs(self, seed: int, **overrides: Any) -> dict[str, Any]:
        """``parallel_env`` keyword arguments for ``seed``: the member's for that seed, its
        strikes (and jamming zones) and episode :attr:`shift` s earlier (``overrides``
        win)."""
        kwargs = _member(self.member(seed)).env_kwargs(seed, **overrides)
        if self.comm is not None and "comm" not in overrides:
            kwargs["comm"] = dict(self.comm)
        if "strikes" not in overrides:
            kwargs["strikes"] = _earlier(kwargs["strikes"], self.shift)
        if "max_cycles" not in overrides:
            kwargs["max_cycles"] -= int(round(self.shift / overrides.get("control_dt", 0.1)))
        return kwargs


SUITE = ("single", "several", "cluster", "leading", "repeated", "overload")
"""The six strike scenarios learned policies are scored on (``paper`` is CCC's own case)."""
TRAINING_SCENARIOS: dict[str, TrainingScenario] = {s.name: s for s in (
    TrainingScenario("repair-one", "one hole (single), first strike at 0.5 s", ("single",)),
    TrainingScenario("repair-three", "three holes, no two adjacent (several), at 0.5 s",
                     ("several",)),
    TrainingScenario("repair-cluster", "four adjacent holes (cluster), at 0.5 s",
                     ("cluster",)),
    TrainingScenario("repair-suite", "the six suite scenarios in equal shares, first "
                                     "strike at 0.5 s", SUITE),
)}
"""The rungs of the learning ladder, easiest first (module docstring)."""


LOCAL = {"observation": "local"}
"""Env arguments of local information (the relayed knowledge tables are kept)."""
JAM_START, JAM_DURATION = 4.0, 10.0  # s: the jamming zone of ``jammed``
JAM_RADIUS = 1.6  # spacings: covers the centre slot, its 4 neighbours and 4 diagonals


def _lossy(rng, grid):
    return {**_several(rng, grid), **LOCAL, "comm": {"packet_loss": 0.3, "hold": 5}}


def _delayed(rng, grid):
    return {**_several(rng, grid), **LOCAL, "comm": {"latency": 5}}


def _jammed(rng, grid):
    kwargs = _several(rng, grid)
    first = kwargs["strikes"][0][1][0] - 1  # over the first victim's slot, with the formation
    offset = slot_offsets(grid.rows, grid.cols, grid.spacing)[first]
    v = np.asarray(grid.velocity, dtype=float)
    centre = offset + v * JAM_START  # the formed start puts slot 0 at the world origin
    zone = {"time": JAM_START, "duration": JAM_DURATION,
            "centre": (float(centre[0]), float(centre[1])),
            "radius": JAM_RADIUS * float(grid.spacing), "velocity": (float(v[0]), float(v[1]))}
    return {"strikes": {"schedule": kwargs["strikes"], "jamming": [zone]}, **LOCAL}


def _partitioned(rng, grid):
    """Strike the three slots two hops from a random corner: its triangle of three slots
    is cut off from the rest of the formation (two partitions)."""
    if grid.rows < 4 or grid.cols < 4:
        raise ValueError(f"scenario 'partitioned' cuts off a corner: a {grid.rows} x "
                         f"{grid.cols} grid needs at least 4 x 4")
    corner = int(rng.integers(4))
    r0, c0 = (0 if corner < 2 else grid.rows - 1), (0 if corner % 2 == 0 else grid.cols - 1)
    dr, dc = (1 if r0 == 0 else -1), (1 if c0 == 0 else -1)
    victims = [(r0 + dr * a) * grid.cols + c0 + dc * (2 - a) for a in range(3)]
    return {"strikes": [(5.0, sorted(k + 1 for k in victims))], **LOCAL}


@dataclass(frozen=True)
class LocalScenario:
    """A suite scenario under local information: the same strikes on the same seeds as
    ``base``, the env observing locally (the interface of :class:`Scenario`)."""

    name: str
    base: str

    @property
    def description(self) -> str:
        """The base scenario's strikes, under local information."""
        return f"{SCENARIOS[self.base].description}, local information"

    @property
    def duration(self) -> float:
        """The base scenario's episode length (s) on the default formation."""
        return SCENARIOS[self.base].duration

    def env_kwargs(self, seed: int, **overrides: Any) -> dict[str, Any]:
        """The base scenario's ``parallel_env`` arguments for ``seed`` with
        ``observation="local"`` (``overrides`` win)."""
        return SCENARIOS[self.base].env_kwargs(seed, **{**LOCAL, **overrides})


COMM_SCENARIOS: dict[str, Scenario | LocalScenario] = {s.name: s for s in (
    Scenario("lossy", "three non-adjacent interior UAVs at 5 s; packet loss 0.3 (hold 5 "
                      "steps), local information", 40.0, _lossy),
    Scenario("delayed", "three non-adjacent interior UAVs at 5 s; latency 5 steps, local "
                        "information", 40.0, _delayed),
    Scenario("jammed", "three non-adjacent interior UAVs at 5 s; a jamming zone over the "
                       "first one's slot and its 8 neighbours, moving with the formation, "
                       "4-14 s; local information", 40.0, _jammed),
    Scenario("partitioned", "the three UAVs two hops from a random corner at 5 s: the "
                            "corner's three UAVs are cut off; local information", 40.0,
             _partitioned),
    *(LocalScenario(f"local-{name}", name) for name in SUITE),
)}
"""The communication scenarios (docs/communication.md): degraded links and the suite
under local information, on the held-out seeds like the others."""

TRAINING_SCENARIOS["repair-local"] = TrainingScenario(
    "repair-local", "the strikes and jamming of lossy, jammed and partitioned in equal "
                    "shares, all under packet loss 0.3 (hold 5 steps), first strike at "
                    "1.5 s, local information",
    ("lossy", "jammed", "partitioned"), first_strike=1.5,
    comm=(("packet_loss", 0.3), ("hold", 5)))
"""The degraded-link rung (after the communication scenarios it draws from). One env has
one link model, so every member flies lossy's; ``delayed`` (latency) is left out of
training, a test of what the policy makes of late messages. The first strike at 1.5 s
keeps the jamming zone's start (1 s before the strikes) after 0 s."""


def _schedule(strikes):
    return strikes["schedule"] if isinstance(strikes, dict) else strikes


if any(min(t for t, _ in _schedule(_member(m).env_kwargs(0)["strikes"])) != FIRST_STRIKE
       for t_s in TRAINING_SCENARIOS.values() for m in t_s.members):
    raise RuntimeError("a training scenario's member does not strike first at FIRST_STRIKE")


def get_scenario(name: str) -> Scenario | TrainingScenario | LocalScenario:
    """The scenario (or training or communication scenario) called ``name``; ValueError
    listing the valid names otherwise."""
    found = SCENARIOS.get(name) or TRAINING_SCENARIOS.get(name) or COMM_SCENARIOS.get(name)
    if found is None:
        raise ValueError(f"unknown scenario {name!r}; choose from "
                         f"{', '.join(all_scenario_names())}")
    return found


def all_scenario_names() -> list[str]:
    """Every scenario an evaluation can name: the strike, communication and training
    scenarios."""
    return [*SCENARIOS, *COMM_SCENARIOS, *TRAINING_SCENARIOS]


def is_training(name: str) -> bool:
    """Whether ``name`` is a training distribution (its seeds: :data:`TRAIN_SEEDS`)."""
    return name in TRAINING_SCENARIOS


def scenario_kwargs(name: str, seed: int, **overrides: Any) -> dict[str, Any]:
    """``parallel_env`` keyword arguments of scenario ``name`` for ``seed``."""
    return get_scenario(name).env_kwargs(seed, **overrides)
