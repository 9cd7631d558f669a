"""The shift action layer: guided surplus UAVs, formation UAVs stepping into an adjacent hole."""

import json
from pathlib import Path

import numpy as np
import pytest

import swarm_env
from swarm_env.envs.layers import (
    SHIFT_FEATURES,
    ResidualLayer,
    ResidualSettings,
    ShiftLayer,
    ShiftSettings,
    flight_time,
    layer_from_json,
)
from swarm_env.policies.scripted import ScriptedShiftPolicy

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "models" / "shift_repair.zip"


def _struck_env(victim="uav_15"):
    env = swarm_env.parallel_env(strikes=[(0.1, [victim])], max_cycles=400)
    env.reset(seed=0)
    env.step({a: np.zeros(3) for a in env.agents})
    return env


def test_flight_time_is_slow_forward_and_fast_backward():
    """With the formation at (4, 4) m/s and 8 m/s world speed, 10 m take 3.42 s along +x
    (relative speed 2.93 m/s) and 0.92 s along -x (10.93 m/s)."""
    w = np.array([4.0, 4.0])
    np.testing.assert_allclose(flight_time(np.array([[10.0, 0.0], [-10.0, 0.0]]), w, 8.0),
                               [10 / (48 ** 0.5 - 4), 10 / (48 ** 0.5 + 4)])
    assert flight_time(np.zeros(2), w, 8.0) == 0.0


def test_attached_uavs_without_a_vacant_neighbour_fly_the_consensus_law():
    env = _struck_env()
    geo = env.engine.geometry
    layer = ShiftLayer(env.config)
    learned = np.zeros((1, 36, 4))
    learned[..., 3] = -1.0  # nobody shifts
    ours = layer(geo, learned)
    theirs = ResidualLayer(env.config, ResidualSettings(residual_scale=0.0))(
        geo, np.zeros((1, 36, 3)))
    plain = layer.passive(geo)[0]
    assert plain.sum() == 35 - 1 - 4  # all but the surplus UAV and the hole's 4 neighbours
    np.testing.assert_allclose(ours[0, plain], theirs[0, plain])
    feats = layer.features(geo)
    assert feats.shape == (1, 36, len(SHIFT_FEATURES))
    assert np.flatnonzero(feats[0, :, 1]).tolist() == [8, 13, 15, 20]  # UAVs 9, 14, 16, 21


def test_separation_pushes_close_pairs_apart_and_leaves_distant_ones_alone():
    """Two UAVs 1 m apart along x, radius 3 m and 4 m/s: each is pushed 4 (1 - 1/3) m/s
    straight away from the other; UAVs 10 m from everyone get no push; radius 0 turns it off."""
    env = _struck_env()
    geo = env.engine.geometry
    pos = geo.pos.copy()
    pos[0, 1] = pos[0, 0] + np.array([1.0, 0.0, 0.0])  # UAV 2 next to UAV 1
    close = geo._replace(pos=pos)
    push = ShiftLayer(env.config).separation(close)[0]
    np.testing.assert_allclose(push[0], [-4 * (1 - 1 / 3), 0, 0], atol=1e-12)
    np.testing.assert_allclose(push[1], -push[0], atol=1e-12)
    far = np.linalg.norm(pos[0, :, None] - pos[0, None], axis=-1) + 100 * np.eye(36)
    alone = geo.alive[0] & (far.min(axis=1) > 3.0)
    assert alone.sum() > 30 and not push[alone].any()
    off = ShiftLayer(env.config, ShiftSettings(separation_radius=0.0)).separation(close)
    assert not off.any()


def test_a_shifting_uav_ends_owning_the_hole_and_its_old_slot_becomes_the_vacancy():
    env = _struck_env("uav_15")  # slot 14 empties; UAV 16 owns slot 15, its +x neighbour
    layer = ShiftLayer(env.config)
    hole, shifter, old = 14, 15, 15
    learned = np.zeros((36, 4))
    learned[:, 3] = -1.0
    learned[shifter, 3] = 1.0
    for _ in range(100):
        geo = env.engine.geometry
        if geo.slot_of[0, shifter] == hole:
            break
        out = layer(geo.swarm(0), learned)
        env.step({a: out[int(a[4:]) - 1] for a in env.agents})
    geo = env.engine.geometry
    assert geo.slot_of[0, shifter] == hole and geo.owner[0, hole] == shifter
    assert geo.owner[0, old] == -1 and geo.target[0, old]  # the vacancy moved
    assert env.engine.episode_metrics(0)["collision_events"] == 0


def test_one_shifter_per_vacancy():
    env = _struck_env()
    layer = ShiftLayer(env.config)
    shifting, into = layer.shifting(env.engine.geometry, np.ones((1, 36)))
    assert shifting.sum() == 1 and into[shifting].tolist() == [14]


@pytest.mark.parametrize("kwargs, field", [
    ({"commit_radius": 0.0}, "commit_radius"), ({"shift_threshold": 2.0}, "shift_threshold"),
    ({"velocity_tau": -1.0}, "velocity_tau"), ({"cruise_climb": float("nan")}, "cruise_climb"),
    ({"consensus": 3}, "consensus"), ({"residual_deadband": 1.0}, "residual_deadband"),
    ({"residual_cost": -0.1}, "residual_cost")])
def test_bad_shift_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ShiftSettings(**kwargs).validate()


def test_a_models_shift_settings_travel_in_its_json(tmp_path):
    """A shift run's model.json keeps every ShiftSettings field, and what SB3Policy reads
    from it is the layer the model was trained through, not today's defaults."""
    import dataclasses

    from swarm_env.training.sb3.config import TrainConfig, save_config

    config = TrainConfig(action_layer="shift", layer_settings={"separation_radius": 2.5,
                                                               "consensus": {"a1": 2.0}})
    path = tmp_path / "model.json"
    save_config(path, config.validate(), versions={})
    saved = json.loads(path.read_text())["train"]["layer_settings"]
    assert set(saved) == {f.name for f in dataclasses.fields(ShiftSettings)}
    restored = layer_from_json(path)
    assert restored.separation_radius == 2.5 and restored.consensus.a1 == 2.0
    assert restored.brake_accel == ShiftSettings().brake_accel
    assert TrainConfig.from_json(json.loads(path.read_text())["train"]) == \
        dataclasses.replace(config, layer_settings=saved)


def test_a_training_json_from_before_the_registry_loads_as_it_was_trained():
    """The shipped shift model's JSON spells its layer settings ``shift_settings`` next to a
    ``residual_scale`` the shift layer ignores: TrainConfig and the policy read both."""
    from swarm_env.training.sb3.config import load_config

    train = json.loads(SHIPPED.with_suffix(".json").read_text())["train"]
    assert "shift_settings" in train and "layer_settings" not in train
    config = load_config(SHIPPED.with_suffix(".json"))
    assert config.action_layer == "shift"
    assert config.action_layer_settings() == ShiftSettings.from_json(train["shift_settings"])
    assert layer_from_json(SHIPPED.with_suffix(".json")) == config.action_layer_settings()


@pytest.mark.parametrize("settings, message", [
    ({"separation_radius": -1.0}, "ShiftSettings.separation_radius"),
    ({"separation": 3.0}, r"unknown ShiftSettings fields: \['separation'\]"),
    ({"consensus": {"a9": 1.0}}, r"unknown ShiftSettings.consensus fields: \['a9'\]"),
    ({"consensus": 1.0}, "ShiftSettings.consensus: expected a JSON object")])
def test_bad_shift_settings_in_a_training_config_name_the_field(settings, message):
    from swarm_env.training.sb3.config import TrainConfig

    with pytest.raises(ValueError, match=message):
        TrainConfig(action_layer="shift", layer_settings=settings).validate()
    with pytest.raises(ValueError, match=r"unknown ResidualSettings fields: \['brake_accel'\]"):
        TrainConfig(action_layer="residual", layer_settings={"brake_accel": 3.0}).validate()


def test_scripted_shift_policy_repairs_a_single_hole():
    from swarm_env.evaluation.runner import run_scenario

    config = swarm_env.make_config(**swarm_env.scenarios.scenario_kwargs("single", 10000))
    result = run_scenario(ScriptedShiftPolicy(config), "single", 10000)
    assert result.metrics["unrestored_strikes"] == 0
    assert result.metrics["collision_events"] == 0


def test_residual_cost_charges_surplus_uavs_only_and_leaves_the_flight_alone():
    """ShiftSettings.residual_cost: a surplus UAV pays cost * |residual|^2 of reward per
    step in LayerVecEnv; no other slot pays, and the UAVs fly exactly as without it."""
    pytest.importorskip("stable_baselines3")
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.vec_env import SwarmVecEnv

    actions = np.zeros((72, 4))
    actions[:, :3] = (0.5, -0.5, 0.5)
    runs = []
    for cost in (0.0, 0.4):
        venv = LayerVecEnv(SwarmVecEnv(num_swarms=2, seed=3, strikes=[(0.1, ["uav_15"])]),
                           ShiftSettings(residual_cost=cost, residual_deadband=0.0))
        venv.reset()
        for _ in range(3):
            venv.step_async(actions)
            _, rewards, _, _ = venv.step_wait()
        surplus = venv.layer.surplus(venv.venv.geometry).reshape(-1)
        runs.append((rewards, venv.venv.engine.state.copy(), surplus))
    (free, state_free, surplus), (paid, state_paid, _) = runs
    assert surplus.sum() == 2  # one per swarm: the UAV whose slot left the target shape
    assert free.dtype == paid.dtype == np.float32  # as SwarmVecEnv's rewards
    np.testing.assert_allclose(free - paid, np.where(surplus, 0.4 * 0.75, 0.0), atol=1e-6)
    np.testing.assert_array_equal(state_free, state_paid)


def test_a_residual_inside_the_deadband_leaves_the_guidance_alone():
    """residual_deadband: components within it do nothing (the layer's actions equal the
    zero-residual ones), beyond it they are rescaled so that 1 is still the full range."""
    env = swarm_env.parallel_env(strikes=[(0.1, ["uav_15"])])
    env.reset(seed=3)
    env.step({a: np.zeros(3) for a in env.agents})
    geo = env.unwrapped.engine.geometry  # batched: one swarm
    layer = ShiftLayer(env.unwrapped.config, ShiftSettings(residual_deadband=0.25))
    learned = np.zeros((1, 36, 4))
    learned[..., :3] = (0.2, -0.25, 0.1)
    np.testing.assert_array_equal(layer(geo, learned), layer(geo, np.zeros((1, 36, 4))))
    np.testing.assert_allclose(layer.residual(np.array([0.2, 0.625, -1.0, 0.9])),
                               [0.0, 0.5, -1.0])
    moved = 0.0  # the full range (either sign: the guidance may saturate one of them)
    for sign in (1.0, -1.0):  # changes the surplus UAV's action, nobody else's
        learned[..., :3] = sign
        moved += np.abs(layer(geo, learned) - layer(geo, np.zeros((1, 36, 4)))).sum(axis=-1)[0]
    assert np.flatnonzero(moved).tolist() == np.flatnonzero(layer.surplus(geo)[0]).tolist()


def test_layer_vec_env_with_the_shift_layer_appends_features_and_quiets_passive_slots():
    pytest.importorskip("stable_baselines3")
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.vec_env import SwarmVecEnv

    venv = LayerVecEnv(SwarmVecEnv(num_swarms=2, seed=3, strikes=[(0.1, ["uav_15"])]), "shift")
    obs = venv.reset()
    assert obs.shape == (72, venv.venv.observation_space.shape[0] + len(SHIFT_FEATURES))
    assert venv.action_space.shape == (4,)
    venv.step_async(np.zeros((72, 4)))
    obs, rewards, _, _ = venv.step_wait()
    venv.step_async(np.zeros((72, 4)))
    obs, rewards, _, _ = venv.step_wait()
    active = np.flatnonzero(np.abs(obs[:36]).sum(axis=1) > 0)
    assert active.tolist() == [0, 8, 13, 15, 20]  # the surplus UAV and the hole's neighbours
    assert (rewards[:36][np.setdiff1d(np.arange(36), active)] == 0).all()


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped shift model")
@pytest.mark.parametrize("scenario", ["several", "cluster"])
def test_shipped_shift_model_restores_every_hole_without_collision(scenario):
    """Regression guard: two held-out seeds of two scenarios, every hole filled, no collision."""
    pytest.importorskip("stable_baselines3")
    from swarm_env.evaluation.runner import run_scenario
    from swarm_env.policies.sb3 import SB3Policy

    policy = SB3Policy(SHIPPED)
    assert isinstance(policy.layer_settings, ShiftSettings)  # read from shift_repair.json
    saved = json.loads(SHIPPED.with_suffix(".json").read_text())["train"]["shift_settings"]
    assert policy.layer_settings == ShiftSettings.from_json(saved) and len(saved) == 14
    for seed in (10000, 10001):
        m = run_scenario(policy, scenario, seed).metrics
        assert m["unrestored_strikes"] == 0 and m["collision_events"] == 0, (seed, m)


def test_seed_table_cli_bad_file_is_one_line_error(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.json"
    bad.write_text("{")
    proc = subprocess.run([sys.executable, "agents/seed_table.py", "--learned", str(bad),
                           "--baselines", str(bad)], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "bad.json" in proc.stderr


def test_seed_report_pairs_each_training_seed_with_ccc_on_the_same_seeds():
    """Per training seed: the mean and the paired difference to CCC over the same
    held-out seeds; across seeds: the probability of improvement over the pooled episodes."""
    from swarm_env.evaluation.seed_report import format_seed_report, seed_report

    def report(method, holes):
        return {"settings": {"scenarios": ["leading"], "methods": [method]},
                "episodes": [{"method": method, "scenario": "leading", "seed": 10000 + k,
                              "hole_seconds": h, "unrestored": 0, "collision_events": 0,
                              "min_distance": 3.0} for k, h in enumerate(holes)]}

    ccc = report("ccc", [54.0, 55.0, 56.0])
    better, worse = report("sb3", [53.0, 54.5, 55.0]), report("sb3", [54.5, 55.5, 56.5])
    out = seed_report([better, worse], ccc, labels=["a", "b"])
    lead = out["scenarios"]["leading"]
    assert [s["minus_ccc"]["mean"] for s in lead["per_seed"]] == pytest.approx([-5 / 6, 0.5])
    assert lead["per_seed"][1]["minus_ccc"]["low"] == pytest.approx(0.5)  # a constant +0.5
    # 9 learned-CCC pairs from `better` (6 wins, 1 tie) and 9 from `worse` (3 wins)
    assert lead["p_fewer_hole_seconds_than_ccc"] == pytest.approx((6.5 + 3) / 18)
    text = format_seed_report(out)
    assert "| leading | 54.17 (-0.83 [" in text and "| a | b |" in text
    with pytest.raises(ValueError, match="1 labels for 2"):
        seed_report([better, worse], ccc, labels=["a"])
