"""Distributed CCC: the paper's consensus + NFTSM, the repair assignment agreed over the links.

The centralised :class:`~swarm_env.policies.ccc.CCCPolicy` (policy ``ccc``) plans every
repair from the whole state: it is the *oracle*. :class:`DistributedCCCPolicy` (policy
``distributed-ccc``) flies the same way (:mod:`swarm_env.policies.belief_repair`: eq. 13
over the heard graph, eq. 15-16 flights, NFTSM eq. 17-18), but who repairs which hole is
agreed by a consensus-based auction (:mod:`swarm_env.policies.auction`, CBBA's
single-assignment form) that uses only each UAV's local information:

- UAV i believes a hole open from its relayed knowledge table (``known_owner``), and is a
  candidate when its own slot is outside its believed target shape;
- a free candidate bids its arrival time (eq. 15's intercept at ``v_max``) on its believed
  holes and claims the earliest one where it beats the claim it knows; it starts flying at
  once and keeps re-asserting its claim every step;
- the claim tables travel **over the same links as the sim's messages**: every step UAV i
  merges, for each grid direction, the table of the UAV it heard there (``heard_uav``) as
  that UAV had it when the message was sent (``heard_age`` steps ago), so the sim's packet
  loss, latency, hold, jamming and partitions apply to the bids exactly as to the states.
  The tables are per-UAV state kept inside the policy (a ring of the last
  ``latency + hold + 1`` steps' tables, what each UAV broadcast then); a UAV's row changes
  only from its own beliefs and the rows of the messages it heard;
- with latency 0 a message arrives within its step, so the exchange repeats within the
  step until no table changes (the knowledge model floods the same way); with latency d
  one exchange per step over the messages sent d steps earlier;
- a claimant that hears a better claim on its hole has lost it: it abandons its flight and
  bids again (from where it is); a claim on a hole a UAV believes filled, or by a UAV it
  believes struck, is dropped.

What the oracle does and this policy does not (measured in docs/communication.md): CCC's
overload re-plan (more than ``max_local_repairs`` holes: a whole-formation assignment
that also moves UAVs inside the target) and its cut-vertex rule need the whole graph; here
only surplus UAVs repair, and each picks by its own arrival time (greedy, not CCC's
bottleneck assignment).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.policies import auction
from swarm_env.policies.belief_repair import BeliefRepairPolicy
from swarm_env.policies.ccc import CCCSettings
from swarm_env.sim import topology
from swarm_env.sim.topology import slot_adjacency
from swarm_env.validation import PlainFields, check_instance, check_real


@dataclass(frozen=True)
class DistributedCCCSettings(PlainFields):
    """Settings of distributed CCC: CCC's flight and gains; the auction's claim timeout
    (a claim not re-asserted for ``claim_timeout`` s plus ``rows + cols`` hops of latency
    expires) and the cut-vertex penalty (CCC's rule that a UAV whose departure splits the
    graph goes last, as a bid penalty judged on the UAV's own beliefs)."""

    ccc: CCCSettings = CCCSettings()
    claim_timeout: float = 5.0  # s
    cut_penalty: float = 30.0  # s added to the bids of a UAV whose departure would split
    # the formation it believes in: others go first, it repairs only if nobody else can

    def validate(self) -> DistributedCCCSettings:
        """Check the settings; return self."""
        owner = "DistributedCCCSettings"
        check_instance(owner, "ccc", self.ccc, CCCSettings).validate()
        check_real(owner, "claim_timeout", self.claim_timeout, low=0, low_open=True)
        check_real(owner, "cut_penalty", self.cut_penalty, low=0)
        return self


class DistributedCCCPolicy(BeliefRepairPolicy):
    """Consensus + NFTSM with the repair assignment agreed by a consensus-based auction
    over the links (module docstring)."""

    name = "distributed-ccc"

    def __init__(self, config: EnvConfig, settings: DistributedCCCSettings | None = None):
        self.auction_settings = (settings or DistributedCCCSettings()).validate()
        comm = config.comm
        self.ring_size = int(comm.latency) + int(comm.hold) + 1
        self.timeout = self.auction_settings.claim_timeout + \
            (config.rows + config.cols) * int(comm.latency) * config.control_dt
        super().__init__(config, self.auction_settings.ccc)

    def reset(self, seed: int | None = None) -> None:
        """Forget flights, claims and the tables in flight."""
        super().reset(seed)
        n = self.config.num_uavs
        self.claims = auction.empty_claims((n, n))
        self.ring = auction.empty_claims((self.ring_size, n, n))
        self.ring_step = np.full(self.ring_size, -1, dtype=np.int64)
        self.priority = np.full(n, np.inf)  # s, the claim's bid (arrival + penalty)
        self.rounds: list[int] = []  # exchange rounds per step (latency 0: to agreement)

    def _assign(self, now, g, owner, holes, candidate, going, plan_world) -> np.ndarray:
        """The auction of the module docstring: the hole each UAV has claimed (N,)."""
        step = int(round(now / self.config.control_dt))
        alive = auction.believed_alive(owner)
        claim = going.copy()
        eta = np.where(claim >= 0, self.priority, np.inf)
        bid = np.where(candidate[:, None] & holes,
                       self.arrival_times(now, np.asarray(g.pos), plan_world), np.inf)
        bidding = candidate & np.isfinite(bid).any(axis=1)
        if bidding.any():
            cut = self._believed_cut(owner, np.asarray(g.slot_of), bidding)
            bid = bid + np.where(cut, self.auction_settings.cut_penalty, 0.0)[:, None]
        senders, ages = np.asarray(g.heard_uav), np.asarray(g.heard_age)
        in_step = bool(np.any((senders >= 0) & (ages == 0)))
        table = self.claims
        rounds = 0
        while True:
            rounds += 1
            before = (table.winner.copy(), claim.copy())
            table = auction.claim_table(table, claim, eta, now)
            table = auction.keep(table, auction.admissible(table, holes, alive, claim, now,
                                                            self.timeout))
            self._send(table, step)
            for d in range(senders.shape[1]):
                heard = self._heard(senders[:, d], ages[:, d], step)
                ok = auction.admissible(heard, holes, alive, claim, now, self.timeout)
                table = auction.merge(table, auction.keep(heard, ok))
            table = auction.drop_superseded(table)
            mine = np.take_along_axis(table.winner, np.maximum(claim, 0)[:, None], 1)[:, 0]
            lost = (claim >= 0) & (mine != np.arange(len(claim)))
            claim[lost], eta[lost] = -1, np.inf
            free = candidate & (claim < 0)
            can = free[:, None] & np.isfinite(bid) & auction.beats(
                bid, np.broadcast_to(np.arange(len(claim))[:, None], bid.shape),
                table.eta, table.winner)
            choice = np.argmin(np.where(can, bid, np.inf), axis=1)
            takes = can.any(axis=1)
            claim[takes] = choice[takes]
            eta[takes] = bid[takes, choice[takes]]
            table = auction.claim_table(table, claim, eta, now)
            settled = np.array_equal(before[0], table.winner) and np.array_equal(before[1],
                                                                                 claim)
            if not in_step or settled or rounds > 2 * len(claim) + 2:
                break
        self._send(table, step)
        self.claims = table
        self.priority = np.where(claim >= 0, eta, np.inf)
        self.rounds.append(rounds)
        return claim

    def _believed_cut(self, known_owner: np.ndarray, slot_of: np.ndarray,
                      rows: np.ndarray) -> np.ndarray:
        """(N,) bool: for the UAVs ``rows`` (on their slots ``slot_of``), whether leaving
        would split the formation they believe in (the grid graph of the slots their table
        believes owned, less the slots of the claimants their claim table lists: those
        are flying)."""
        n = len(rows)
        who = np.flatnonzero(rows)
        owner = known_owner[who]  # (C, S)
        winners = self.claims.winner[who]
        flying = (winners[:, :, None] == np.arange(n)).any(axis=1)  # (C, N)
        nodes = (owner >= 0) & ~np.take_along_axis(flying, np.maximum(owner, 0), axis=1)
        nodes |= np.arange(n)[None, :] == slot_of[who, None]
        without = nodes & (np.arange(n)[None, :] != slot_of[who, None])
        grid = slot_adjacency(self.config.rows, self.config.cols)
        out = np.zeros(n, dtype=bool)
        out[who] = topology.is_connected(grid, nodes) & ~topology.is_connected(grid, without)
        return out

    def _send(self, table: auction.Claims, step: int) -> None:
        """Store the tables every UAV broadcasts at ``step`` (what its messages carry)."""
        k = step % self.ring_size
        for ring, now in zip(self.ring, table):
            ring[k] = now
        self.ring_step[k] = step

    def _heard(self, senders: np.ndarray, ages: np.ndarray, step: int) -> auction.Claims:
        """The tables (N, S) each UAV heard from ``senders`` (N,) (-1: none), as they were
        sent ``ages`` (N,) steps ago."""
        sent = step - ages
        k = sent % self.ring_size
        ok = (senders >= 0) & (self.ring_step[k] == sent)
        j = np.maximum(senders, 0)
        rows = auction.Claims(*(f[k, j] for f in self.ring))
        return auction.keep(rows, np.broadcast_to(ok[:, None], rows.eta.shape))


__all__ = ["DistributedCCCPolicy", "DistributedCCCSettings"]
