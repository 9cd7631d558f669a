"""The residual action layer and the observation-only scripted repair policy."""

from pathlib import Path

import numpy as np
import pytest

import swarm_env
from swarm_env.envs.layers import (
    ResidualLayer,
    ResidualSettings,
    layer_from_json,
    layer_parallel_env,
)
from swarm_env.policies.scripted import ScriptedRepairPolicy
from swarm_env.scenarios import scenario_kwargs


def test_zero_residual_is_the_consensus_formation():
    """Zero learned actions hold the formation (the layer adds the eq. 13 law)."""
    env = layer_parallel_env("residual", max_cycles=200)
    env.reset(seed=4)
    worst = 0.0
    while env.agents:
        env.step({a: np.zeros(3) for a in env.agents})
        worst = max(worst, env.unwrapped.engine.formation_error_pct()[0])
    assert worst < 1.0
    m = env.unwrapped.episode_metrics()
    assert m["hole_seconds"] == 0.0


def test_surplus_uavs_are_detached_and_fly_on_the_learned_action():
    env = swarm_env.parallel_env(strikes=[(0.1, ["uav_15"])])
    env.reset(seed=0)
    env.step({a: np.zeros(3) for a in env.agents})
    geo = env.engine.geometry
    learned = np.full((1, 36, 3), 0.5)
    accel_layer = ResidualLayer(env.config, ResidualSettings(detached_action="acceleration"))
    detached = accel_layer.detached(geo, learned)
    assert np.flatnonzero(detached[0]).tolist() == [0]  # UAV 1: its slot left the target
    out = accel_layer(geo, learned)
    np.testing.assert_allclose(out[0, 0], 0.5)  # detached: the learned action itself
    assert np.all(np.abs(out[0, 1:] - 0.5 * 0.25) < 0.2)  # attached: consensus + residual
    assert (out[0, 14] == 0).all()  # dead: nothing
    # velocity actions: zero asks to keep the formation velocity, so no acceleration ...
    layer = ResidualLayer(env.config)
    still = layer(geo, np.zeros((1, 36, 3)))
    assert np.abs(still[0, 0]).max() < 0.02
    # ... and u asks for v_f + (8, 8, 5) u m/s through a 0.5 s velocity loop
    v = geo.vel[0, 0]
    want = (np.array([4.0 + 4.0, 4.0 + 4.0, 2.5]) - v) / 0.5 + 0.005 * v
    np.testing.assert_allclose(layer(geo, learned)[0, 0], np.clip(want / [8, 8, 8], -1, 1))


def test_detach_action_mode_adds_a_fourth_component():
    layer = ResidualLayer(swarm_env.make_config(), ResidualSettings(detach="action"))
    assert layer.action_space.shape == (4,)
    env = layer_parallel_env("residual-detach")
    assert env.action_space("uav_1").shape == (4,)
    with pytest.raises(ValueError, match="detach"):
        ResidualSettings(detach="never").validate()
    with pytest.raises(ValueError, match="acceleration"):
        ResidualLayer(swarm_env.make_config(action_mode="thrust_torque"))


@pytest.mark.parametrize("scenario, seed", [("single", 10_000), ("several", 10_001)])
def test_scripted_observation_only_policy_repairs_without_collision(scenario, seed):
    """Learnability check: the observation suffices to repair."""
    env = layer_parallel_env("residual", **scenario_kwargs(scenario, seed))
    policy = ScriptedRepairPolicy.for_env(env)
    obs, _ = env.reset(seed=seed)
    while env.agents:
        obs, *_ = env.step(policy.act(obs, env))
    m = env.unwrapped.episode_metrics()
    assert m["unrestored_strikes"] == 0 and m["collision_events"] == 0
    assert m["min_distance"] > 1.0


def test_residual_vec_env_matches_the_parallel_wrapper():
    pytest.importorskip("stable_baselines3")
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.vec_env import SwarmVecEnv
    kwargs = dict(strikes=[(0.5, ["uav_8"])], max_cycles=40)
    settings = ResidualSettings()  # residual 0.25: no slot is passive
    venv = LayerVecEnv(SwarmVecEnv(num_swarms=2, seed=7, **kwargs), settings)
    obs = venv.reset()
    env = layer_parallel_env(settings, **kwargs)
    ref, _ = env.reset(seed=7)
    np.testing.assert_allclose(obs[:36], np.stack([ref[a] for a in env.possible_agents]))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, (72, 3))
        obs, rew, done, infos = venv.step(a)
        ref, r, *_ = env.step({ag: a[k] for k, ag in enumerate(env.possible_agents)
                               if ag in env.agents})
        live = [k for k, ag in enumerate(env.possible_agents) if ag in ref]
        for k in live:  # a slot struck this step carries its last obs as terminal_observation
            got = infos[k]["terminal_observation"] if done[k] else obs[k]
            np.testing.assert_allclose(got, ref[env.possible_agents[k]], atol=1e-5)
        np.testing.assert_allclose(rew[live], [r[env.possible_agents[k]] for k in live],
                                   rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((72, 4)))


@pytest.mark.parametrize("detach", ["auto", "action"])
def test_passive_slots_only_where_actions_cannot_matter(detach):
    """Residual 0: attached UAVs' slots go quiet (zero obs and reward), repair candidates' do
    not; with a detach action component every slot can act, so none goes quiet."""
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.vec_env import SwarmVecEnv
    settings = ResidualSettings(residual_scale=0.0, detach=detach)
    venv = LayerVecEnv(SwarmVecEnv(num_swarms=1, seed=3, strikes=[(0.5, ["uav_8"])],
                                      max_cycles=40), settings)
    venv.reset()
    for _ in range(10):  # the strike at 0.5 s leaves a surplus UAV
        obs, rew, done, _ = venv.step(np.zeros((36, venv.layer.action_dim)))
    geo = venv.venv.engine.geometry
    alive = geo.alive[0]
    surplus = alive & ~geo.target[0][geo.slot_of[0]]
    assert surplus.any() and (alive & ~surplus).any()
    quiet = ~np.any(obs != 0.0, axis=1)
    if detach == "auto":
        np.testing.assert_array_equal(quiet[alive], ~surplus[alive])
        assert np.all(rew[alive & ~surplus] == 0.0)
    else:
        assert not quiet[alive].any()


SHIPPED_JSON = Path(__file__).resolve().parents[1] / "agents" / "models" / "ppo_repair.json"


def test_the_action_layer_is_read_from_the_json_beside_a_model(tmp_path):
    """What SB3Policy applies: the layer named in the training JSON, no trainer needed;
    files written before the layer registry (``residual_scale`` as a key of its own) too."""
    import json

    from swarm_env.envs.layers import RawSettings

    shipped = layer_from_json(SHIPPED_JSON)
    assert shipped == ResidualSettings(residual_scale=0.0, detach="auto")
    for layer, scale, expected in [
            ("raw", 0.3, RawSettings()),
            ("residual-detach", 0.25, ResidualSettings(residual_scale=0.25, detach="action")),
            ("residual", 1, ResidualSettings(residual_scale=1.0, detach="auto"))]:
        path = tmp_path / f"{layer}.json"
        path.write_text(json.dumps({"train": {"action_layer": layer, "residual_scale": scale,
                                              "a_newer_field": 1}}))
        assert layer_from_json(path) == expected
    bare = tmp_path / "bare.json"
    bare.write_text("{}")  # the training defaults: residual, attached UAVs on the law alone
    assert layer_from_json(bare) == ResidualSettings(residual_scale=0.0)
    new = tmp_path / "new.json"  # what TrainConfig writes now
    new.write_text(json.dumps({"train": {"action_layer": "residual-detach",
                                         "layer_settings": {"detached_speed": 6.0}}}))
    assert layer_from_json(new) == ResidualSettings(residual_scale=0.0, detach="action",
                                                    detached_speed=6.0)


@pytest.mark.parametrize("text, message", [
    ("not json", "cannot read the training config"),
    ("[1, 2]", "not a JSON object"),
    ('{"train": {"action_layer": "magic"}}', "TrainConfig.action_layer must be one of"),
    ('{"train": {"residual_scale": 2}}', r"ResidualSettings.residual_scale must be .*\[0, 1\]"),
    ('{"train": {"layer_settings": {"speed": 2}}}', r"unknown ResidualSettings fields"),
    ('{"train": {"layer_settings": 3}}', "TrainConfig.layer_settings must be a dict"),
    ("[" * 100_000 + "]" * 100_000, "cannot read the training config"),
])
def test_a_bad_training_json_names_the_problem(tmp_path, text, message):
    path = tmp_path / "model.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        layer_from_json(path)


@pytest.mark.parametrize("kwargs, message", [
    ({"residual_scale": 1.5}, "ResidualSettings.residual_scale"),
    ({"residual_scale": True}, "ResidualSettings.residual_scale"),
    ({"detach": "sometimes"}, "ResidualSettings.detach must be one of"),
    ({"detach_radius": 0.0}, "ResidualSettings.detach_radius must be None or"),
    ({"velocity_tau": float("nan")}, "ResidualSettings.velocity_tau"),
    ({"consensus": {"a1": 1.0}}, "ResidualSettings.consensus must be a ConsensusGains"),
])
def test_bad_residual_settings_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ResidualSettings(**kwargs).validate()
