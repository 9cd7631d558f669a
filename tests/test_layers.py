"""The action-layer protocol: one registry, one check of learned actions, any layer on every
face (LayerVecEnv, LayerParallelEnv, SwarmTorchRLEnv, the policies)."""

from dataclasses import dataclass

import numpy as np
import pytest

import swarm_env
from swarm_env.envs.layers import (
    LAYERS,
    ActionLayer,
    LayerParallelEnv,
    LayerSettings,
    RawSettings,
    ResidualSettings,
    ShiftSettings,
    layer_names,
    layer_parallel_env,
    layer_settings,
    make_layer,
    register_layer,
)
from swarm_env.validation import check_real

STRIKE = {"strikes": [(0.1, ["uav_15"])], "max_cycles": 60}


# ------------------------------------------------------------------ a toy layer
@dataclass(frozen=True)
class GainSettings(LayerSettings):
    """The toy layer's settings."""

    gain: float = 0.5  # env action = gain x learned action
    cost: float = 0.01  # reward cost per unit |learned|^2

    def validate(self) -> "GainSettings":
        check_real("GainSettings", "gain", self.gain, low=0.0, high=1.0)
        check_real("GainSettings", "cost", self.cost, low=0.0)
        return self


class GainLayer(ActionLayer):
    """A layer written from the protocol alone: scaled env actions, the UAV's distance to
    its slot (in spacings) as a feature, a quadratic cost."""

    settings_class = GainSettings
    num_features = 1

    def learned_dim(self) -> int:
        return self.config.act_dim

    def map_actions(self, geo, learned, cand):
        return self.settings.gain * learned

    def features(self, geo, cand=None):
        return np.clip(geo.slot_distance / self.config.spacing, 0, 10)[..., None] \
            .astype(np.float32)

    def cost(self, geo, learned):
        return self.settings.cost * np.einsum("...k,...k->...", learned, learned)


@pytest.fixture
def gain_layer():
    """The toy layer registered as ``gain`` (one line), removed afterwards."""
    register_layer("gain", GainSettings, GainLayer, {"gain": 0.4})
    yield "gain"
    LAYERS.pop("gain")


def test_the_registry_names_every_layer_and_raw_is_one_of_them():
    assert layer_names() == ("raw", "residual", "residual-detach", "shift")
    config = swarm_env.make_config()
    raw = make_layer(config, "raw")
    assert raw.identity and raw.action_dim == 3 and raw.num_features == 0
    assert make_layer(swarm_env.make_config(action_mode="thrust_torque"), "raw").action_dim == 4
    assert layer_settings("residual") == ResidualSettings(residual_scale=0.0, detach="auto")
    assert layer_settings("residual-detach", {"residual_scale": 0.3}) == \
        ResidualSettings(residual_scale=0.3, detach="action")
    assert layer_settings("shift", shift_settings={"brake_accel": 3.0}) == \
        ShiftSettings(brake_accel=3.0)  # the older spelling of the same fields
    assert layer_settings("raw", residual_scale=0.7) == RawSettings()  # ignored, as before
    for name in layer_names():
        settings = layer_settings(name)
        assert type(settings).from_json(settings.to_json()) == settings
    with pytest.raises(ValueError, match="action_layer must be one of raw, residual"):
        layer_settings("teleport")
    with pytest.raises(ValueError, match="taken"):
        register_layer("shift", GainSettings, GainLayer)
    with pytest.raises(ValueError, match="built for another env config"):
        make_layer(swarm_env.make_config(rows=4), raw)
    with pytest.raises(ValueError, match="acceleration"):
        make_layer(swarm_env.make_config(action_mode="thrust_torque"), "shift")


def test_a_new_layer_is_one_class_and_one_registry_line_and_every_face_takes_it(
        gain_layer, tmp_path):
    """The toy layer trains through SB3 (TrainConfig, LayerVecEnv, the model's JSON and
    SB3Policy), plays through LayerParallelEnv and the TorchRL env and its policy adapter,
    with its action map, its feature and its cost, and inherits the input check."""
    pytest.importorskip("stable_baselines3")
    torch = pytest.importorskip("torch")
    from tensordict.nn import TensorDictModule
    from torchrl.envs.utils import check_env_specs

    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.torchrl import SwarmTorchRLEnv
    from swarm_env.envs.vec_env import SwarmVecEnv
    from swarm_env.evaluation.runner import run_episode, run_scenario
    from swarm_env.policies.sb3 import SB3Policy
    from swarm_env.policies.torchrl import TorchRLPolicy
    from swarm_env.training.distribution import PhaseConfig
    from swarm_env.training.sb3.config import TrainConfig
    from swarm_env.training.sb3.trainer import train

    obs_dim = swarm_env.parallel_env().observation_space("uav_1").shape[0]
    # SB3: train a few rollouts and replay the model from its JSON
    config = TrainConfig(action_layer=gain_layer, layer_settings={"cost": 0.02},
                         total_timesteps=576, num_swarms=1, n_steps=16, batch_size=288,
                         n_epochs=1, max_cycles=20, eval_freq=0, checkpoint_freq=0,
                         curriculum=(PhaseConfig(1.0),))
    path = train(config, tmp_path, progress=False)
    policy = SB3Policy(path)
    assert policy.layer_settings == GainSettings(gain=0.4, cost=0.02)
    assert policy.obs_shape == (obs_dim + 1,)
    assert run_scenario(policy, "single", 10_000, max_cycles=30).metrics["length"] == 30
    venv = LayerVecEnv(SwarmVecEnv(num_swarms=2, seed=0, **STRIKE), gain_layer)
    obs = venv.reset()
    assert obs.shape == (72, obs_dim + 1) and venv.observation_space.shape == (obs_dim + 1,)
    plain = SwarmVecEnv(num_swarms=2, seed=0, **STRIKE)
    plain.reset()
    learned = np.full((72, 3), 0.5)
    _, rewards, _, _ = venv.step(learned)
    _, plain_rewards, _, _ = plain.step(0.4 * learned)  # the layer's map: gain x learned
    np.testing.assert_array_equal(venv.unwrapped.engine.state, plain.engine.state)
    np.testing.assert_allclose(rewards, plain_rewards - 0.01 * 3 * 0.5 ** 2,
                               atol=1e-6)  # the cost: 0.01 x |(0.5, 0.5, 0.5)|^2
    # PettingZoo
    env = layer_parallel_env(gain_layer, **STRIKE)
    observations, _ = env.reset(seed=0)
    assert observations["uav_1"].shape == env.observation_space("uav_1").shape == (obs_dim + 1,)
    assert env.action_space("uav_1").shape == (3,)
    with pytest.raises(ValueError, match="uav_6"):
        env.step({"uav_6": np.array([np.nan, 0.0, 0.0])})
    reference = swarm_env.parallel_env(**STRIKE)
    reference.reset(seed=0)
    for _ in range(5):
        _, rewards, *_ = env.step({a: np.full(3, 0.5) for a in env.agents})
        _, plain_rewards, *_ = reference.step({a: np.full(3, 0.2) for a in reference.agents})
        assert rewards.keys() == plain_rewards.keys()
        for agent, reward in rewards.items():
            assert reward == pytest.approx(plain_rewards[agent] - 0.01 * 3 * 0.5 ** 2)
    np.testing.assert_array_equal(env.unwrapped.engine.state, reference.unwrapped.engine.state)
    # TorchRL and its policy adapter
    tenv = SwarmTorchRLEnv(num_swarms=2, seed=0, action_layer=gain_layer, **STRIKE)
    check_env_specs(tenv)
    assert tenv.full_observation_spec["uav", "observation"].shape[-1] == obs_dim + 1
    actor = TensorDictModule(torch.nn.Linear(obs_dim + 1, 3), in_keys=[("uav", "observation")],
                             out_keys=[("uav", "action")])
    result = run_episode(TorchRLPolicy(actor, action_layer=gain_layer), STRIKE, seed=1)
    assert result.metrics["length"] == 60


LAYER_NAMES = ("raw", "residual", "residual-detach", "shift")
BAD_KINDS = ("nan", "inf", "complex", "35 agents", "37 agents")


def _bad_rows(kind: str, k: int) -> np.ndarray:
    """36 UAVs' learned actions with a bad one for uav_6, or the wrong number of UAVs."""
    rows = {"35 agents": 35, "37 agents": 37}.get(kind, 36)
    a = np.zeros((rows, k))
    if kind == "nan":
        a[5, 0] = np.nan
    elif kind == "inf":
        a[5, 1] = -np.inf
    elif kind == "complex":
        a = a.astype(complex)
        a[5, 2] = 1e-3j
    return a


def _expected(kind: str) -> str:
    return "shape" if kind.endswith("agents") else "uav_6"


@pytest.mark.parametrize("kind", BAD_KINDS)
@pytest.mark.parametrize("layer", LAYER_NAMES)
def test_bad_learned_actions_through_layer_vec_env_change_nothing(layer, kind):
    """NaN, inf, a complex number or the wrong number of UAVs: a ValueError naming the
    agent (or the shape), and the env goes on exactly as an env that never saw it."""
    pytest.importorskip("stable_baselines3")
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.vec_env import SwarmVecEnv

    envs = [LayerVecEnv(SwarmVecEnv(num_swarms=1, seed=4, **STRIKE), layer) for _ in range(2)]
    k = envs[0].action_space.shape[0]
    for venv in envs:
        venv.reset()
        for _ in range(3):
            venv.step(np.zeros((36, k)))
    state = envs[0].unwrapped.engine.state.copy()
    with pytest.raises(ValueError, match=_expected(kind)):
        envs[0].step(_bad_rows(kind, k))
    np.testing.assert_array_equal(envs[0].unwrapped.engine.state, state)
    rng = np.random.default_rng(0)
    for _ in range(3):
        a = rng.uniform(-1, 1, (36, k))
        (o1, r1, d1, _), (o2, r2, d2, _) = (venv.step(a) for venv in envs)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        assert r1.dtype == np.float32


@pytest.mark.parametrize("kind", BAD_KINDS)
@pytest.mark.parametrize("layer", LAYER_NAMES)
def test_bad_learned_actions_through_layer_parallel_env_change_nothing(layer, kind):
    """Per agent: NaN, inf, complex or a 37th agent is a ValueError naming it; 35 agents
    is allowed (PettingZoo: a live agent left out takes a zero learned action)."""
    env = layer_parallel_env(layer, **STRIKE)
    env.reset(seed=4)
    k = env.action_space("uav_1").shape[0]
    bad = _bad_rows(kind, k)
    actions = {f"uav_{i + 1}": bad[i] if i == 5 else bad[i].real for i in range(len(bad))}
    state = env.unwrapped.engine.state.copy()
    if kind == "35 agents":
        env.step(actions)
        assert env.unwrapped.engine.steps[0] == 1
        return
    with pytest.raises(ValueError, match="uav_37" if kind == "37 agents" else "uav_6"):
        env.step(actions)
    np.testing.assert_array_equal(env.unwrapped.engine.state, state)
    assert env.unwrapped.engine.steps[0] == 0


@pytest.mark.parametrize("kind", BAD_KINDS)
@pytest.mark.parametrize("layer", LAYER_NAMES)
def test_bad_learned_actions_through_the_torchrl_env_change_nothing(layer, kind):
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from tensordict import TensorDict

    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    env = SwarmTorchRLEnv(num_swarms=2, seed=4, action_layer=layer, **STRIKE)
    env.reset()
    k = env.full_action_spec["uav", "action"].shape[-1]
    bad = np.stack([np.zeros_like(_bad_rows(kind, k)), _bad_rows(kind, k)])  # swarm 1
    n = bad.shape[1]
    td = TensorDict({"uav": TensorDict({"action": torch.from_numpy(bad)}, batch_size=[2, n])},
                    batch_size=[2])
    state = env.engine.state.copy()
    with pytest.raises(ValueError, match=_expected(kind)):
        env.step(td)
    np.testing.assert_array_equal(env.engine.state, state)
    assert (env.engine.steps == 0).all()


@pytest.mark.parametrize("dtype, message", [("complex64", "real numbers"),
                                            ("nan", "uav_6 in swarm 1")])
def test_the_native_torch_path_checks_its_tensors(dtype, message):
    """backend="torch" with the raw layer hands tensors to the engine as they are: a
    complex tensor is refused before the cast, a NaN by the engine, naming the UAV."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    env = SwarmTorchRLEnv(num_swarms=2, seed=0, backend="torch")
    td = env.reset()
    if dtype == "nan":
        action = torch.zeros(2, 36, 3)
        action[1, 5, 0] = float("nan")
    else:
        action = torch.zeros(2, 36, 3, dtype=torch.complex64)
    with pytest.raises(ValueError, match=message):
        env.step(td.set(("uav", "action"), action))


@pytest.mark.parametrize("layer", LAYER_NAMES)
def test_layer_parallel_env_passes_pettingzoos_api_test(layer):
    from pettingzoo.test import parallel_api_test

    parallel_api_test(LayerParallelEnv(swarm_env.parallel_env(**STRIKE), layer), num_cycles=40)


def test_the_layer_check_names_the_agent_and_ignores_dead_uavs():
    env = swarm_env.parallel_env(strikes=[(0.1, ["uav_15"])])
    env.reset(seed=0)
    env.step({})
    geo = env.unwrapped.engine.geometry
    layer = make_layer(env.unwrapped.config, "shift")
    learned = np.zeros((1, 36, 4))
    learned[0, 14] = np.nan  # uav_15 is dead: ignored, as the engine ignores it
    out = layer(geo, learned)
    assert np.isfinite(out).all() and not out[0, 14].any()
    learned[0, 20, 3] = np.inf
    with pytest.raises(ValueError, match="uav_21 in swarm 0 is not finite"):
        layer(geo, learned)
    with pytest.raises(ValueError, match="uav_21"):
        layer.penalty(geo, learned)
    with pytest.raises(ValueError, match="real numbers"):
        layer(geo, [["a"] * 4] * 36)
