"""Learning under local information (the ``repair_local`` rung): who may act is what each
UAV has been told, the heard messages reach a graph network as a set, and the benchmark
trains that network and compares it with the distributed CCC (marl extra for TorchRL)."""

import json

import numpy as np
import pytest

from swarm_env.config import make_config
from swarm_env.envs.layers.registry import layer_settings, make_layer
from swarm_env.envs.roles import roles_for, true_candidates
from swarm_env.scenarios import get_scenario
from swarm_env.sim.backends.base import Grid
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.local_observation import LOCAL_OBS_SLICES, split_heard
from swarm_env.sim.observation_modes import believed_candidates
from swarm_env.training.benchmarl.benchmark import SETTINGS_DEFAULTS, BenchmarkSettings
from swarm_env.training.benchmarl.runs import check_settings_key

SEED = 10000


def _delayed_engine():
    """The ``delayed`` scenario (latency 5 steps per hop) on its first held-out seed."""
    config = make_config(**get_scenario("delayed").env_kwargs(SEED))
    engine = SwarmEngine(config, 1)
    engine.reset(seeds=[SEED])
    return engine


def _residual(config):
    return make_layer(config, layer_settings("residual", {"residual_scale": 0.0}))


def test_under_local_information_a_uav_detaches_only_once_the_news_reached_it():
    """The strike makes three trailing UAVs surplus at once (the sim's truth), but with
    5 steps per hop none of them knows it in the step after the strike; the residual layer
    detaches (and a playing policy's roles take) only the UAVs that believe it, each
    within hop count x latency of the strike, and every one of them in the end."""
    engine = _delayed_engine()
    layer, roles = _residual(engine.config), roles_for(engine.config, 1, 36)
    roles.reset(np.arange(1), engine.geometry)
    zero = np.zeros((1, 36, 3))
    while not true_candidates(engine.geometry).any():
        engine.step(layer(engine.geometry, zero))
    truth = true_candidates(engine.geometry)[0]
    assert truth.sum() == 3
    believed = layer.surplus(engine.geometry)[0]
    assert not believed.any()  # the news has not travelled one hop yet
    roles.update(engine.geometry)
    assert (roles.member < 0).all()
    first_known = {}
    for step in range(1, 120):
        engine.step(layer(engine.geometry, zero))
        believed = layer.surplus(engine.geometry)[0]
        assert not (believed & ~true_candidates(engine.geometry)[0]).any()
        for uav in np.flatnonzero(believed):
            first_known.setdefault(int(uav), step)
    assert set(first_known) == set(np.flatnonzero(truth))
    assert min(first_known.values()) >= 5  # at least one hop of 5 steps


def test_under_global_information_the_layer_detaches_by_the_truth():
    config = make_config(strikes=[(0.1, ["uav_15", "uav_22", "uav_9"])])
    engine = SwarmEngine(config, 1)
    engine.reset(seeds=[0])
    layer = _residual(config)
    engine.step(layer(engine.geometry, np.zeros((1, 36, 3))))
    assert (layer.surplus(engine.geometry) == true_candidates(engine.geometry)).all()
    assert layer.surplus(engine.geometry).sum() == 3


def test_split_heard_separates_the_four_messages_and_keeps_everything_else():
    obs = np.arange(2 * 60, dtype=np.float32).reshape(2, 60)  # 57 + 3 appended features
    own, heard = split_heard(obs)
    assert own.shape == (2, 28) and heard.shape == (2, 4, 8)
    assert sorted(np.concatenate([own.ravel(), heard.ravel()])) == sorted(obs.ravel())
    for k, name in enumerate(("+x", "-x", "+y", "-y")):
        assert (heard[:, k] == obs[:, LOCAL_OBS_SLICES[f"heard_{name}"]]).all()


torchrl = pytest.importorskip("torchrl")


def _local_env(**kwargs):
    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    return SwarmTorchRLEnv(2, scenario="jammed", learners="repair", team_size=3,
                           action_layer="residual", layer_settings={"residual_scale": 0.0},
                           seed=0, **kwargs)


def test_neighbour_sets_carry_the_heard_messages_of_each_role():
    """With ``neighbour_sets`` a role's observation and its neighbour set are its UAV's
    local observation split in two; a neighbour whose message did not arrive (inside the
    jamming zone) has flag and message zero; TorchRL's checker passes."""
    import torch
    from torchrl.envs.utils import check_env_specs

    sets, flat = _local_env(neighbour_sets=True), _local_env()
    check_env_specs(sets)
    sets.set_seed(0)  # the checker's rollouts used up episodes: restart the seed list
    a, b = sets.reset(), flat.reset()
    silent = 0
    for _ in range(80):
        action = torch.zeros(2, 3, 3)
        a = sets.step(a.set(("repair", "action"), action))["next"]
        b = flat.step(b.set(("repair", "action"), action))["next"]
        own, heard = split_heard(b["repair", "observation"].numpy())
        assert np.array_equal(a["repair", "observation"].numpy(), own)
        nb = a["repair", "neighbours"].numpy()
        assert np.array_equal(nb, heard)
        unheard = nb[..., 0] == 0
        assert not nb[unheard].any()
        silent += int((unheard & a["repair", "mask"].numpy()[..., None]).sum())
    assert silent > 0  # some role did miss a neighbour's message


def test_neighbour_sets_need_local_information():
    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    with pytest.raises(ValueError, match="neighbour_sets needs observation='local'"):
        SwarmTorchRLEnv(1, neighbour_sets=True)
    with pytest.raises(ValueError, match="neighbour_sets must be True or False"):
        _local_env(neighbour_sets="yes")


def test_a_playing_policy_feeds_a_set_actor_the_split_observation():
    """A TorchRL actor that reads ``neighbours`` gets each acting UAV's heard messages:
    here it flies towards the mean heard neighbour, so a repair UAV's command points at
    its neighbours, and the UAVs that are not detached fly the formation law."""
    import torch
    from tensordict.nn import TensorDictModule

    from swarm_env.evaluation.runner import run_episode
    from swarm_env.policies.torchrl import TorchRLPolicy

    seen = []

    def towards_neighbours(own, heard):
        seen.append((own.shape[-1], tuple(heard.shape[-2:])))
        flag = heard[..., :1]
        return torch.tanh((flag * heard[..., 1:4]).sum(-2))

    module = TensorDictModule(towards_neighbours,
                              in_keys=[("repair", "observation"), ("repair", "neighbours")],
                              out_keys=[("repair", "action")])
    policy = TorchRLPolicy(module, action_layer="residual",
                           layer_settings={"residual_scale": 0.0}, learners="repair",
                           team_size=3)
    kwargs = get_scenario("lossy").env_kwargs(SEED, max_cycles=80)
    run_episode(policy, kwargs, SEED, scenario="lossy")
    assert seen and set(seen) == {(25, (4, 8))}


def test_benchmark_settings_of_the_local_rung_and_old_run_keys(tmp_path):
    """The local rung's recipe trains the graph model and scores it against the
    distributed CCC on the degraded-link scenarios; a run recorded before the ``model``
    field existed still resumes (its model was the MLP), another model is refused."""
    settings = BenchmarkSettings.tuned("repair_local").validate()
    assert settings.model == "graph"
    assert "distributed-ccc" in settings.references
    assert set(settings.scenarios) == {"lossy", "delayed", "jammed", "partitioned"}
    suite = BenchmarkSettings.tuned()
    old = {k: v for k, v in suite.run_key().items() if k != "model"}
    (tmp_path / "settings.json").write_text(json.dumps(old))
    check_settings_key(tmp_path, suite.run_key(), SETTINGS_DEFAULTS)
    graph = BenchmarkSettings.tuned(model="graph")
    with pytest.raises(ValueError, match="model None|model 'mlp'"):
        check_settings_key(tmp_path, graph.run_key(), SETTINGS_DEFAULTS)
    with pytest.raises(ValueError, match="unknown model 'gnn'"):
        BenchmarkSettings.tuned(model="gnn").validate()
    with pytest.raises(ValueError, match="unknown reference 'oracle'"):
        BenchmarkSettings.tuned(references=("oracle",)).validate()


SHIPPED = "agents/models/ippo_local_graph"


def test_the_shipped_local_model_acts_only_through_uavs_that_were_told():
    """The shipped graph policy (docs/decentralised.md): on `delayed` seed 10000 its repair
    roles go only to UAVs that believe themselves surplus, step by step, so it reads
    nothing a UAV was not told; on `lossy` it leaves fewer hole-seconds than no repair;
    the same weights fly a 10 x 10 grid."""
    pytest.importorskip("benchmarl")
    from pathlib import Path

    from swarm_env.evaluation.runner import run_episode
    from swarm_env.policies.models import load_model
    from swarm_env.policies.registry import make_policy

    model = Path(__file__).resolve().parents[1] / SHIPPED
    policy = load_model(model)
    kwargs = get_scenario("delayed").env_kwargs(SEED, max_cycles=150)
    grid = Grid.of(make_config(**kwargs))
    held, act = [], policy.act

    def act_and_check(observations, env):
        before = set() if policy._roles is None else set(policy._roles.member[0].tolist())
        actions = act(observations, env)
        told = believed_candidates(env.unwrapped.geometry.batched(), grid)[0]
        new = [u for u in policy._roles.member[0].tolist() if u >= 0 and u not in before]
        assert told[new].all(), (new, np.flatnonzero(told))  # a role only once told
        held.extend(new)
        return actions

    policy.act = act_and_check
    run_episode(policy, kwargs, SEED, scenario="delayed")
    assert held  # it did act, for the UAVs that were told
    lossy = get_scenario("lossy").env_kwargs(SEED)
    learned = run_episode(load_model(model), lossy, SEED, scenario="lossy")
    alone = run_episode(make_policy("no-repair", make_config(**lossy), SEED), lossy, SEED,
                        scenario="lossy")
    assert learned.metrics["hole_seconds_after_strike"] < \
        alone.metrics["hole_seconds_after_strike"] - 10.0
    big = get_scenario("lossy").env_kwargs(SEED, rows=10, cols=10, max_cycles=80)
    assert run_episode(load_model(model), big, SEED, scenario="lossy").metrics["strikes"]
