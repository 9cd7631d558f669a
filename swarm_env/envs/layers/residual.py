"""The residual layer: the consensus formation law plus a learned residual (``residual``,
``residual-detach``).

A learned policy rarely needs to learn how to fly in formation; it needs to learn the
repair. This layer turns a learned action ``u`` into the env's ``acceleration`` action:

- a UAV **attached** to the formation gets the consensus law of eq. 13 plus a bounded
  residual: ``a = consensus + residual_scale * u`` (both in normalised action units);
- a **detached** UAV leaves the consensus graph (as CCC's repair UAVs do) and flies on
  ``u`` alone. Without detaching, the Laplacian pull grows with the distance from the slot
  and soon exceeds any bounded residual (docs/design.md, section 7). With
  ``detached_action="velocity"`` (default) ``u`` is a desired velocity relative to the
  formation, ``detached_speed`` m/s per unit horizontally and ``detached_climb`` m/s
  vertically, realised by a first-order velocity loop (time constant ``velocity_tau``);
  with ``"acceleration"`` it is the env's acceleration action itself. A velocity command
  makes "fly to the hole and stop there" a near-linear function of the observed hole
  vector, which PPO learns far faster than the second-order acceleration problem.

Who is detached: ``detach="auto"`` (the registry's ``residual``) detaches the surplus UAVs
(whose slot left the target shape: the repair candidates) and, if ``detach_radius`` is
set, any UAV farther than that many spacings from its slot; ``detach="action"``
(``residual-detach``) adds a fourth action component, detached when > 0.
``detach_radius`` is off by default: in training it let UAVs that drifted off their slot
leave the consensus for good, since nothing pulled them back. With ``residual_scale = 0``
and ``detach="auto"`` the attached UAVs' actions have no effect: they are *passive*.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarm_env.control.consensus import ConsensusGains
from swarm_env.envs.layers.base import LayerSettings
from swarm_env.envs.layers.formation import FormationLayer
from swarm_env.sim.geometry import Geometry
from swarm_env.validation import check_choice, check_instance, check_real

DETACH_MODES = ("auto", "action")
DETACHED_ACTIONS = ("velocity", "acceleration")


@dataclass(frozen=True)
class ResidualSettings(LayerSettings):
    """How learned actions combine with the consensus law (module docstring)."""

    residual_scale: float = 0.25  # residual range of an attached UAV, fraction of the limits
    detach: str = "auto"  # "auto" or "action"
    detach_radius: float | None = None  # spacings from its slot beyond which UAVs detach
    detached_action: str = "velocity"  # "velocity" or "acceleration"
    detached_speed: float = 8.0  # m/s per unit action, horizontal, relative to the formation
    detached_climb: float = 5.0  # m/s per unit action, vertical
    velocity_tau: float = 0.5  # s, velocity-loop time constant of detached UAVs
    consensus: ConsensusGains = field(default_factory=ConsensusGains)

    def validate(self) -> ResidualSettings:
        """Check the settings; return self."""
        owner = "ResidualSettings"
        check_real(owner, "residual_scale", self.residual_scale, low=0.0, high=1.0)
        check_choice(owner, "detach", self.detach, DETACH_MODES)
        check_real(owner, "detach_radius", self.detach_radius, low=0, low_open=True,
                   optional=True)
        for name in ("detached_speed", "detached_climb", "velocity_tau"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        check_choice(owner, "detached_action", self.detached_action, DETACHED_ACTIONS)
        check_instance(owner, "consensus", self.consensus, ConsensusGains).validate()
        return self


class ResidualLayer(FormationLayer):
    """Maps learned actions (B, N, 3 or 4) to env actions (B, N, 3); module docstring."""

    settings_class = ResidualSettings

    def learned_dim(self) -> int:
        """3 velocity (or acceleration) components, a 4th with ``detach="action"``."""
        return 4 if self.settings.detach == "action" else 3

    def detached(self, geo: Geometry, learned: np.ndarray) -> np.ndarray:
        """Which UAVs fly on the learned action alone, (B, N) bool."""
        if self.settings.detach == "action":
            return geo.alive & (learned[..., 3] > 0)
        detached = ~np.take_along_axis(geo.target, geo.slot_of, axis=1)
        if self.settings.detach_radius is not None:
            detached |= geo.slot_distance > self.settings.detach_radius * self.config.spacing
        return geo.alive & detached

    def passive(self, geo: Geometry, cand=None) -> np.ndarray:
        """The attached UAVs when their residual is off (``residual_scale`` 0, ``detach``
        auto), else nobody, (B, N) bool."""
        st = self.settings
        if st.residual_scale != 0.0 or st.detach != "auto":
            return np.zeros(geo.alive.shape, dtype=bool)
        return geo.alive & ~self.detached(geo, np.zeros(geo.alive.shape + (3,)))

    def map_actions(self, geo: Geometry, learned: np.ndarray, cand=None) -> np.ndarray:
        """Consensus plus residual for attached UAVs, the learned command for detached ones."""
        detached = self.detached(geo, learned)
        base = self.consensus(geo, geo.alive & ~detached)
        return np.where(detached[..., None], self._detached_command(geo, learned[..., :3]),
                        base + self.settings.residual_scale * learned[..., :3])

    def _detached_command(self, geo: Geometry, u: np.ndarray) -> np.ndarray:
        """Normalised acceleration of detached UAVs from their learned actions (B, N, 3)."""
        st = self.settings
        if st.detached_action == "acceleration":
            return u
        desired = np.empty_like(u)
        desired[..., :2] = self.w + st.detached_speed * u[..., :2]
        desired[..., 2] = st.detached_climb * u[..., 2]
        return self.velocity_loop(geo, desired, st.velocity_tau)


__all__ = ["DETACHED_ACTIONS", "DETACH_MODES", "ResidualLayer", "ResidualSettings"]
