"""Observations, global state and reward terms of the torch backend, on tensors.

Each function mirrors the reference function it names (:mod:`swarm_env.sim.observation`,
:mod:`swarm_env.sim.reward`) with the same formulas in the same order; the layouts come
from the same tables (``OBSERVATION_LAYOUT``, ``STATE_*_LAYOUT``), so a layout change
there reaches this backend too (the blocks are concatenated in table order, and a table
entry this module does not know raises). ``g`` is a
:class:`~swarm_env.sim.geometry.Geometry` of tensors with a leading swarm axis.
"""

from __future__ import annotations

import torch

from swarm_env.sim.backends.torch.geometry import gather_rows
from swarm_env.sim.backends.torch.ops import repair_potential
from swarm_env.sim.observation import (
    OBSERVATION_LAYOUT,
    ORIGIN_SCALE,
    STATE_GLOBAL_LAYOUT,
    STATE_UAV_LAYOUT,
    VELOCITY_SCALE,
)
from swarm_env.sim.reward import REWARD_TERMS

Tensor = torch.Tensor
_NEIGHBOUR_NAMES = ("+x", "-x", "+y", "-y")


def _concatenate(blocks: dict[str, Tensor], layout, shape) -> Tensor:
    """The blocks (..., size) in the order of a layout table, concatenated."""
    missing = [name for name, *_ in layout if name not in blocks]
    if missing:
        raise RuntimeError(f"torch backend: no formula for the layout entries {missing}")
    return torch.cat([blocks[name].expand(*shape, size) for name, size, _ in layout], dim=-1)


def build_observations(g, rank_fraction: Tensor, neighbours: Tensor,
                       formation_velocity: Tensor, spacing: float, obs_clip: float) -> Tensor:
    """``observation.build_observations``: (B, N, OBS_DIM) float32."""
    pos, vel, alive = g.pos, g.vel, g.alive
    B, N = alive.shape
    dtype = pos.dtype
    slot = g.slot_of
    fv = torch.cat([formation_velocity, formation_velocity.new_zeros(1)])
    blocks = {
        "slot_error": (pos - gather_rows(g.slot_world, slot)) / spacing,
        "velocity_error": (vel - fv) / VELOCITY_SCALE,
        "attitude": g.att,
        "angular_rate": g.rate / VELOCITY_SCALE,
    }
    for k, name in enumerate(_NEIGHBOUR_NAMES):
        nbr_slot = neighbours[slot, k]  # (B, N)
        j = torch.where(nbr_slot >= 0, torch.gather(g.owner, 1, nbr_slot.clamp_min(0)), -1)
        jj = j.clamp_min(0)
        present = (j >= 0) & torch.gather(g.adjacency, 2, jj[..., None])[..., 0]
        p = present[..., None]
        blocks[f"neighbour_{name}"] = torch.cat([
            p.to(dtype),
            torch.where(p, (gather_rows(pos, jj) - pos) / spacing, 0.0),
            torch.where(p, (gather_rows(vel, jj) - vel) / VELOCITY_SCALE, 0.0)], dim=-1)

    holes = g.holes
    hx, hy, hz = (g.slot_world[:, None, :, k] - pos[:, :, None, k] for k in range(3))
    d2 = torch.where(holes[:, None, :], hx * hx + hy * hy + hz * hz, torch.inf)  # (B, N, S)
    nearest = d2.argmin(-1)
    any_hole = holes.any(-1)[:, None, None]
    hole_vec = gather_rows(g.slot_world, nearest) - pos
    blocks["nearest_hole"] = torch.cat([any_hole.to(dtype).expand(B, N, 1),
                                        torch.where(any_hole, hole_vec / spacing, 0.0)], -1)
    has = (g.assigned >= 0)[..., None]
    to_assigned = gather_rows(g.slot_world, g.assigned.clamp_min(0)) - pos
    blocks["assigned_hole"] = torch.cat([has.to(dtype),
                                         torch.where(has, to_assigned / spacing, 0.0)], -1)
    n_target = g.target.sum(-1).clamp_min(1).to(dtype)
    blocks["hole_fraction"] = (holes.sum(-1).to(dtype) / n_target)[:, None, None]
    blocks["in_target"] = torch.gather(g.target, 1, slot)[..., None].to(dtype)
    blocks["trailing_rank"] = rank_fraction[slot][..., None]
    blocks["cut_vertex"] = g.cut[..., None].to(dtype)
    blocks["formation_velocity"] = (formation_velocity / VELOCITY_SCALE).expand(B, N, 2)
    blocks["alive_fraction"] = (alive.sum(-1).to(dtype) / N)[:, None, None]
    obs = _concatenate(blocks, OBSERVATION_LAYOUT, (B, N))
    return torch.clamp(obs, -obs_clip, obs_clip).to(torch.float32)


def build_state(g, formation_velocity: Tensor, offsets: Tensor, spacing: float,
                altitude: float, horizon: float) -> Tensor:
    """``observation.build_state``: global state (B, state_dim) float32."""
    alive = g.alive
    B, N = alive.shape
    dtype = g.pos.dtype
    rel = torch.cat([g.pos[..., :2] - g.origin[:, None, :], g.pos[..., 2:] - altitude], -1)
    per = _concatenate({
        "alive": alive[..., None].to(dtype),
        "position": rel / spacing,
        "velocity": g.vel / VELOCITY_SCALE,
        "attitude": g.att,
        "angular_rate": g.rate / VELOCITY_SCALE,
        "slot_offset": offsets[g.slot_of] / spacing}, STATE_UAV_LAYOUT, (B, N))
    glob = _concatenate({
        "time": (g.time / horizon)[:, None].to(dtype),
        "origin": g.origin / ORIGIN_SCALE,
        "formation_velocity": (formation_velocity / VELOCITY_SCALE)[None],
        "coverage": g.coverage[:, None],
        "connected": g.connected[:, None].to(dtype),
        "alive_fraction": (alive.sum(-1).to(dtype) / N)[:, None]}, STATE_GLOBAL_LAYOUT, (B,))
    return torch.cat([per.reshape(B, -1), g.target.to(dtype), g.holes.to(dtype), glob],
                     dim=-1).to(torch.float32)


def assigned_distance(g, assigned: Tensor) -> Tensor:
    """``reward.assigned_distance``: distance (m) to the slot ``assigned`` gives, 0 if -1."""
    gap = gather_rows(g.slot_world, assigned.clamp_min(0)) - g.pos
    dist = torch.sqrt(gap[..., 0] * gap[..., 0] + gap[..., 1] * gap[..., 1]
                      + gap[..., 2] * gap[..., 2])
    return torch.where(assigned >= 0, dist, 0.0)


def repair_progress(before: Tensor, assigned: Tensor, g_after, spacing: float,
                    fill_radius: float) -> tuple[Tensor, Tensor]:
    """``reward.repair_progress``: Phi(before) - Phi(after) and the potential left,
    Phi(after) - Phi(now), 0 where unassigned."""
    phi_after = repair_potential(assigned_distance(g_after, assigned), spacing, fill_radius)
    gain = repair_potential(before, spacing, fill_radius) - phi_after
    now = g_after.assigned
    phi_now = repair_potential(assigned_distance(g_after, now), spacing, fill_radius)
    left = phi_after - torch.where(now >= 0, phi_now, 0.0)
    has = assigned >= 0
    return torch.where(has, gain, 0.0), torch.where(has, left, 0.0)


def reward_terms(g, actions: Tensor, weights, spacing: float, receives: Tensor,
                 progress: Tensor, left: Tensor) -> tuple[Tensor, Tensor]:
    """``reward.reward_terms``: the weighted terms (T, B, N) and their sum (B, N)."""
    dtype = g.pos.dtype
    n_target = g.target.sum(-1).clamp_min(1).to(dtype)
    in_target = torch.gather(g.target, 1, g.slot_of)
    zero = torch.zeros((), dtype=dtype, device=actions.device)
    raw = {
        "coverage": g.coverage[:, None],
        "holes": -(g.holes.sum(-1).to(dtype) / n_target)[:, None],
        "formation": -torch.where(in_target, torch.clamp_max(g.slot_distance / spacing, 1.0),
                                  zero),
        "collision": -g.near_count.to(dtype),
        "connectivity": -(~g.connected).to(dtype)[:, None],
        "effort": -(actions * actions).sum(-1),
        "repair": progress,
        "unfilled": -(g.alive & (~in_target | torch.gather(g.holes, 1, g.slot_of))).to(dtype),
        "rematch": left,
    }
    terms = torch.stack([getattr(weights, name) * torch.where(receives, raw[name], zero)
                         for name in REWARD_TERMS])
    total = 0
    for term in terms:  # the reference's sum(terms.values()): term by term, in order
        total = total + term
    return terms, total


__all__ = ["assigned_distance", "build_observations", "build_state", "repair_progress",
           "reward_terms"]
