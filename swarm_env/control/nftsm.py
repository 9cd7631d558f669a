"""Non-singular fast terminal sliding mode (NFTSM) trajectory tracking, eq. 17-18.

Per channel, with tracking error ``e = x - x_d`` (m) and its rate::

    H = e + (1/alpha) sig(e)^(d/b) + (1/beta) sig(e')^(p/q)                      (eq. 17)
    a = Gamma v / m + x_d'' - (D + eta) sat(H / Delta) - k sig(H)^(r/u)
        - (beta q / p) sig(e')^(2 - p/q) (1 + d / (alpha b) |e|^(d/b - 1))        (eq. 18)

``sig(x)^r = |x|^r sign(x)`` keeps the sign of every fractional power (plain ``x**r`` on a
negative float is NaN). Reading notes (docs/design.md, section 4): eq. 17 prints ``1/p^h`` for the
last coefficient, which contradicts eq. 18 and the proof, so it is ``1/beta`` (beta = 1
anyway); eq. 18 prints the ``k H^(r/u)`` reaching term in the z channel only, but the paper
states all channels use the same law, and without it x/y keep a metre-scale error, so every
channel gets it. The returned acceleration is the thrust-plus-gravity acceleration the env's
``acceleration`` action expects (eq. 18's ``+ g`` is the env's job).

Behaviour worth knowing: metre-scale errors vanish in a few seconds, but inside the eq. 32
boundary layer with e' near 0 the law is weak (the ``sig(e')^(2 - p/q)`` term balances the
robust term at a few mm/s), so the last decimetre decays slowly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_env.validation import PlainFields, check_int, check_real, fail


@dataclass(frozen=True)
class NFTSMGains(PlainFields):
    """Table 2 gains of eq. 17-18 (the same for x, y and z)."""

    alpha: float = 5.0
    beta: float = 1.0
    p: int = 5
    q: int = 3
    d: int = 7
    b: int = 3
    r: int = 11
    u: int = 5
    k: float = 1.0
    robust: float = 0.2  # D^u + eta_(1..3) = 0.1 + 0.1
    sat_width: float = 0.3  # boundary layer Delta of eq. 32

    def validate(self) -> NFTSMGains:
        """Check the paper's conditions: positive odd p, q, d, b, r, u; 1 < p/q < 2;
        d/b >= p/q; r/u >= 1; alpha, beta, k, sat_width > 0; robust >= 0."""
        owner = "NFTSMGains"
        for name in ("p", "q", "d", "b", "r", "u"):
            value = check_int(owner, name, getattr(self, name))
            if value < 1 or value % 2 == 0:
                fail(owner, name, "a positive odd integer", value)
        if not 1 < self.p / self.q < 2:
            fail(owner, "p/q", "in (1, 2)", f"{self.p}/{self.q}")
        if self.d / self.b < self.p / self.q:
            fail(owner, "d/b", f">= p/q ({self.p}/{self.q})", f"{self.d}/{self.b}")
        if self.r / self.u < 1:
            fail(owner, "r/u", ">= 1", f"{self.r}/{self.u}")
        for name in ("alpha", "beta", "k", "sat_width"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        check_real(owner, "robust", self.robust, low=0)
        return self


def sig(x: np.ndarray, power: float) -> np.ndarray:
    """Sign-preserving power |x|^power sign(x), finite for negative x."""
    x = np.asarray(x, dtype=float)
    return np.sign(x) * np.abs(x) ** power


def sliding_surface(e: np.ndarray, e_dot: np.ndarray, gains: NFTSMGains) -> np.ndarray:
    """NFTSM sliding variable H of eq. 17 (m), elementwise."""
    g = gains
    return e + sig(e, g.d / g.b) / g.alpha + sig(e_dot, g.p / g.q) / g.beta


def nftsm_acceleration(e: np.ndarray, e_dot: np.ndarray, ref_acc: np.ndarray,
                       vel: np.ndarray, gains: NFTSMGains,
                       drag: np.ndarray | None = None) -> np.ndarray:
    """Commanded world acceleration (m/s^2) of eq. 18, elementwise over (..., 3).

    ``e``, ``e_dot`` tracking error and rate (m, m/s); ``ref_acc`` the reference
    acceleration x_d''; ``vel`` the UAV velocity for the drag feed-forward ``drag`` (Gamma/m).
    """
    g = gains
    surface = sliding_surface(e, e_dot, g)
    acc = (ref_acc
           - g.robust * np.clip(surface / g.sat_width, -1.0, 1.0)
           - g.k * sig(surface, g.r / g.u)
           - (g.beta * g.q / g.p) * sig(e_dot, 2.0 - g.p / g.q)
           * (1.0 + g.d / (g.alpha * g.b) * np.abs(e) ** (g.d / g.b - 1.0)))
    if drag is not None:
        acc = acc + np.asarray(drag) * vel
    return acc
