"""What the residual and shift layers share: the consensus formation law for the UAVs still
attached to the formation, and a velocity loop for the UAVs that left it.

:class:`FormationLayer` is an :class:`~swarm_env.envs.layers.base.ActionLayer` for the env's
``acceleration`` action mode whose settings carry ``consensus`` gains
(:class:`~swarm_env.control.consensus.ConsensusGains`). Its helpers work on the engine's
geometry arrays ``(B, N, ...)`` in normalised action units (fractions of the acceleration
limits):

- :meth:`~FormationLayer.consensus`: the eq. 13 law over the heard graph among the attached
  UAVs (``heard_links(geo.heard_uav, attached)``, the messages that reached each UAV: a
  link the sim dropped is gone here too), on the heard estimates (``staleness``);
- :meth:`~FormationLayer.velocity_loop`: the acceleration that turns a desired velocity
  into the UAV's own in ``tau`` seconds (first order, drag compensated);
- :meth:`~FormationLayer.surplus`: alive UAVs whose slot left the target shape, as the
  observation mode lets them know it (the sim's truth under ``global``, each UAV's own
  beliefs under ``local``: ``roles.candidates_of``).
"""

from __future__ import annotations

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.control.consensus import consensus_acceleration
from swarm_env.envs.layers.base import ActionLayer, LayerSettings
from swarm_env.envs.roles import candidates_of
from swarm_env.sim import topology
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.links import heard_links, staleness


class FormationLayer(ActionLayer):
    """Base of the layers built on the consensus formation law (module docstring)."""

    def __init__(self, config: EnvConfig, settings: LayerSettings | None = None):
        if isinstance(config, EnvConfig) and config.action_mode != "acceleration":
            raise ValueError(f"{type(self).__name__} needs the env's 'acceleration' action "
                             f"mode, got action_mode={config.action_mode!r}")
        super().__init__(config, settings)
        offsets = topology.slot_offsets(config.rows, config.cols, config.spacing)
        self.offsets = np.column_stack([offsets, np.zeros(len(offsets))])  # (S, 3) m
        self.limits = np.array(config.accel_limits)  # (3,) m/s^2
        self.drag = np.array(config.quad.linear_drag)  # (3,) 1/s
        self.w = np.asarray(config.formation_velocity, dtype=float)  # (2,) m/s
        self._candidates = candidates_of(config)

    def surplus(self, geo: Geometry) -> np.ndarray:
        """Alive UAVs that know their slot left the target shape (the repair candidates,
        by the observation mode: module docstring), (B, N)."""
        return self._candidates(geo)

    def consensus(self, geo: Geometry, attached: np.ndarray) -> np.ndarray:
        """The eq. 13 consensus acceleration (B, N, 3), normalised, over the heard graph
        among the ``attached`` UAVs (B, N) bool, on the heard estimates."""
        links = heard_links(geo.heard_uav, attached)
        stale = staleness(links, geo.heard_uav, geo.heard_pos, geo.heard_vel, geo.heard_age,
                          geo.pos, geo.vel, self.w, self.config.control_dt)
        return consensus_acceleration(geo.pos, geo.vel, self.offsets[geo.slot_of],
                                      topology.laplacian(links), self.w,
                                      self.config.altitude, self.settings.consensus,
                                      self.drag, stale) / self.limits

    def velocity_loop(self, geo: Geometry, desired: np.ndarray, tau: float) -> np.ndarray:
        """Normalised acceleration (B, N, 3) bringing each UAV's velocity to ``desired``
        (B, N, 3) m/s with time constant ``tau`` s, drag compensated:
        ``((desired - v) / tau + drag v) / limits``."""
        return ((desired - geo.vel) / tau + self.drag * geo.vel) / self.limits


__all__ = ["FormationLayer"]
