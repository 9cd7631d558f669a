"""The repair ladder: roles, the role view of the TorchRL env, and a reward that ranks the
reference policies the way the metric does (marl extra for the TorchRL parts)."""

import numpy as np
import pytest

from swarm_env.config import make_config
from swarm_env.envs.roles import RepairRoles, make_learners, unsettled_uavs
from swarm_env.evaluation.returns import role_return
from swarm_env.policies.registry import make_policy
from swarm_env.scenarios import TRAIN_SEEDS, TRAINING_SCENARIOS, get_scenario
from swarm_env.sim.engine import SwarmEngine
from swarm_env.training.distribution import REPAIR_TASKS

REFERENCES = ("ccc", "scripted", "guidance", "no-repair")
LOCAL_REFERENCES = ("ccc", "distributed-ccc", "local-scripted", "no-repair")  # local info
RANKING_SEEDS = TRAIN_SEEDS[:4]


def _engine(strikes, num_swarms=1):
    engine = SwarmEngine(make_config(strikes=strikes, max_cycles=400), num_swarms)
    engine.reset(seeds=list(range(num_swarms)))
    return engine


def test_roles_go_to_the_surplus_uavs_and_wait_when_the_team_is_full():
    """Three UAVs struck: the three trailing UAVs become surplus; with two roles, two of them
    hold one and the third waits for a free role."""
    engine = _engine([(0.1, ["uav_15", "uav_22", "uav_9"])])
    roles = RepairRoles(1, 36, 2)
    roles.reset(np.arange(1), engine.geometry)
    assert (roles.member == -1).all()  # nobody is surplus before the strike
    engine.step(np.zeros((1, 36, 3)))
    before = roles.update(engine.geometry)
    surplus = set(np.flatnonzero(~engine.geometry.target[0][engine.geometry.slot_of[0]]))
    assert len(surplus) == 3 and set(roles.member[0]) < surplus
    assert roles.member[0].tolist() == sorted(surplus)[:2]  # lowest UAV numbers first
    assert not roles.continuing(before).any()  # a new holder starts a new trajectory
    before = roles.update(engine.geometry)
    assert roles.continuing(before).all()
    values = np.arange(36.0)[None, :, None] * np.ones((1, 36, 3))
    gathered = roles.gather(values)
    assert gathered[0, :, 0].tolist() == roles.member[0].tolist()
    back = roles.scatter(gathered, 36)
    assert back[0, roles.member[0], 0].tolist() == roles.member[0].tolist()
    assert not np.delete(back[0], roles.member[0], axis=0).any()


def test_a_role_ends_when_its_uav_settles_and_passes_to_the_waiting_uav():
    """Three holes, one role, and only the role's holder flies (the scripted repair through
    the residual layer; the others wait): the role changes hands only after its UAV has
    settled on a target slot, and each surplus UAV holds it in turn until all are filled."""
    from swarm_env.envs.layers.registry import layer_settings, make_layer
    from swarm_env.policies.scripted import ScriptedRepairPolicy

    engine = _engine([(0.1, ["uav_15", "uav_22", "uav_9"])])
    layer = make_layer(engine.config, layer_settings("residual", {"residual_scale": 0.0}))
    scripted = ScriptedRepairPolicy(engine.config)
    roles = RepairRoles(1, 36, 1)
    roles.reset(np.arange(1), engine.geometry)
    holders = []
    for _ in range(engine.max_cycles):
        obs = roles.gather(engine.observations())
        learned = roles.scatter(np.where(roles.active()[..., None], scripted.actions(obs), 0.0),
                                36)
        engine.step(layer(engine.geometry, learned))
        before = roles.update(engine.geometry)
        if before[0, 0] >= 0 and roles.member[0, 0] != before[0, 0]:
            # released: its UAV fills a target slot and moves with the formation
            assert not unsettled_uavs(engine.geometry, (4.0, 4.0))[0, before[0, 0]]
        if roles.member[0, 0] >= 0 and (not holders or holders[-1] != roles.member[0, 0]):
            holders.append(int(roles.member[0, 0]))
        if not engine.geometry.holes.any() and roles.member[0, 0] < 0:
            break
    assert len(holders) == 3 and len(set(holders)) == 3
    assert not engine.geometry.holes.any()


def test_learner_views_check_their_arguments():
    with pytest.raises(ValueError, match="team_size"):
        make_learners("repair", 2, 36)
    with pytest.raises(ValueError, match="team_size"):
        make_learners("repair", 2, 36, 37)
    with pytest.raises(ValueError, match="team_size is for"):
        make_learners("uav", 2, 36, 4)
    with pytest.raises(ValueError, match="choose from uav, repair"):
        make_learners("bees", 2, 36)


@pytest.mark.parametrize("rung", list(REPAIR_TASKS))
def test_the_reward_ranks_the_reference_policies_like_the_hole_seconds(rung):
    """On every rung's training distribution and every seed of a fixed set: CCC, the
    scripted repair and the shift layer's guidance (under local information: the
    distributed CCC and the scripted local rule) earn more than no repair, and the
    returns order the references as their hole-seconds do (ties within 0.05 s)."""
    task = REPAIR_TASKS[rung]
    weights = task.env()["reward_weights"]
    refs = LOCAL_REFERENCES if task.neighbour_sets else REFERENCES
    for seed in RANKING_SEEDS:
        config = make_config(**get_scenario(task.scenario).env_kwargs(seed))
        scores = {}
        for method in refs:
            ret, result = role_return(make_policy(method, config, seed), task.scenario, seed,
                                      task.team_size, weights)
            scores[method] = (ret, result.metrics["hole_seconds_after_strike"])
        for method in refs[:-1]:
            assert scores[method][0] > scores["no-repair"][0] + 5.0, (seed, scores)
        for a in refs:
            for b in refs:
                if scores[a][1] < scores[b][1] - 0.05:
                    assert scores[a][0] > scores[b][0], (seed, a, b, scores)


def _schedule(strikes):
    return strikes["schedule"] if isinstance(strikes, dict) else strikes


def test_training_scenarios_shift_the_member_strikes_and_draw_victims_like_them():
    for scenario in TRAINING_SCENARIOS.values():
        for seed in range(8):
            member = get_scenario(scenario.member(seed))
            plain, shifted = member.env_kwargs(seed), scenario.env_kwargs(seed)
            before, after = _schedule(plain["strikes"]), _schedule(shifted["strikes"])
            assert [v for _, v in after] == [v for _, v in before]
            assert after[0][0] == pytest.approx(scenario.first_strike)
            steps = round(scenario.shift / 0.1)
            assert shifted["max_cycles"] == plain["max_cycles"] - steps
            for zone, old in zip(*(s["jamming"] if isinstance(s, dict) else []
                                   for s in (shifted["strikes"], plain["strikes"]))):
                # the zone starts as much earlier, over the same part of the formation
                assert zone["time"] == pytest.approx(old["time"] - scenario.shift)
                assert np.allclose(np.array(zone["centre"]) + np.array(zone["velocity"])
                                   * scenario.shift, old["centre"])
    assert TRAINING_SCENARIOS["repair-local"].env_kwargs(0)["comm"] == \
        {"packet_loss": 0.3, "hold": 5}  # one link model for every member
    suite = TRAINING_SCENARIOS["repair-suite"]
    assert {suite.member(s) for s in range(60)} == set(suite.members)


# ------------------------------------------------------------------ the TorchRL role view
torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")
pytest.importorskip("benchmarl")


def _repair_env(**kwargs):
    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    base = dict(num_swarms=2, seed=0, learners="repair", team_size=2, action_layer="residual",
                layer_settings={"residual_scale": 0.0})
    return SwarmTorchRLEnv(**{**base, **kwargs})


def test_every_repair_task_passes_torchrls_checker():
    from torchrl.envs.utils import check_env_specs

    from swarm_env.benchmarl import SwarmTask

    for name in REPAIR_TASKS:
        task = getattr(SwarmTask, name.upper()).get_from_yaml()
        env = task.get_env_fun(2, True, 0, "cpu")()
        check_env_specs(env)
        assert task.group_map(env) == {"repair": [f"repair_{k + 1}" for k in
                                                  range(REPAIR_TASKS[name].team_size)]}
        assert task.state_spec(env) is None and "info" in task.info_spec(env)["repair"]


def test_a_role_is_paid_its_uavs_reward_and_idle_roles_nothing():
    """Same seed, strikes and actions: each role's reward is the reward the all-UAV view
    pays the UAV holding it; idle roles report zeros and done."""
    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    strikes = [(0.1, ["uav_15"])]
    roles = _repair_env(strikes=strikes, max_cycles=40)
    uavs = SwarmTorchRLEnv(num_swarms=2, seed=0, action_layer="residual",
                           layer_settings={"residual_scale": 0.0}, strikes=strikes,
                           max_cycles=40)
    td_r, td_u = roles.reset(), uavs.reset()
    rng = np.random.default_rng(0)
    for _ in range(30):
        act = rng.uniform(-1, 1, (2, 2, 3)).astype(np.float32)
        holder = roles.learners.member.copy()
        full = np.zeros((2, 36, 3), np.float32)
        for b, k in zip(*np.nonzero(holder >= 0)):
            full[b, holder[b, k]] = act[b, k]
        td_r = roles.step(td_r.update({("repair", "action"): torch.from_numpy(act)}))["next"]
        td_u = uavs.step(td_u.update({("uav", "action"): torch.from_numpy(full)}))["next"]
        for b in range(2):
            for k in range(2):
                reward = td_r["repair", "reward"][b, k, 0].item()
                if holder[b, k] >= 0:  # held during the step
                    assert reward == pytest.approx(td_u["uav", "reward"][b, holder[b, k], 0].item())
                else:
                    assert reward == 0.0 and td_r["repair", "done"][b, k].item()
                if roles.learners.member[b, k] < 0:  # idle now
                    assert not td_r["repair", "observation"][b, k].any()
                    assert not td_r["repair", "mask"][b, k].item()
    assert (roles.learners.member[:, 0] >= 0).all()  # the surplus UAV holds role 1
    assert (roles.learners.member[:, 1] == -1).all()  # one hole: role 2 stays idle


def test_the_episode_ends_when_the_repair_is_complete():
    """stop_when_restored: the swarm's episode ends on the step its last repair UAV settles,
    with the strike restored, and its metrics are there at once."""
    from swarm_env.policies.scripted import ScriptedRepairPolicy

    env = _repair_env(num_swarms=1, team_size=1, strikes=[(0.1, ["uav_15"])],
                      max_cycles=400, stop_when_restored=True)
    scripted = ScriptedRepairPolicy(env.config)
    td = env.reset()
    steps = 0
    while not td["done"].all():
        act = scripted.actions(td["repair", "observation"].numpy()).astype(np.float32)
        td = env.step(td.update({("repair", "action"): torch.from_numpy(act)}))["next"]
        steps += 1
    metrics = env.last_episode_metrics[0]
    assert steps < 400 and td["terminated"].all() and not td["truncated"].any()
    assert metrics["unrestored_strikes"] == 0 and metrics["length"] == steps
    assert env.learners.member[0, 0] == -1


def test_the_policy_plays_the_roles_actor_for_every_surplus_uav():
    """An actor of two roles played through TorchRLPolicy on eight holes (overload) acts as
    the same per-UAV function does for every surplus UAV: the scripted repair's episode."""
    from tensordict.nn import TensorDictModule

    from swarm_env.evaluation.runner import run_scenario
    from swarm_env.policies.scripted import ScriptedRepairPolicy
    from swarm_env.policies.torchrl import TorchRLPolicy

    config = make_config(**get_scenario("overload").env_kwargs(10000))
    scripted = ScriptedRepairPolicy(config)

    class Actor(torch.nn.Module):
        def forward(self, obs):
            return torch.from_numpy(scripted.actions(obs.numpy()).astype(np.float32))

    module = TensorDictModule(Actor(), in_keys=[("repair", "observation")],
                              out_keys=[("repair", "action")])
    policy = TorchRLPolicy(module, action_layer="residual",
                           layer_settings={"residual_scale": 0.0}, learners="repair",
                           team_size=2)
    ours = run_scenario(policy, "overload", 10000).metrics
    theirs = run_scenario(scripted, "overload", 10000).metrics
    assert ours["hole_seconds_after_strike"] == theirs["hole_seconds_after_strike"]
    assert ours["unrestored_strikes"] == theirs["unrestored_strikes"]
