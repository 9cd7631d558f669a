"""The shift action layer: formation UAVs next to a hole may step into it (learned repair).

Built on the residual consensus layer (:mod:`swarm_env.envs.residual`); every learned
policy may act through it, and it reads only the env's :class:`~swarm_env.sim.geometry.
Geometry` view (holes, owners, slots, the ``assigned`` matching), never a planner's state.
A learned action has four components ``(ux, uy, uz, shift)`` in [-1, 1]:

- **Surplus UAVs** (their slot left the target shape) leave the consensus graph and fly
  the layer's *guidance* to the vacant slot ``assigned`` to them, plus a learned velocity
  residual ``residual_speed * (ux, uy, uz)`` m/s (components within ``residual_deadband``
  of 0 are ignored, the rest rescaled to the full range: :meth:`ShiftLayer.residual`).
  Guidance is time-optimal under the world speed limit: it asks for the largest relative
  speed towards the slot whose world speed stays within ``max_speed`` (the formation
  moves, so flying forward is slow and backward fast), limited by a braking profile
  ``sqrt(2 brake_accel d)`` and a final proportional approach; it climbs ``cruise_climb``
  m while farther than ``climb_distance`` spacings, to pass over the formation. A
  first-order velocity loop (``velocity_tau``) turns the desired velocity into an
  acceleration action. A guided UAV closer than ``separation_radius`` m to any other UAV
  also gets a push-off velocity away from it (``separation``), the safety term that keeps
  repair flights apart. The envs charge each surplus UAV ``residual_cost`` times its
  squared effective residual of reward per step (:meth:`ShiftLayer.penalty`): the guidance
  is the default and a learned deviation from it has to pay for itself.
- **Attached UAVs next to a vacancy**: a UAV in the formation whose own slot is a grid
  neighbour (4-adjacent) of a vacant target slot is *eligible*. With ``shift >
  shift_threshold`` it leaves the consensus graph and the guidance flies it into that slot
  (one shifter per vacancy: the largest ``shift`` wins). On arrival the env's
  ``claim_slots`` makes it the slot's owner and its old slot becomes the vacancy, which is
  then matched to a surplus UAV (usually the same one, now a slot nearer). A UAV more than
  ``commit_radius`` m from its slot on the way keeps shifting whatever ``shift`` says, so a
  shift started is finished. Of several adjacent vacancies, an eligible UAV considers the
  one whose matched surplus UAV would save the most flight time if the vacancy moved to
  the UAV's own slot.
- **Every other attached UAV** flies the consensus law of eq. 13 (``residual_scale`` 0);
  its action has no effect, so it is *passive* (``passive``): vector envs report zero
  observation and reward for it.

Shifting pays only when the surplus UAV's saved flight time exceeds the shift's own transit
time: both the hole and the shifter's old slot count as holes while it flies. The layer
appends ``SHIFT_FEATURES`` to each UAV's env observation (:meth:`ShiftLayer.features`):
role flags, the vector to the considered vacancy and the flight-time estimates
(:func:`flight_time`) that decide whether a shift pays.

Batch-first over the geometry arrays ``(B, N, ...)``, numpy, no loop over UAVs or swarms.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces

from swarm_env.config import EnvConfig
from swarm_env.control.consensus import ConsensusGains, consensus_acceleration
from swarm_env.envs.pettingzoo import agent_indices
from swarm_env.sim import topology
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.links import member_links
from swarm_env.validation import PlainFields, check_instance, check_real

SHIFT_FEATURES = ("is_surplus", "is_eligible", "vacancy_dx", "vacancy_dy",
                  "surplus_time_to_vacancy", "surplus_time_to_own_slot", "shift_time",
                  "own_time_to_assigned")
"""Names of the features :meth:`ShiftLayer.features` appends (times in units of 10 s,
vectors in spacings, in the formation frame)."""
TIME_SCALE = 10.0  # s: flight-time features are divided by it


@dataclass(frozen=True)
class ShiftSettings(PlainFields):
    """Settings of the shift action layer (module docstring)."""

    shift_threshold: float = 0.5  # shift component above which an eligible UAV shifts
    commit_radius: float = 1.0  # m from its slot beyond which a shifting UAV keeps going
    residual_speed: float = 2.0  # m/s per unit learned velocity residual of surplus UAVs
    brake_accel: float = 6.0  # m/s^2 of the guidance's braking profile
    approach_gain: float = 3.0  # 1/s, relative speed per metre in the final approach
    cruise_climb: float = 3.0  # m above the formation altitude while far from the slot
    climb_distance: float = 1.0  # spacings from the slot beyond which guided UAVs climb
    climb_speed: float = 5.0  # m/s, largest vertical speed of guided UAVs
    velocity_tau: float = 0.2  # s, velocity-loop time constant of guided UAVs
    separation_radius: float = 3.0  # m: guided UAVs closer than this to a UAV are pushed off
    separation_speed: float = 4.0  # m/s of the push at zero distance (linear to 0 at radius)
    # a residual component within the band is ignored, and a surplus UAV pays cost x
    # |effective residual|^2 of reward per step: PPO's small biases no longer move it off
    # the time-optimal guidance, and a deviation has to pay for itself (docs/learning.md)
    residual_deadband: float = 0.3
    residual_cost: float = 0.1
    consensus: ConsensusGains = field(default_factory=ConsensusGains)

    def validate(self) -> ShiftSettings:
        """Check the settings; return self (ValueError naming the bad field)."""
        owner = "ShiftSettings"
        check_real(owner, "shift_threshold", self.shift_threshold, low=-1.0, high=1.0)
        check_real(owner, "commit_radius", self.commit_radius, low=0.0, low_open=True)
        check_real(owner, "residual_speed", self.residual_speed, low=0.0)
        for name in ("brake_accel", "approach_gain", "climb_distance", "climb_speed",
                     "velocity_tau"):
            check_real(owner, name, getattr(self, name), low=0.0, low_open=True)
        check_real(owner, "cruise_climb", self.cruise_climb, low=0.0)
        check_real(owner, "separation_radius", self.separation_radius, low=0.0)
        check_real(owner, "separation_speed", self.separation_speed, low=0.0)
        check_real(owner, "residual_deadband", self.residual_deadband, low=0.0, high=1.0,
                   high_open=True)
        check_real(owner, "residual_cost", self.residual_cost, low=0.0)
        check_instance(owner, "consensus", self.consensus, ConsensusGains).validate()
        return self

    def to_json(self) -> dict:
        """Every field as a JSON-friendly dict (``consensus`` as a dict of gains)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data) -> ShiftSettings:
        """Validated settings from a dict of fields (defaults where absent, ``consensus``
        a dict of ConsensusGains fields); ValueError naming an unknown or bad field."""
        if not isinstance(data, Mapping):
            raise ValueError(f"ShiftSettings: expected a JSON object of fields, got {data!r}")
        data = dict(data)
        for owner, known, fields in (("ShiftSettings", cls, data),
                                     ("ShiftSettings.consensus", ConsensusGains,
                                      data.get("consensus", {}))):
            if not isinstance(fields, Mapping):
                raise ValueError(f"{owner}: expected a JSON object of fields, got {fields!r}")
            unknown = set(fields) - {f.name for f in dataclasses.fields(known)}
            if unknown:
                raise ValueError(f"unknown {owner} fields: {sorted(unknown)}")
        if "consensus" in data:
            data["consensus"] = ConsensusGains(**dict(data["consensus"]))
        return cls(**data).validate()


def flight_time(displacement: np.ndarray, formation_velocity: np.ndarray,
                max_speed: float) -> np.ndarray:
    """Least time (s) to fly a horizontal displacement (..., 2) m relative to a formation
    moving at ``formation_velocity`` (2,) m/s with world speed <= ``max_speed`` m/s
    (no acceleration limit); 0 for a zero displacement, inf if unreachable."""
    d = np.asarray(displacement, dtype=float)
    w = np.asarray(formation_velocity, dtype=float)
    a = np.einsum("...k,...k->...", d, d)
    b = 2.0 * d @ w
    c = float(w @ w) - max_speed ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = (-b + np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))) / (2 * a)  # 1 / time
        time = np.where(a > 1e-12, 1.0 / rate, 0.0)
    return np.where(np.isfinite(time) & (time >= 0), time, np.inf)


def _relative_speed_limit(direction: np.ndarray, w: np.ndarray, max_speed: float) -> np.ndarray:
    """Largest s (m/s) with |s * direction + w| <= max_speed for unit directions (..., 2)."""
    b = direction @ w
    return np.maximum(-b + np.sqrt(np.maximum(b * b - float(w @ w) + max_speed ** 2, 0.0)), 0.0)


class ShiftLayer:
    """Maps learned actions (B, N, 4) to env actions (B, N, 3); module docstring."""

    action_dim = 4

    def __init__(self, config: EnvConfig, settings: ShiftSettings | None = None):
        if config.action_mode != "acceleration":
            raise ValueError("the shift layer needs the env's 'acceleration' action mode")
        self.config = config
        self.settings = (settings or ShiftSettings()).validate()
        self.action_space = spaces.Box(-1.0, 1.0, (self.action_dim,), np.float32)
        offsets = topology.slot_offsets(config.rows, config.cols, config.spacing)
        self.offsets = np.column_stack([offsets, np.zeros(len(offsets))])
        self.neighbours = topology.grid_neighbours(config.rows, config.cols)  # (S, 4)
        self.limits = np.array(config.accel_limits)
        self.drag = np.array(config.quad.linear_drag)
        self.w = np.asarray(config.formation_velocity, dtype=float)
        self.max_speed = float(config.max_speed) if config.max_speed else 8.0
        self.num_features = len(SHIFT_FEATURES)

    # ------------------------------------------------------------ who may act
    def surplus(self, geo: Geometry) -> np.ndarray:
        """Alive UAVs whose slot left the target shape, (B, N) bool."""
        return geo.alive & ~np.take_along_axis(geo.target, geo.slot_of, axis=1)

    def candidates(self, geo: Geometry) -> dict[str, np.ndarray]:
        """Per UAV: eligible (B, N) bool, the vacancy it considers (B, N) slot or -1, the
        matched surplus UAV (B, N) or -1, and flight times (B, N) s: that surplus UAV to
        the vacancy and to the UAV's own slot, and the shift itself."""
        B, N = geo.alive.shape
        S = geo.target.shape[1]
        bidx = np.arange(B)[:, None, None]
        own = geo.slot_of
        attached = geo.alive & np.take_along_axis(geo.target, own, axis=1)
        vacant = geo.target & (geo.owner < 0)  # (B, S)
        nbr = self.neighbours[own]  # (B, N, 4)
        ok = (nbr >= 0) & attached[..., None]
        nbr0 = np.where(ok, nbr, 0)
        ok &= vacant[bidx, nbr0]
        matched = np.full((B, S), -1, dtype=np.int64)  # surplus UAV matched to each slot
        b, i = np.nonzero(geo.assigned >= 0)
        matched[b, geo.assigned[b, i]] = i
        surplus_of = matched[bidx, nbr0]  # (B, N, 4)
        has_surplus = ok & (surplus_of >= 0)
        spos = geo.pos[bidx, np.maximum(surplus_of, 0), :2]  # (B, N, 4, 2)
        vac_xy = geo.slot_world[bidx, nbr0, :2]
        own_xy = np.take_along_axis(geo.slot_world, own[..., None], axis=1)[..., :2]
        t_vac = flight_time(vac_xy - spos, self.w, self.max_speed)
        t_own = flight_time(own_xy[:, :, None, :] - spos, self.w, self.max_speed)
        t_shift = flight_time(vac_xy - geo.pos[:, :, None, :2], self.w, self.max_speed)
        saving = np.where(has_surplus, t_vac - t_own, 0.0)
        score = np.where(ok, saving - t_shift, -np.inf)
        k = np.argmax(score, axis=-1)[..., None]
        eligible = ok.any(axis=-1)
        pick = lambda a: np.take_along_axis(a, k, axis=-1)[..., 0]  # noqa: E731
        has = pick(has_surplus)
        return {"eligible": eligible,
                "vacancy": np.where(eligible, pick(nbr0), -1),
                "surplus": np.where(eligible & has, pick(surplus_of), -1),
                "t_vacancy": np.where(eligible & has, pick(t_vac), 0.0),
                "t_own": np.where(eligible & has, pick(t_own), 0.0),
                "t_shift": np.where(eligible, pick(t_shift), 0.0)}

    def shifting(self, geo: Geometry, shift: np.ndarray, cand: dict | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Which UAVs shift now (B, N) bool and into which slot (B, N), from the shift
        component (B, N): eligible and above the threshold or committed, one per vacancy."""
        cand = self.candidates(geo) if cand is None else cand
        eligible, vacancy = cand["eligible"], cand["vacancy"]
        committed = eligible & (geo.slot_distance_xy > self.settings.commit_radius)
        wants = eligible & ((shift > self.settings.shift_threshold) | committed)
        B, N = geo.alive.shape
        S = geo.target.shape[1]
        # one shifter per vacancy: committed first, then the largest shift, lowest index
        score = np.where(committed, 10.0, np.clip(shift, -1, 1)) - 1e-6 * np.arange(N)
        score = np.where(wants, score, -np.inf)
        flat = (np.arange(B)[:, None] * S + np.maximum(vacancy, 0)).ravel()
        best = np.full(B * S, -np.inf)
        np.maximum.at(best, flat, score.ravel())
        winner = wants & (score == best[flat].reshape(B, N))
        return winner, np.where(winner, vacancy, -1)

    def passive(self, geo: Geometry, cand: dict | None = None) -> np.ndarray:
        """UAVs whose action has no effect now (attached, not eligible), (B, N) bool
        (``cand``: :meth:`candidates` of ``geo``, if already computed)."""
        cand = self.candidates(geo) if cand is None else cand
        return geo.alive & ~self.surplus(geo) & ~cand["eligible"]

    # ------------------------------------------------------------ observation
    def features(self, geo: Geometry, cand: dict | None = None) -> np.ndarray:
        """Extra observation features (B, N, len(SHIFT_FEATURES)) float32 (names there)."""
        cand = self.candidates(geo) if cand is None else cand
        sp = self.config.spacing
        B, N = geo.alive.shape
        out = np.zeros((B, N, self.num_features))
        surplus = self.surplus(geo)
        out[..., 0] = surplus
        out[..., 1] = cand["eligible"]
        vac = np.maximum(cand["vacancy"], 0)
        gap = np.take_along_axis(geo.slot_world, vac[..., None], axis=1)[..., :2] - geo.pos[..., :2]
        out[..., 2:4] = np.where(cand["eligible"][..., None], gap / sp, 0.0)
        out[..., 4] = cand["t_vacancy"] / TIME_SCALE
        out[..., 5] = cand["t_own"] / TIME_SCALE
        out[..., 6] = cand["t_shift"] / TIME_SCALE
        has = surplus & (geo.assigned >= 0)
        tgt = np.take_along_axis(geo.slot_world, np.maximum(geo.assigned, 0)[..., None],
                                 axis=1)[..., :2]
        t_me = flight_time(tgt - geo.pos[..., :2], self.w, self.max_speed)
        out[..., 7] = np.where(has, t_me, 0.0) / TIME_SCALE
        out[~geo.alive] = 0.0
        return np.clip(out, -10.0, 10.0).astype(np.float32)

    # ------------------------------------------------------------ actions
    def guidance(self, geo: Geometry, goal: np.ndarray) -> np.ndarray:
        """Desired world velocity (B, N, 3) m/s flying each UAV to slot ``goal`` (B, N)
        (-1: hold the formation velocity), time-optimal under the speed limit."""
        st = self.settings
        g = np.maximum(goal, 0)
        tgt = np.take_along_axis(geo.slot_world, g[..., None], axis=1)  # (B, N, 3)
        d = tgt[..., :2] - geo.pos[..., :2]
        dist = np.linalg.norm(d, axis=-1)
        unit = d / np.maximum(dist, 1e-9)[..., None]
        speed = np.minimum.reduce([_relative_speed_limit(unit, self.w, self.max_speed),
                                   np.sqrt(2 * st.brake_accel * dist),
                                   st.approach_gain * dist])
        desired = np.zeros(geo.pos.shape)
        desired[..., :2] = self.w + speed[..., None] * unit
        climb = np.where(dist > st.climb_distance * self.config.spacing, st.cruise_climb, 0.0)
        dz = tgt[..., 2] + climb - geo.pos[..., 2]
        desired[..., 2] = np.clip(2.0 * dz, -st.climb_speed, st.climb_speed)
        hold = goal < 0
        desired[hold, :2] = self.w
        desired[hold, 2] = np.clip(2.0 * (self.config.altitude - geo.pos[hold, 2]),
                                   -st.climb_speed, st.climb_speed)
        return desired

    def separation(self, geo: Geometry) -> np.ndarray:
        """Push-off velocity (B, N, 3) m/s away from every other alive UAV closer than
        ``separation_radius``: ``separation_speed`` at contact, falling linearly to 0."""
        st = self.settings
        if st.separation_radius == 0 or st.separation_speed == 0:
            return np.zeros(geo.pos.shape)
        diff = geo.pos[..., :, None, :] - geo.pos[..., None, :, :]  # (B, N, N, 3): i - j
        dist = np.linalg.norm(diff, axis=-1)
        n = geo.alive.shape[-1]
        others = geo.alive[..., :, None] & geo.alive[..., None, :] & ~np.eye(n, dtype=bool)
        weight = np.where(others, np.clip(1.0 - dist / st.separation_radius, 0.0, 1.0), 0.0)
        away = diff / np.maximum(dist, 1e-9)[..., None]
        return st.separation_speed * np.einsum("...ij,...ijk->...ik", weight, away)

    def __call__(self, geo: Geometry, learned: np.ndarray, cand: dict | None = None
                 ) -> np.ndarray:
        """Env actions (B, N, 3) in [-1, 1] from a geometry view and learned actions
        (B, N, 4) (or one swarm's view and (N, 4); ``cand`` then unused)."""
        if geo.alive.ndim == 1:
            return self(geo.batched(), np.asarray(learned)[None])[0]
        cfg, st = self.config, self.settings
        learned = np.clip(np.asarray(learned, dtype=float), -1.0, 1.0)
        if learned.shape[-1] != self.action_dim:
            raise ValueError(f"learned actions must have {self.action_dim} components, "
                             f"got shape {learned.shape}")
        surplus = self.surplus(geo)
        shifting, into = self.shifting(geo, learned[..., 3], cand)
        guided = surplus | shifting
        attached = geo.alive & ~guided
        adjacency = member_links(geo.adjacency, attached)  # the sim's links, attached UAVs
        base = consensus_acceleration(geo.pos, geo.vel, self.offsets[geo.slot_of],
                                      topology.laplacian(adjacency), self.w, cfg.altitude,
                                      st.consensus, self.drag) / self.limits
        goal = np.where(shifting, into, np.where(surplus, geo.assigned, -1))
        desired = self.guidance(geo, goal)
        desired += np.where(surplus[..., None], st.residual_speed * self.residual(learned), 0.0)
        desired += np.where(guided[..., None], self.separation(geo), 0.0)
        accel = (desired - geo.vel) / st.velocity_tau + self.drag * geo.vel
        out = np.where(guided[..., None], accel / self.limits, base)
        out[~geo.alive] = 0.0
        return np.clip(out, -1.0, 1.0)

    def residual(self, learned: np.ndarray) -> np.ndarray:
        """The effective velocity residual (..., 3) in [-1, 1] of learned actions (..., 4):
        each component clipped, zero within ``residual_deadband`` of 0, and rescaled
        beyond it, ``sign(u) (|u| - deadband) / (1 - deadband)``."""
        u = np.clip(np.asarray(learned, dtype=float)[..., :3], -1.0, 1.0)
        band = self.settings.residual_deadband
        return np.sign(u) * np.maximum(np.abs(u) - band, 0.0) / (1.0 - band)

    def penalty(self, geo: Geometry, learned: np.ndarray) -> np.ndarray:
        """Reward cost (B, N) of the learned actions (B, N, 4) on ``geo``: ``residual_cost``
        times the squared effective residual of each surplus UAV, 0 for everyone else; the
        envs subtract it from the step's reward, so a deviation from the guidance has to
        pay."""
        r = self.residual(learned)
        cost = self.settings.residual_cost * np.einsum("...k,...k->...", r, r)
        return np.where(self.surplus(geo), cost, 0.0)

    def observe(self, geo: Geometry, obs: np.ndarray, cand: dict | None = None) -> np.ndarray:
        """Env observations (B, N, D) with the shift features appended, (B, N, D + K)."""
        return np.concatenate([obs, self.features(geo, cand)], axis=-1).astype(np.float32)


class ScriptedShiftPolicy:
    """Rule policy through the shift layer: guidance alone for surplus UAVs, and an
    eligible UAV shifts when the flight-time estimate says it pays: the matched surplus
    UAV's saving exceeds the shift's transit time by ``margin`` s. ``shifts=False`` never
    shifts (guidance alone)."""

    def __init__(self, config: EnvConfig, settings: ShiftSettings | None = None,
                 margin: float = 0.0, shifts: bool = True):
        self.layer = ShiftLayer(config, settings)
        self.margin, self.shifts = float(margin), bool(shifts)

    def reset(self, seed: int | None = None) -> None:
        """Stateless; nothing to reset."""

    def learned_actions(self, geo: Geometry) -> np.ndarray:
        """Layer actions (B, N, 4) for a batched geometry: zero residual, rule shift."""
        return self._rule(self.layer.candidates(geo), geo.alive.shape)

    def _rule(self, cand: dict, shape: tuple[int, int]) -> np.ndarray:
        """Layer actions (B, N, 4) from the layer's candidates: the shift rule alone."""
        gain = cand["t_vacancy"] - cand["t_own"] - cand["t_shift"] - self.margin
        pays = cand["eligible"] & (cand["surplus"] >= 0) & (gain > 0) & self.shifts
        out = np.zeros(shape + (4,))
        out[..., 3] = np.where(pays, 1.0, -1.0)
        return out

    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Env actions for the env's live agents."""
        agents = list(env.agents)
        if not agents:
            return {}
        base = env.unwrapped
        geo = base.geometry.batched()
        cand = self.layer.candidates(geo)
        out = self.layer(geo, self._rule(cand, geo.alive.shape), cand)[0]
        index = agent_indices(env, agents)
        return {a: out[k] for a, k in zip(agents, index)}


__all__ = ["SHIFT_FEATURES", "ScriptedShiftPolicy", "ShiftLayer", "ShiftSettings",
           "flight_time"]
