"""Consensus formation law of eq. 13 over the 4-connected topology's Laplacian.

Horizontal channels are double integrators::

    u_vx = -a1 (v_x - v0_x) - L v_x - a2 (L x - L E_x)      (same for y with g1, g2)

the vertical channel is first order, a climb-rate command::

    z' = u_z = -b1 (z - z0) - b2 (L z - L E_z)

Through the 6-DOF model the climb-rate command becomes an acceleration with the Table 1
time constant ``tau_z``: ``a_z = (u_z - v_z) / tau_z``. Drag is fed forward (``+ Gamma v / m``,
as eq. 18 does) so the realised acceleration is the law's. Batch-first: ``(..., N, k)``.

Over the heard graph (each UAV's row: the neighbours whose messages it uses; directed) the
law reads the neighbours' *estimates* x_hat, v_hat instead of their states: eq. 13's
``sum_k (v_i - v_hat_k)`` is ``(L v)_i + sum_k (v_k - v_hat_k)``, the Laplacian on the true
states plus a staleness correction (``swarm_env.sim.links.staleness``), exactly 0 when the
estimates are the states (perfect links), so the perfect-link numbers stay the same bits.

**Delay.** A message ``tau`` s old is predicted to the present with the *reference*
velocity (``x_hat = x_k(t - tau) + v0 tau``, ``v_hat = v_k(t - tau)``), not the sender's
own. In the deviations ``e = x - E - v0 t`` the law then reads, per horizontal channel,
``e_i'' = -a1 e_i' - sum_k [e_i' - e_k'(t - tau_ik)] - a2 sum_k [e_i - e_k(t - tau_ik)]``:
own state now, neighbours delayed. Its characteristic matrix is
``P(s) - A(s) (s + a2)`` with ``P = diag(s^2 + (a1 + d_i) s + a2 d_i)`` and A the heard
adjacency with entries ``exp(-s tau_ik)``, of modulus <= 1 for ``Re s >= 0``. With
``a1 = a2`` (Table 2) ``p_i(s) = (s + a1)(s + d_i)`` and ``|s + d_i| > d_i`` for
``Re s >= 0, s != 0``: every row is strictly diagonally dominant, so no root crosses into
the right half plane for *any* delays (Gershgorin; generally when
``a1^2 >= 2 d_max (a2 - a1)``); ``s = 0`` is the formation's free translation. Dead
reckoning with the sender's velocity adds ``a2 tau s`` to the delayed coupling, which
breaks the dominance at low frequency: measured without strikes (seed 10000, no-repair)
it lost the formation from 4 steps of latency on (482 hole-seconds at 5), the reference
prediction keeps it within 0.2-0.8 % of the spacing up to 30 steps. The vertical channel
(first order, no reference climb) uses the heard altitude as sent.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from swarm_env.validation import PlainFields, check_real


@dataclass(frozen=True)
class ConsensusGains(PlainFields):
    """Table 2 gains of eq. 13 and the Table 1 vertical time constant."""

    a1: float = 1.0  # x velocity consensus gain alpha_1
    a2: float = 1.0  # x position consensus gain alpha_2
    g1: float = 1.0  # y velocity gain gamma_1
    g2: float = 1.0  # y position gain gamma_2
    b1: float = 0.05  # altitude gain beta_1
    b2: float = 0.05  # altitude consensus gain beta_2
    tau_z: float = 0.1  # s, climb-rate response time (Table 1 tau_z)

    def validate(self) -> ConsensusGains:
        """Every gain must be a finite number > 0 (eq. 13 needs positive gains)."""
        for f in dataclasses.fields(self):
            check_real("ConsensusGains", f.name, getattr(self, f.name), low=0, low_open=True)
        return self


def consensus_acceleration(pos: np.ndarray, vel: np.ndarray, offsets: np.ndarray,
                           laplacian: np.ndarray, v0: np.ndarray, z0: float,
                           gains: ConsensusGains, drag: np.ndarray | None = None,
                           staleness: tuple[np.ndarray, np.ndarray] | None = None
                           ) -> np.ndarray:
    """Desired world acceleration (..., N, 3) in m/s^2 of eq. 13.

    ``pos``, ``vel`` (..., N, 3) world states; ``offsets`` (..., N, 3) formation offsets
    E_d (z offset 0 for a flat grid); ``laplacian`` (..., N, N) of the current topology
    (row i: i's neighbours; directed rows allowed); ``v0`` (2,) formation velocity (m/s);
    ``z0`` altitude (m); ``drag`` (3,) Gamma/m (1/s) fed forward, or None; ``staleness``
    None or ``(dx, dv)`` (..., N, 3): the sums over each UAV's neighbours of true minus
    estimated position (m) and velocity (m/s), added to ``L (x - E)`` and ``L v`` (module
    docstring).
    """
    lap_v = laplacian @ vel
    lap_e = laplacian @ (pos - offsets)
    if staleness is not None:
        lap_e = lap_e + staleness[0]
        lap_v = lap_v + staleness[1]
    acc = np.empty(np.broadcast_shapes(pos.shape, vel.shape))
    acc[..., 0] = -gains.a1 * (vel[..., 0] - v0[0]) - lap_v[..., 0] - gains.a2 * lap_e[..., 0]
    acc[..., 1] = -gains.g1 * (vel[..., 1] - v0[1]) - lap_v[..., 1] - gains.g2 * lap_e[..., 1]
    climb = -gains.b1 * (pos[..., 2] - z0) - gains.b2 * lap_e[..., 2]
    acc[..., 2] = (climb - vel[..., 2]) / gains.tau_z
    if drag is not None:
        acc += np.asarray(drag) * vel
    return acc
