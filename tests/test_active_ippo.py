"""ActiveIppo (swarm_env.training.benchmarl.algorithms): IPPO updating on the active repair
roles' steps only (``active_only``; off in the recipe). Checked here: the packed batch
holds exactly the active steps, each network gives a packed step what it gave it in its
own slot (so the loss terms of the active steps are unchanged), an epoch is one pass over
them, models that mix agents or steps are refused, and off it is BenchMARL's IPPO."""

import dataclasses

import pytest
import torch

pytest.importorskip("benchmarl")

import swarm_env.benchmarl as sb  # noqa: E402
from swarm_env.benchmarking.marl import Stepper  # noqa: E402
from swarm_env.training.benchmarl.algorithms import ActiveIppoConfig, pack_active  # noqa: E402
from swarm_env.training.benchmarl.benchmark import (  # noqa: E402
    BenchmarkSettings,
    algorithm_config,
    experiment_config,
    make_task,
    model_config,
)

GROUP = "repair"


def _experiment(tmp_path, model=None, **fields):
    """A small IPPO experiment on repair_three with ``fields`` set on its algorithm config;
    ``model``: the actor's model config (default the recipe's MLP, also the critic's)."""
    from benchmarl.experiment import Experiment

    torch.manual_seed(0)
    settings = BenchmarkSettings.tuned(task="repair_three", algorithms=("ippo",), seeds=(0,),
                                       frames=1_200, frames_per_batch=600, n_envs=6,
                                       minibatch_size=200, epochs=2, curve_points=1).validate()
    config = dataclasses.replace(algorithm_config("ippo", settings), **fields)
    cfg = experiment_config(settings, tmp_path)
    cfg.loggers, cfg.checkpoint_interval = [], 0
    mlp = model_config(settings)
    return Experiment(task=make_task(settings), algorithm_config=config,
                      model_config=model or mlp, critic_model_config=mlp, seed=0, config=cfg)


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    """An ActiveIppo experiment on repair_three and one collected batch (idle roles in it)."""
    experiment = _experiment(tmp_path_factory.mktemp("active"), active_only=True)
    stepper = Stepper(experiment)
    batch = stepper.collect().detach()
    yield experiment, batch.exclude(*experiment._get_excluded_keys(GROUP))
    stepper.close()


def test_it_is_off_unless_asked_for():
    # the recipe's IPPO and BenchMARL's own ippo.yaml (the first round's) leave it off
    algorithm, _, _ = sb.tuned_configs("ippo")
    assert isinstance(algorithm, ActiveIppoConfig) and not algorithm.active_only
    assert "active_only" not in BenchmarkSettings.tuned().algorithm_fields["ippo"]
    assert ActiveIppoConfig.get_from_yaml().active_only is False
    assert algorithm_config("ippo", BenchmarkSettings()).active_only is False


def test_the_packed_batch_holds_exactly_the_active_steps_in_order():
    k, steps = 4, 5
    mask = torch.rand(3, steps, k) < 0.4
    mask[0, 0, 0] = True
    ident = torch.arange(3 * steps * k, dtype=torch.float32).reshape(3, steps, k, 1)
    group = {"mask": mask, "observation": ident}
    from tensordict import TensorDict

    batch = TensorDict({GROUP: TensorDict(group, batch_size=[3, steps, k]),
                        "next": {GROUP: TensorDict({"reward": ident * 2},
                                                   batch_size=[3, steps, k])}},
                       batch_size=[3, steps])
    packed = pack_active(batch, GROUP)
    n_active = int(mask.sum())
    rows = -(-n_active // k)
    assert packed.batch_size == torch.Size([rows])
    flat = packed.get((GROUP, "observation")).reshape(-1)
    assert flat[:n_active].tolist() == ident[mask].reshape(-1).tolist()
    assert not packed.get((GROUP, "mask")).reshape(-1)[n_active:].any()  # filled with idle
    # a step keeps its own next entries
    assert torch.equal(packed.get(("next", GROUP, "reward")), 2 * packed.get((GROUP,
                                                                             "observation")))


def test_a_packed_step_gets_the_values_and_log_probs_it_got_in_its_slot(collected):
    experiment, batch = collected
    algorithm, loss = experiment.algorithm, experiment.losses[GROUP]
    mask = batch.get((GROUP, "mask"))
    assert 0 < mask.float().mean() < 1, "the batch should have active and idle roles"
    whole = _benchmarl_process(algorithm, batch.clone())
    packed = algorithm.process_batch(GROUP, batch.clone())
    n_active = int(mask.sum())

    def first(values):  # the packed rows' first n_active steps, flat
        return values.reshape(-1)[:n_active]

    for key in ("advantage", "value_target", "log_prob"):  # GAE ran on the whole batch
        assert torch.equal(first(packed.get((GROUP, key))), whole.get((GROUP, key))[mask]
                           .reshape(-1)), key
    # the loss's networks on the packed rows: each step as in its own slot
    with torch.no_grad():
        values_packed = loss.critic_network(packed.clone()).get((GROUP, "state_value"))
        values_whole = loss.critic_network(whole.clone()).get((GROUP, "state_value"))
        dist_packed = loss.actor_network.get_dist(packed.clone())
        dist_whole = loss.actor_network.get_dist(whole.clone())
    assert torch.allclose(first(values_packed), values_whole[mask].reshape(-1), atol=1e-6)
    action = (GROUP, "action")
    assert torch.allclose(first(dist_packed.log_prob(packed.get(action))),
                          dist_whole.log_prob(whole.get(action))[mask].reshape(-1), atol=1e-5)


def _benchmarl_process(algorithm, batch):
    """BenchMARL's IPPO process_batch (GAE on the whole batch), bypassing the packing."""
    from benchmarl.algorithms import Ippo

    return Ippo.process_batch(algorithm, GROUP, batch)


def test_an_epoch_is_one_pass_over_the_packed_steps(collected):
    experiment, batch = collected
    packed = experiment.algorithm.process_batch(GROUP, batch.clone())
    buffer = experiment.replay_buffers[GROUP]
    buffer.extend(packed.reshape(-1))
    minibatches = -(-600 // 200)
    assert len(buffer) == packed.batch_size[0]  # nothing of an earlier batch left
    seen = torch.cat([buffer.sample().get((GROUP, "observation")) for _ in range(minibatches)])
    assert seen.shape[0] == packed.batch_size[0]
    key = lambda t: sorted(map(tuple, t.reshape(-1, t.shape[-1]).tolist()))  # noqa: E731
    assert key(seen) == key(packed.get((GROUP, "observation")))


def test_a_batch_without_an_active_step_is_kept_whole_and_sampled_as_benchmarl_does(
        collected):
    experiment, batch = collected
    experiment.algorithm.process_batch(GROUP, batch.clone())  # packs: smaller minibatches
    idle = batch.clone()
    idle.set((GROUP, "mask"), torch.zeros_like(idle.get((GROUP, "mask"))))
    out = experiment.algorithm.process_batch(GROUP, idle)
    assert out.batch_size == batch.batch_size
    assert experiment.replay_buffers[GROUP].batch_size == 200  # the recipe's minibatch


def test_separate_networks_per_agent_are_refused(tmp_path):
    with pytest.raises(ValueError, match="share_param_critic"):
        _experiment(tmp_path, active_only=True, share_param_critic=False)


def test_off_it_is_benchmarls_ippo(tmp_path, collected):
    experiment = _experiment(tmp_path)
    _, batch = collected
    out = experiment.algorithm.process_batch(GROUP, batch.clone())
    assert out.batch_size == batch.batch_size
    assert dataclasses.asdict(algorithm_config("ippo", BenchmarkSettings())).keys() >= {
        "active_only"}


def test_models_that_mix_agents_or_steps_are_refused(tmp_path):
    from benchmarl.models import GnnConfig, GruConfig, MlpConfig, SequenceModelConfig

    # a GNN's config, never built (its torch_geometric is not a dependency): the check
    # comes before any model is
    gnn = GnnConfig.__new__(GnnConfig)
    for model in (GruConfig.get_from_yaml(), SequenceModelConfig(
            model_configs=[gnn, MlpConfig.get_from_yaml()], intermediate_sizes=[16])):
        with pytest.raises(ValueError, match="one agent's step at a time"):
            _experiment(tmp_path, model=model, active_only=True)
