"""Inputs of the kinds an outside tester passes that the project had not seen (issue 25):
a policy's ``requires_grad`` tensor as the action, 0-d arrays and tensors as seeds, odd
``indices`` in the SB3 VecEnv calls, and sizes above what memory can hold."""

import importlib.util

import numpy as np
import pytest
from conftest import expect_error

import swarm_env
from swarm_env import SwarmEngine, make_config

torch = pytest.importorskip("torch")


def grad_tensor(values) -> "torch.Tensor":
    """``values`` as a leaf tensor that requires grad (what a policy's forward returns)."""
    return torch.tensor(np.asarray(values), dtype=torch.float32, requires_grad=True)


def actions_of(shape, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, shape).astype(np.float32)


# ------------------------------------------------ defect 3: requires_grad actions
@pytest.mark.parametrize("backend", ["numpy", "numba", "torch"])
def test_the_engine_steps_a_requires_grad_tensor_as_its_detached_values(backend):
    pytest.importorskip(backend)
    plain, tensor = (SwarmEngine(make_config(backend=backend), 2) for _ in range(2))
    plain.reset(seeds=0)
    tensor.reset(seeds=0)
    a = actions_of((2, 36, plain.act_dim))
    t = grad_tensor(a)
    expected = plain.step(a).rewards
    np.testing.assert_array_equal(tensor.step(t).rewards, expected)
    np.testing.assert_array_equal(tensor.state, plain.state)
    assert t.requires_grad and t.grad is None  # the caller's tensor is left as it was


def test_parallel_and_aec_faces_take_requires_grad_actions():
    plain, tensor = swarm_env.parallel_env(), swarm_env.parallel_env()
    plain.reset(seed=3)
    tensor.reset(seed=3)
    a = actions_of((36, 3))
    r_plain = plain.step({ag: a[k] for k, ag in enumerate(plain.agents)})[1]
    r_tensor = tensor.step({ag: grad_tensor(a[k]) for k, ag in enumerate(tensor.agents)})[1]
    assert r_tensor == r_plain

    aec = swarm_env.env()
    aec.reset(seed=3)
    for k in range(36):
        aec.step(grad_tensor(a[k]))
    assert aec.rewards == r_plain


def test_a_requires_grad_tensor_with_a_nan_still_names_the_agent():
    env = swarm_env.parallel_env()
    env.reset(seed=0)
    actions = {a: grad_tensor(np.zeros(3)) for a in env.agents}
    actions["uav_7"] = grad_tensor([0.0, np.nan, 0.0])
    expect_error(lambda: env.step(actions), "uav_7")


def test_vec_env_steps_a_requires_grad_tensor_as_its_values():
    from swarm_env.envs.vec_env import SwarmVecEnv

    plain, tensor = SwarmVecEnv(num_swarms=2, seed=0), SwarmVecEnv(num_swarms=2, seed=0)
    plain.reset()
    tensor.reset()
    a = actions_of((72, 3))
    np.testing.assert_array_equal(tensor.step(grad_tensor(a))[1], plain.step(a)[1])


# ------------------------------------------------------------- defect 15: 0-d seeds
@pytest.mark.parametrize("seed", [np.array(5), np.int32(5), torch.tensor(5)],
                         ids=["numpy-0d", "numpy-scalar", "torch-0d"])
def test_a_0d_seed_is_its_integer(seed):
    engine, reference = SwarmEngine(make_config(), 2), SwarmEngine(make_config(), 2)
    engine.reset(seeds=seed)
    reference.reset(seeds=5)
    np.testing.assert_array_equal(engine.state, reference.state)
    env = swarm_env.parallel_env()
    np.testing.assert_array_equal(env.reset(seed=seed)[0]["uav_1"],
                                  swarm_env.parallel_env().reset(seed=5)[0]["uav_1"])


@pytest.mark.parametrize("seed", [np.array(5.0), torch.tensor(2.5), np.array(True),
                                  np.array([[1, 2]])])
def test_a_0d_seed_that_is_no_integer_is_named(seed):
    expect_error(lambda: SwarmEngine(make_config(), 1).reset(seeds=seed), "seed")


# ------------------------------------------------------ defect 16: VecEnv indices
@pytest.mark.parametrize("indices", ["abc", 1.5, [1.5], [[1, 2]], True, [True], object(),
                                     [10 ** 6], [-1]])
def test_vec_env_names_bad_indices(indices):
    from swarm_env.envs.vec_env import SwarmVecEnv

    venv = SwarmVecEnv(num_swarms=2, seed=0)
    for call in (lambda: venv.get_attr("agent", indices=indices),
                 lambda: venv.env_method("episode_metrics", indices=indices),
                 lambda: venv.env_is_wrapped(object, indices=indices)):
        expect_error(call, "indices")


@pytest.mark.parametrize("indices", [3, np.int64(3), [3, 40], range(3, 5), np.array([3]),
                                     torch.tensor([3]), (k for k in [3])])
def test_vec_env_takes_every_integer_form_of_indices(indices):
    from swarm_env.envs.vec_env import SwarmVecEnv

    agents = SwarmVecEnv(num_swarms=2, seed=0).get_attr("agent", indices=indices)
    assert agents[0] == "uav_4" and (len(agents) == 1 or agents[1] == "uav_5")


# ------------------------------------- defect 14: sizes above what memory can hold
@pytest.mark.parametrize("make", [
    lambda n: SwarmEngine(make_config(), n),
    lambda n: __import__("swarm_env.envs.vec_env", fromlist=["x"]).SwarmVecEnv(num_swarms=n),
    lambda n: __import__("swarm_env.envs.torchrl", fromlist=["x"]).SwarmTorchRLEnv(
        num_swarms=n),
], ids=["engine", "vec_env", "torchrl"])
@pytest.mark.parametrize("num_swarms", [10 ** 6, 10 ** 7, 3 * 10 ** 5])
def test_a_swarm_count_beyond_memory_names_the_field_and_its_memory(make, num_swarms):
    expect_error(lambda: make(num_swarms), "num_swarms", "[1, 116508]", "GiB")


def test_the_swarm_bound_counts_uavs_so_small_swarms_may_be_more():
    from swarm_env.sim.inputs import MAX_ENGINE_UAVS

    expect_error(lambda: SwarmEngine(make_config(rows=2, cols=2), MAX_ENGINE_UAVS // 4 + 1),
                 "num_swarms", f"[1, {MAX_ENGINE_UAVS // 4}]")
    expect_error(lambda: SwarmEngine(make_config(), 3e5), "num_swarms")


@pytest.mark.parametrize("make", [
    lambda s: swarm_env.parallel_env(render_mode="rgb_array", render_size=s),
    lambda s: __import__("swarm_env.envs.vec_env", fromlist=["x"]).SwarmVecEnv(
        num_swarms=1, render_mode="rgb_array", render_size=s),
], ids=["parallel_env", "vec_env"])
@pytest.mark.parametrize("size", [10 ** 6, 8193, 63, 256.0, True])
def test_a_render_size_out_of_range_names_the_field(make, size):
    expect_error(lambda: make(size), "render_size", "[64, 8192]")


def test_the_smallest_render_size_as_a_numpy_integer_renders_that_frame():
    env = swarm_env.parallel_env(render_mode="rgb_array", render_size=np.int64(64))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0


@pytest.mark.parametrize("layer", ["raw", "shift", "residual"])
@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_torchrl_steps_a_requires_grad_action_as_its_values(layer, backend):
    pytest.importorskip("torchrl")
    from swarm_env.envs.torchrl import SwarmTorchRLEnv

    rewards = []
    for grad in (False, True):
        env = SwarmTorchRLEnv(num_swarms=2, seed=0, backend=backend, action_layer=layer)
        td = env.reset()
        shape = env.full_action_spec["uav", "action"].shape
        values = torch.tensor(actions_of(tuple(shape)))
        td["uav", "action"] = values.clone().requires_grad_(grad)
        rewards.append(env.step(td)["next", "uav", "reward"].detach())
    torch.testing.assert_close(rewards[1], rewards[0], rtol=0, atol=0)


# --------------------------------- defect 13: JSON nested past the parser, everywhere
def test_every_json_reader_names_a_file_nested_past_the_parser(tmp_path):
    from swarm_env.envs.layers.registry import layer_from_json
    from swarm_env.evaluation.seed_report import load_report
    from swarm_env.training.sb3.config import load_config
    from swarm_env.validation import read_json

    nested = tmp_path / "model.json"
    nested.write_text('{"train": ' + "[" * 100_000 + "]" * 100_000 + "}")
    readers = [lambda p: read_json(p, "file"), layer_from_json, load_config, load_report]
    if importlib.util.find_spec("benchmarl"):
        from swarm_env.training.benchmarl.export import read_model_info
        readers.append(lambda p: read_model_info(p.parent))
    for read in readers:
        expect_error(lambda read=read: read(nested), str(nested), "recursion")
