"""The paper's continuous coverage control (CCC) as a policy over the env's public interface.

Every control step the policy reads ``env.state()`` (decoded with the env's documented
layout) and the sim's communication links (``env.unwrapped.geometry.adjacency``, the rule of
:mod:`swarm_env.sim.links`) and returns ``acceleration`` actions for the live agents:

1. UAVs in formation follow the consensus law of eq. 13 over the Laplacian of the heard
   graph, on the heard estimates (``geometry.heard_*``: the messages that reached each
   UAV, the sim's links and states on perfect links; repairing UAVs are taken out of the
   graph while they fly).
2. When a target slot is *vacant* (its owner was struck), the surplus UAVs on the trailing
   edge are assigned to the vacant slots minimising the longest repair time (eq. 14-15),
   never taking a UAV whose departure would disconnect the formation (if some surplus
   UAVs are cut vertices, the others go first and the rest is planned once the topology
   has changed), each with a
   parabolic leap of a distinct height (eq. 16), lowered for short flights so the climb
   rate at take-off stays within ``v_max``.
3. A repairing UAV tracks its plan with the NFTSM law of eq. 17-18; the env's attitude loop
   (eq. 19-21) realises the commanded acceleration. On arrival the env hands it the hole's
   slot and links (topology reconstruction) and it rejoins the consensus.
4. **Overload** (more vacancies than ``max_local_repairs``, no surplus UAV free to leave,
   or a split graph): the formation is re-planned as the env's target shape with ``n`` alive
   UAVs and every UAV reassigned to it with ``linear_sum_assignment`` (minimum total repair time);
   the UAVs that change slot fly minimum-time plans with distinct leaps.
5. **No intercept** (e.g. the formation outruns ``v_max``): the planner says so in
   ``events`` (and a warning) and falls back to consensus reassignment, which moves the
   surplus UAV's formation offset E_d to the hole without a speed bound.

Only ``env.config`` (the arguments the user built the env with), ``env.state()`` and the
geometry's links and heard messages are used, so a learned policy can get exactly the same
information. The planner is centralised (it reads the whole state): the oracle a
distributed repair is measured against.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from swarm_env.config import EnvConfig
from swarm_env.control.consensus import ConsensusGains
from swarm_env.control.nftsm import NFTSMGains
from swarm_env.control.repair import (
    NoInterceptError,
    RepairPlan,
    assign_repairs,
    intercept_time,
    plan_repair,
)
from swarm_env.policies.tracking import TrackingPolicy
from swarm_env.sim import topology
from swarm_env.sim.links import member_links
from swarm_env.validation import PlainFields, check_bool, check_instance, check_int, check_real


@dataclass(frozen=True)
class CCCSettings(PlainFields):
    """Planner settings of the CCC policy (paper Section IV values)."""

    v_max: float = 8.0  # m/s, the repair UAVs' maximum speed
    leap_height: float = 20.0  # m, peak of the repair leap (eq. 16)
    leap_step: float = 5.0  # m, extra leap height per additional simultaneous repair
    max_local_repairs: int = 4  # vacancies repaired locally; more is an overload
    repair: bool = True  # False: the consensus formation law alone ("no repair" baseline)
    consensus: ConsensusGains = field(default_factory=ConsensusGains)
    nftsm: NFTSMGains = field(default_factory=NFTSMGains)

    def validate(self) -> CCCSettings:
        """Check the settings and the nested gains; return self."""
        owner = "CCCSettings"
        for name in ("v_max", "leap_height"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        check_real(owner, "leap_step", self.leap_step, low=0)
        check_int(owner, "max_local_repairs", self.max_local_repairs, low=1)
        check_bool(owner, "repair", self.repair)
        check_instance(owner, "consensus", self.consensus, ConsensusGains).validate()
        check_instance(owner, "nftsm", self.nftsm, NFTSMGains).validate()
        return self


SETTLED_POSITION = 0.25  # m, a repair UAV this close to its new slot ...
SETTLED_SPEED = 0.25  # m/s, ... and this slow relative to it rejoins the consensus


class CCCPolicy(TrackingPolicy):
    """Consensus + NFTSM continuous coverage control (see the module docstring).

    Build it from the env's config (``CCCPolicy(env.config)``, or ``CCCPolicy.for_env``),
    call :meth:`reset` at every episode start and :meth:`act` (or ``policy(env.state(),
    env.unwrapped.geometry.adjacency)``) every step (the protocol of
    :mod:`swarm_env.policies.base`). ``plans`` holds the active repairs, ``history`` every
    plan made, ``events`` what the planner decided and why.
    """

    def __init__(self, config: EnvConfig, settings: CCCSettings | None = None):
        self.settings = (settings or CCCSettings()).validate()
        self._init_tracking(config, self.settings.consensus, self.settings.nftsm)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget plans and history (call at every episode start; CCC is deterministic, so
        ``seed`` is not used)."""
        self.plans: dict[int, RepairPlan] = {}
        self.history: list[RepairPlan] = []
        self.events: list[dict] = []
        self.arrived: dict[int, float] = {}  # index in history -> arrival time (s)
        self._reassigned: dict[int, int] = {}  # no-intercept fallback: uav -> slot E_d
        self._overload = False
        self._warned = False

    # ------------------------------------------------------------------ acting
    def __call__(self, state: np.ndarray, links: np.ndarray, heard=None) -> np.ndarray:
        """Normalised actions (N, 3) for every UAV (zero rows for dead ones) from a state
        and the sim's communication links (N, N) bool (``env.unwrapped.geometry.adjacency``),
        which the planner reads; ``heard``: the swarm's geometry, whose heard graph the
        consensus flies on (None: the links)."""
        s, t = self._decode(state)
        links = np.asarray(links, dtype=bool)
        self._update_plans(t, s)
        self._plan_vacancies(t, s, links)
        goal = s["slot"].copy()
        for uav, target_slot in self._reassigned.items():
            goal[uav] = target_slot
        tracked = np.array(list(self.plans), dtype=int)
        refs = np.zeros((3, tracked.size, 3))
        for k, plan in enumerate(self.plans.values()):
            refs[:, k] = plan.reference(t)
            if t > plan.t_start + plan.duration:  # ride on the actual slot after arrival
                refs[0, k] = self._slot_world(s, plan.slot)
        return self.tracker.actions(s, links, goal, tracked, *refs, heard=heard)

    def _slot_world(self, s: dict, slot: int | np.ndarray) -> np.ndarray:
        """World position(s) (m) of slot(s) in the current formation frame."""
        out = self.offsets[slot].copy()
        out[..., :2] += s["origin"]
        out[..., 2] = self.config.altitude
        return out

    # ---------------------------------------------------------------- planning
    def _log(self, t: float, kind: str, **details) -> None:
        self.events.append({"time": t, "event": kind, **details})

    def _update_plans(self, t: float, s: dict) -> None:
        """Retire plans whose UAV was struck, or arrived and settled on its new slot.

        Arrival is the env handing the UAV the slot (topology reconstruction); the UAV
        keeps tracking the slot with NFTSM until it has braked the leap's descent
        (within ``SETTLED_POSITION`` and ``SETTLED_SPEED``), then rejoins the consensus.
        """
        alive, slot = s["alive"], s["slot"]
        for uav, plan in list(self.plans.items()):
            if not alive[uav]:
                del self.plans[uav]
                self._log(t, "repair_uav_struck", uav=f"uav_{uav + 1}", slot=plan.slot + 1)
                continue
            if slot[uav] != plan.slot:
                continue
            k = self.history.index(plan)
            if k not in self.arrived:
                self.arrived[k] = t
                self._log(t, "arrived", uav=f"uav_{uav + 1}", slot=plan.slot + 1,
                          flight_time=t - plan.t_start, planned_t_b=plan.duration)
            error = np.linalg.norm(s["position"][uav] - self._slot_world(s, plan.slot))
            speed = np.hypot(*(s["velocity"][uav, :2] - s["formation_velocity"]))
            if error < SETTLED_POSITION and speed < SETTLED_SPEED and \
                    abs(s["velocity"][uav, 2]) < SETTLED_SPEED:
                del self.plans[uav]
                self._log(t, "rejoined_formation", uav=f"uav_{uav + 1}", slot=plan.slot + 1)
        self._reassigned = {u: k for u, k in self._reassigned.items()
                            if alive[u] and slot[u] != k}
        if not self.plans:
            self._overload = False

    def _plan_vacancies(self, t: float, s: dict, links: np.ndarray) -> None:
        if not self.settings.repair:
            return
        alive, slot, target = s["alive"], s["slot"], s["target"]
        n = self.config.num_uavs
        owner = np.full(n, -1)
        owner[slot[alive]] = np.flatnonzero(alive)
        vacant = target & (owner < 0)
        planned = {p.slot for p in self.plans.values()}
        need = np.array([k for k in np.flatnonzero(vacant) if k not in planned], dtype=int)
        if need.size == 0:
            return
        self._log(t, "vacancies", slots=(need + 1).tolist())
        if self._overload or need.size + len(self.plans) > self.settings.max_local_repairs:
            self._plan_overload(t, s, reason="more vacancies than max_local_repairs"
                                if not self._overload else "new strike during overload")
            return
        moving = np.zeros(n, dtype=bool)
        moving[list(self.plans)] = True
        nodes = alive & ~moving
        adjacency = member_links(links, nodes)  # the sim's links without the repair UAVs
        if not topology.is_connected(adjacency, nodes):
            self._plan_overload(t, s, reason="the communication graph is split")
            return
        surplus = nodes & ~target[slot]
        cut = topology.cut_vertices(adjacency, nodes)
        candidates = np.flatnonzero(surplus & ~cut)
        if candidates.size == 0:
            self._plan_overload(t, s, reason="no surplus UAV can leave without splitting "
                                             "the graph")
            return
        if candidates.size < need.size:
            # repair what we can now; the rest is planned once the topology has changed
            self._log(t, "partial_repair", candidates=(candidates + 1).tolist(),
                      reason="other surplus UAVs are cut vertices")
        base = self.settings.leap_height + self.settings.leap_step * len(self.plans)
        try:
            plans = assign_repairs(candidates, s["position"][candidates], need,
                                   self._slot_world(s, need), s["formation_velocity"], t,
                                   self.settings.v_max, base, self.settings.leap_step,
                                   max_climb_rate=self.settings.v_max)
        except NoInterceptError as exc:
            self._no_intercept(t, str(exc), candidates, need)
            return
        for plan in plans:
            self._start(plan)
        self._log(t, "repair", plans=[p.to_dict() for p in plans])

    def _start(self, plan: RepairPlan) -> None:
        self.plans[plan.uav] = plan
        self.history.append(plan)

    def _no_intercept(self, t, message, candidates, need) -> None:
        """Fallback when no intercept exists: move the formation offsets instead."""
        self._log(t, "no_intercept", message=message,
                  fallback="consensus reassignment of the surplus UAVs")
        if not self._warned:
            warnings.warn(f"CCC: {message}; falling back to consensus reassignment",
                          RuntimeWarning, stacklevel=3)
            self._warned = True
        for uav, hole in zip(candidates[:need.size], need):
            self._reassigned[int(uav)] = int(hole)

    def _plan_overload(self, t: float, s: dict, reason: str) -> None:
        """Re-plan the formation as the target shape and reassign every UAV to it.

        ``linear_sum_assignment`` over all alive UAVs and target slots minimises the total
        minimum repair time (intercept times at v_max, zero for staying), which fills the
        vacancies with direct flights rather than chains of shifts; every UAV that changes
        slot flies its minimum-time plan, leaps spread over [h, 1.5 h].
        """
        alive, pos, vf = s["alive"], s["position"], s["formation_velocity"]
        uavs = np.flatnonzero(alive)
        slots = np.flatnonzero(s["target"])
        world = self._slot_world(s, slots)
        times = intercept_time(world[None, :, :2] - pos[uavs, None, :2], vf, self.settings.v_max)
        on_slot = s["slot"][uavs, None] == slots[None, :]
        cost = np.where(on_slot, 0.0, np.where(np.isfinite(times), times, 1e9))
        rows, cols = linear_sum_assignment(cost)
        self.plans.clear()
        self._reassigned.clear()
        self._overload = True
        movers = [(uavs[r], slots[c], world[c], times[r, c]) for r, c in zip(rows, cols)
                  if not on_slot[r, c]]
        self._log(t, "overload", reason=reason, movers=len(movers))
        unreachable = [m for m in movers if not np.isfinite(m[3])]
        if unreachable:
            self._no_intercept(t, "overload moves cannot all intercept their slots",
                               np.array([m[0] for m in unreachable]),
                               np.array([m[1] for m in unreachable]))
            movers = [m for m in movers if np.isfinite(m[3])]
        movers.sort(key=lambda m: m[3])
        spread = np.linspace(1.0, 1.5, len(movers)) if len(movers) > 1 else np.ones(1)
        plans = [plan_repair(u, k, t, pos[u], w, vf, self.settings.v_max,
                             self.settings.leap_height * h, max_climb_rate=self.settings.v_max)
                 for (u, k, w, _), h in zip(movers, spread)]
        for plan in plans:
            self._start(plan)
        self._log(t, "overload_plans", plans=[p.to_dict() for p in plans])


class NoRepairPolicy(CCCPolicy):
    """The consensus formation law alone: it never sends a UAV into a hole (a baseline)."""

    def __init__(self, config: EnvConfig, settings: CCCSettings | None = None):
        settings = settings or CCCSettings()
        super().__init__(config, CCCSettings(**{**vars(settings), "repair": False}))


class RandomPolicy:
    """Uniform random actions in [-1, 1] for every live agent, from a seeded generator."""

    def __init__(self, config: EnvConfig, seed: int | None = None):
        self.config = config
        self.seed = seed
        self.act_dim = 3 if config.action_mode == "acceleration" else 4
        self.reset()

    @classmethod
    def for_env(cls, env, seed: int | None = None) -> RandomPolicy:
        """A random policy for a swarm_env env."""
        return cls(env.unwrapped.config, seed)

    def reset(self, seed: int | None = None) -> None:
        """Restart the generator from ``seed`` (the episode's), else from the policy's own."""
        self.rng = np.random.default_rng(self.seed if seed is None else seed)

    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Random actions for the env's live agents."""
        return {a: self.rng.uniform(-1.0, 1.0, self.act_dim) for a in env.agents}
