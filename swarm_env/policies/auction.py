"""A consensus-based auction of holes to repair UAVs, each UAV keeping its own claim table.

The single-assignment variant of the consensus-based bundle algorithm (CBBA, Choi, Brunet
and How 2009; its one-task form CBAA): every UAV i keeps a table over the slots s of the
best *claim* it knows for each hole: ``eta[i, s]`` (s, the arrival time the claimant
promised), ``winner[i, s]`` (the claimant, -1: none) and ``stamp[i, s]`` (s, when the
claimant last asserted it). A free repair candidate bids its own arrival time on every
hole it believes open and claims the one it reaches first among those where it beats the
claim it knows; the tables travel over the links and are merged slot by slot; a claimant
that finds a better claim on its hole has lost it and bids again. Earlier arrival wins
(ties: the lower UAV number), so the bids are comparable across UAVs and times without a
clock other than the mission's.

Conflict rules (:func:`merge`, :func:`admissible`, :func:`drop_superseded`), all from the
receiving UAV's own beliefs:

- a claim for a slot the receiver does not believe a hole is dropped (the hole was filled,
  or left the believed target);
- a claim by a UAV the receiver believes dead (it owns no slot in its knowledge table) is
  dropped, so a struck claimant's hole reopens as soon as the news arrives;
- a claim by the receiver itself counts only if it holds that claim now (its own state is
  the truth about itself);
- two claims by the same claimant: the newer stamp wins (a claimant re-asserts its one
  claim every step; an older claim elsewhere is *superseded*); claims not re-asserted for
  ``timeout`` s expire.

Batch-first over the UAV axis N (and any leading axes); no loop over UAVs.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Claims(NamedTuple):
    """The claim tables of N UAVs over S slots (module docstring), each (..., N, S)."""

    eta: np.ndarray  # s, promised arrival time; inf: no claim
    winner: np.ndarray  # int, the claimant; -1: no claim
    stamp: np.ndarray  # s, when the claimant last asserted it; -inf: no claim


def empty_claims(shape: tuple[int, ...]) -> Claims:
    """Claim tables of ``shape`` (..., N, S) with no claim anywhere."""
    return Claims(np.full(shape, np.inf), np.full(shape, -1, dtype=np.int64),
                  np.full(shape, -np.inf))


def where(mask: np.ndarray, a: Claims, b: Claims) -> Claims:
    """``a`` where ``mask`` (..., N, S) else ``b``, field by field."""
    return Claims(*(np.where(mask, x, y) for x, y in zip(a, b)))


def keep(claims: Claims, valid: np.ndarray) -> Claims:
    """The claims where ``valid`` (..., N, S) bool, no claim elsewhere."""
    return where(valid, claims, empty_claims(valid.shape))


def beats(eta_a: np.ndarray, winner_a: np.ndarray, eta_b: np.ndarray,
          winner_b: np.ndarray) -> np.ndarray:
    """Whether claim a is better than claim b: a exists and b does not, or a arrives
    earlier, or as early by a lower UAV number."""
    return (winner_a >= 0) & ((winner_b < 0) | (eta_a < eta_b)
                              | ((eta_a == eta_b) & (winner_a < winner_b)))


def merge(own: Claims, incoming: Claims) -> Claims:
    """Slot-by-slot merge of an incoming table into the own one: the same claimant's newer
    stamp, else the better claim (:func:`beats`); ties keep the own claim."""
    same = (own.winner == incoming.winner) & (own.winner >= 0)
    take = np.where(same, incoming.stamp > own.stamp,
                    beats(incoming.eta, incoming.winner, own.eta, own.winner))
    return where(take, incoming, own)


def believed_alive(known_owner: np.ndarray) -> np.ndarray:
    """(..., N, N) bool: UAV i believes UAV w alive, i.e. w owns a slot in i's knowledge
    table ``known_owner`` (..., N, S)."""
    n = known_owner.shape[-2]
    return (known_owner[..., :, :, None] == np.arange(n)).any(axis=-2)


def admissible(claims: Claims, holes: np.ndarray, alive: np.ndarray, own_claim: np.ndarray,
               now: float, timeout: float) -> np.ndarray:
    """Which claims (..., N, S) receiver i may keep (module docstring): a claim on a slot
    i believes a hole (``holes`` (..., N, S)), by a UAV i believes alive (``alive``
    (..., N, N), :func:`believed_alive`), asserted at most ``timeout`` s before ``now``,
    and, if by i itself, the slot i claims now (``own_claim`` (..., N), -1: none)."""
    w = claims.winner
    n, s = w.shape[-2:]
    known = np.take_along_axis(alive, np.maximum(w, 0), axis=-1)
    ok = (w >= 0) & holes & known & (now - claims.stamp <= timeout)
    mine = w == np.arange(n)[:, None]
    return ok & (~mine | (np.asarray(own_claim)[..., None] == np.arange(s)))


def drop_superseded(claims: Claims) -> Claims:
    """Keep, per receiver and claimant, only the claims with the claimant's newest stamp
    in that table (a claimant holds one claim at a time)."""
    w = claims.winner
    n = w.shape[-2]
    stamps = np.where(w[..., :, :, None] == np.arange(n), claims.stamp[..., None], -np.inf)
    newest = stamps.max(axis=-2)  # (..., N receivers, N claimants)
    mine = np.take_along_axis(newest, np.maximum(w, 0), axis=-1)
    return keep(claims, (w >= 0) & (claims.stamp >= mine))


def gather(tables: Claims, senders: np.ndarray) -> Claims:
    """The rows of ``tables`` (N, S) of the UAVs ``senders`` (N,) (-1: an empty row)."""
    rows = keep(Claims(*(f[np.maximum(senders, 0)] for f in tables)),
                np.broadcast_to((senders >= 0)[:, None], tables.eta.shape))
    return rows


def claim_table(claims: Claims, claim: np.ndarray, eta: np.ndarray, now: float) -> Claims:
    """The tables with each claimant's own claim written in its row: UAV i claims slot
    ``claim[i]`` (-1: none) arriving at ``eta[i]`` s, asserted at ``now`` s."""
    n, s = claims.eta.shape[-2:]
    own = claim[:, None] == np.arange(s)
    mine = Claims(np.broadcast_to(eta[:, None], (n, s)),
                  np.broadcast_to(np.arange(n)[:, None], (n, s)), np.full((n, s), now))
    return where(own, mine, claims)


__all__ = ["Claims", "admissible", "beats", "believed_alive", "claim_table",
           "drop_superseded", "empty_claims", "gather", "keep", "merge", "where"]
