"""IPPO whose update sees only the active agents' steps: :class:`ActiveIppo`.

BenchMARL has no agent mask (its issue 94): every agent's step of a batch enters the loss
of every epoch. In the repair ladder's tasks most of them are idle repair roles (zero
observation, zero reward, ``done``, their actions ignored; :mod:`swarm_env.envs.roles`):
62-65 % of a batch's role-steps under an untrained policy. :class:`ActiveIppo` is
BenchMARL's IPPO with one change in ``process_batch``: it computes the advantages (GAE) on
the whole batch as BenchMARL does, then keeps the steps whose agent was active
(``(group, "mask")`` True at the observation), packs them K to a row (K = the group's
number of agents) and sets the minibatch size so that an epoch is one pass over them in
the recipe's number of minibatches: the same optimiser steps per batch, each on the active
steps alone.

Why that is exact for IPPO with shared actor and critic parameters and models that read
one agent's step at a time (MLP, deepsets over the agent's own messages; checked: no GNN
over the agents, no recurrent model): each network sees one agent's observation at a
time, so which slot of a row a step lands in does not matter, and an idle step is never
bootstrapped from (a role is ``terminated`` on the step its holder changes, and done while
idle), so dropping it changes no active step's advantage. What changes: the idle steps'
terms leave the loss's means (their advantage is ``-V(0)``, their value target 0). Not
for MAPPO: its critic reads the whole team's observations in their slots (and in the
ladder every frame has an active role, so there are no whole frames to drop either).

``active_only=False`` (the default, as BenchMARL's own ``ippo.yaml`` has no such field) is
BenchMARL's IPPO unchanged, and the repair ladder's recipe leaves it so: with it on, the
update is about 2.2x faster but the learning is not the same (docs/benchmark.md: on 5
training seeds of ``repair_suite`` the deterministic policies collided about 6x as often
and three of the five left far more strikes unrestored). Each step's loss terms are
exact; the optimiser's path is not (its gradients are means over other sets of steps), and
why that path learns worse is not established here. The hydra schema is
``swarm_ippo_config`` (``conf/algorithm/ippo.yaml`` of :mod:`swarm_env.benchmarl`):
``algorithm.active_only=true`` turns it on.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from benchmarl.algorithms import Ippo, IppoConfig
from benchmarl.algorithms.common import AlgorithmConfig
from benchmarl.models import GnnConfig
from tensordict import TensorDict, TensorDictBase


def pack_active(batch: TensorDictBase, group: str) -> TensorDictBase:
    """The group's steps of ``batch`` (batch dims, then K agents) whose agent was active,
    K to a row, as a TensorDict of batch size (ceil(active / K),) holding ``group`` and
    ``("next", group)``; the last row is filled up with idle steps. KeyError when the group
    has no ``mask``."""
    data = TensorDict({group: batch.get(group), "next": {group: batch.get(("next", group))}},
                      batch_size=batch.get(group).batch_size)
    k = data.batch_size[-1]
    flat = data.reshape(-1)
    active = flat.get((group, "mask")).reshape(-1)
    rows = -(-int(active.sum()) // k)
    # active steps first, in collection order; then idle ones to fill the last row
    order = torch.argsort((~active).to(torch.int8), stable=True)[:rows * k]
    packed = flat[order].reshape(rows, k)
    return TensorDict({group: packed.get(group), "next": {group: packed.get(("next", group))}},
                      batch_size=[rows])


class ActiveIppo(Ippo):
    """BenchMARL's IPPO trained on the active agents' steps only (module doc)."""

    def __init__(self, active_only: bool, **kwargs):
        super().__init__(**kwargs)
        self.active_only = active_only
        if not active_only:
            return
        for name, shared in (("share_policy_params (experiment)",
                              self.experiment_config.share_policy_params),
                             ("share_param_critic", self.share_param_critic)):
            if not shared:
                raise ValueError(f"active_only=True needs {name} = true: with one network "
                                 "per agent a step's slot in a packed row would pick the "
                                 "wrong network")
        parts = [part for config in (self.model_config, self.critic_model_config)
                 for part in getattr(config, "model_configs", [config])]
        if self.has_rnn or any(isinstance(part, GnnConfig) for part in parts):
            raise ValueError("active_only=True needs models that read one agent's step at "
                             "a time: a recurrent model runs through the dropped steps and "
                             "a GNN over the group's agents would mix the steps of a row")

    def process_batch(self, group: str, batch: TensorDictBase) -> TensorDictBase:
        """BenchMARL's GAE on the whole batch, then (``active_only``) the active steps
        packed (:func:`pack_active`) and the group's minibatch size set to one pass per
        epoch over them; a batch without an active step is kept whole."""
        batch = super().process_batch(group, batch)
        if not self.active_only:
            return batch
        if (group, "mask") not in batch.keys(True):
            raise KeyError(f"active_only=True needs the observation entry ({group!r}, "
                           "'mask'): which agents act on a step")
        config = self.experiment_config
        minibatch = config.train_minibatch_size(self.on_policy)
        buffer = self.experiment.replay_buffers[group]
        if not batch.get((group, "mask")).any():
            buffer._batch_size = minibatch  # the whole batch, sampled as BenchMARL does
            return batch
        packed = pack_active(batch, group)
        # an on-policy buffer holds one batch: empty it so no row of the last one stays,
        # and sample a pass over the packed rows in the recipe's number of minibatches
        minibatches = -(-config.train_batch_size(self.on_policy) // minibatch)
        buffer.empty()
        buffer._batch_size = -(-packed.batch_size[0] // minibatches)
        return packed


@dataclass
class ActiveIppoConfig(IppoConfig):
    """:class:`IppoConfig` with ``active_only`` (:class:`ActiveIppo`)."""

    active_only: bool = False

    @staticmethod
    def associated_class():
        return ActiveIppo

    @classmethod
    def get_from_yaml(cls, path: str | None = None):
        """BenchMARL's ``ippo.yaml`` (or the file at ``path``); ``active_only`` False
        unless the file sets it."""
        if path is None:
            return cls(**AlgorithmConfig._load_from_yaml("ippo"))
        return super().get_from_yaml(path)


__all__ = ["ActiveIppo", "ActiveIppoConfig", "pack_active"]
