"""A scripted local rule: every believed-surplus UAV flies straight to its own matched hole.

:class:`LocalScriptedPolicy` (policy ``local-scripted``) is the simplest decentralised
repair: each UAV runs the greedy surplus-to-hole matching on its *own* knowledge table
(:func:`swarm_env.sim.knowledge.own_hole`, the rule of the sim's global ``assigned`` on
beliefs) and, when it is given a hole, flies CCC's straight intercept with a leap to it
(:mod:`swarm_env.policies.belief_repair`); everyone else holds the consensus. No message
beyond the knowledge tables: when two UAVs' beliefs differ they may fly to the same hole,
and the one that does not get it re-targets once it learns the hole is filled. The
baseline the auction of ``distributed-ccc`` is measured against.
"""

from __future__ import annotations

import numpy as np

from swarm_env.policies.belief_repair import BeliefRepairPolicy
from swarm_env.sim.knowledge import own_hole


class LocalScriptedPolicy(BeliefRepairPolicy):
    """Flies each believed-surplus UAV to the hole its own local matching gives it."""

    name = "local-scripted"

    def _assign(self, now, g, owner, holes, candidate, going, plan_world) -> np.ndarray:
        """The own matched hole of every alive UAV that is a candidate or flies one (N,)."""
        matched = own_hole(owner, np.asarray(g.slot_of), self.rank,
                           self.offsets[:, :2])
        return np.where(candidate | (going >= 0), matched, -1)


__all__ = ["LocalScriptedPolicy"]
