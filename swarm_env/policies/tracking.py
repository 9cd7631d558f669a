"""The execution layer every planning policy shares: consensus in formation, NFTSM in flight.

UAVs in formation follow the consensus law of eq. 13 over the heard graph among the UAVs
in formation (the messages that reached each UAV: :func:`swarm_env.sim.links.heard_links`,
on the heard estimates; UAVs flying a plan are taken out of the graph); UAVs flying a plan
track their world references with the NFTSM law of eq. 17-18. The result is the env's
normalised ``acceleration`` action.
:class:`~swarm_env.policies.CCCPolicy` and the comparison policies of
:mod:`swarm_env.policies.reconfiguration` both act through it, so they differ only in what
they plan.
"""

from __future__ import annotations

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.control.consensus import ConsensusGains, consensus_acceleration
from swarm_env.control.nftsm import NFTSMGains, nftsm_acceleration
from swarm_env.sim import topology
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.links import heard_links, planned_links, staleness
from swarm_env.sim.observation import decode_state


class FormationTracker:
    """Consensus for UAVs in formation, NFTSM for tracked ones, for an env's ``config``."""

    def __init__(self, config: EnvConfig, consensus: ConsensusGains, nftsm: NFTSMGains):
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        if config.action_mode != "acceleration":
            raise ValueError("the formation tracker drives the env's 'acceleration' action "
                             f"mode (got action_mode={config.action_mode!r})")
        self.config = config
        self.consensus = consensus.validate()
        self.nftsm = nftsm.validate()
        n = config.num_uavs
        self.offsets = np.zeros((n, 3))
        self.offsets[:, :2] = topology.slot_offsets(config.rows, config.cols, config.spacing)
        self.limits = np.array(config.accel_limits)
        self.drag = np.array(config.quad.linear_drag)
        self.agent_index = {f"uav_{k + 1}": k for k in range(n)}

    def actions(self, s: dict, links: np.ndarray, formation_slots: np.ndarray,
                tracked: np.ndarray, ref_pos: np.ndarray, ref_vel: np.ndarray,
                ref_acc: np.ndarray, heard: Geometry | None = None) -> np.ndarray:
        """Normalised actions (N, 3) (zero rows for dead UAVs) from a decoded state ``s``.

        ``links`` (N, N) bool the consensus graph: the sim's communication links
        (``geometry.adjacency``) when ``heard`` is None; else ``heard``, the swarm's
        geometry, gives the heard graph and estimates (its ``heard_*`` fields);
        ``formation_slots`` (N,) the slot whose offset E_d each UAV in formation holds (a
        slot other than its own gives it that slot's links: :func:`links.planned_links`);
        ``tracked`` (K,) indices of the UAVs flying a plan, with world references
        ``ref_pos`` (K, 3) m, ``ref_vel`` (K, 3) m/s and ``ref_acc`` (K, 3) m/s^2.
        """
        cfg = self.config
        alive, pos, vel = s["alive"], s["position"], s["velocity"]
        tracked = np.asarray(tracked, dtype=int)
        in_formation = alive.copy()
        in_formation[tracked] = False
        if heard is not None:
            links = heard_links(heard.heard_uav, alive)
        adjacency = planned_links(links, s["slot"], formation_slots, in_formation, cfg.rows,
                                  cfg.cols, pos, cfg.comm_radius)
        stale = None if heard is None else staleness(
            adjacency, heard.heard_uav, heard.heard_pos, heard.heard_vel, heard.heard_age,
            pos, vel, s["formation_velocity"], cfg.control_dt)
        acc = consensus_acceleration(pos, vel, self.offsets[formation_slots],
                                     topology.laplacian(adjacency), s["formation_velocity"],
                                     cfg.altitude, self.consensus, self.drag, stale)
        if tracked.size:
            acc[tracked] = nftsm_acceleration(pos[tracked] - ref_pos, vel[tracked] - ref_vel,
                                              ref_acc, vel[tracked], self.nftsm, self.drag)
        actions = np.clip(acc / self.limits, -1.0, 1.0)
        actions[~alive] = 0.0
        return actions

    def for_agents(self, actions: np.ndarray, agents) -> dict[str, np.ndarray]:
        """{agent: action} for the env's live ``agents`` from per-UAV actions (N, 3)."""
        return {a: actions[self.agent_index[a]] for a in agents}


class TrackingPolicy:
    """Base of the policies that plan from ``env.state()`` and fly through a tracker.

    Subclasses set up ``self.tracker`` with :meth:`_init_tracking` and implement
    ``reset(seed=None)`` and ``__call__(state, links, heard=None) -> (N, 3)`` actions
    (``links``: the geometry's (N, N) communication links; ``heard``: the swarm's geometry,
    whose heard graph and estimates the consensus then uses); :meth:`act` (the
    policy protocol of :mod:`swarm_env.policies.base`) and :meth:`for_env` come from here.
    """

    def _init_tracking(self, config: EnvConfig, consensus: ConsensusGains,
                       nftsm: NFTSMGains) -> None:
        # checks the config (an EnvConfig in the 'acceleration' action mode)
        self.tracker = FormationTracker(config, consensus, nftsm)
        self.config = config
        self.offsets = self.tracker.offsets
        self.horizon = config.max_cycles * config.control_dt  # s

    @classmethod
    def for_env(cls, env, *args, **kwargs):
        """A policy for a swarm_env Parallel or AEC env (reads ``env.unwrapped.config``)."""
        return cls(env.unwrapped.config, *args, **kwargs)

    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Actions for the env's live agents, planned from ``env.state()`` and the sim's
        communication links ``env.unwrapped.geometry.adjacency``, flown over the heard
        graph of the same geometry (everything these planners read; the per-agent
        observations are not needed)."""
        geo = env.unwrapped.geometry
        return self.tracker.for_agents(self(env.state(), geo.adjacency, heard=geo),
                                       env.agents)

    def _decode(self, state: np.ndarray) -> tuple[dict, float]:
        """The decoded ``state()`` vector and the episode time (s) it was taken at."""
        cfg = self.config
        s = decode_state(state, cfg.rows, cfg.cols, cfg.spacing, cfg.altitude)
        return s, float(s["time"]) * self.horizon
