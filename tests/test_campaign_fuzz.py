"""Fuzzed configs, actions and seeds: every input works (and the env stays finite) or gets
the documented error, a ValueError/TypeError naming the field, agent or seed, with
nothing changed (docs/errors.md)."""

import numpy as np
import pytest
from conftest import expect_error

import swarm_env
from swarm_env.config import EnvConfig

ODD_VALUES = [np.int64(3), np.float64(2.5), np.float32(7.0), True, False, None, "x", "5",
              float("nan"), float("inf"), -float("inf"), -1, 0, 1e300, -1e300, 1e-300,
              [1, 2], (3.0,), {"a": 1}, np.array([1.0, 2.0]), 10**30, 2]
FIELDS = [f for f in EnvConfig.__dataclass_fields__
          if f not in ("reward", "quad", "attitude", "strikes")]
NESTED = {"quadrotor": ["mass", "gravity", "inertia", "drag", "arm_length"],
          "attitude_gains": ["h", "k", "robust", "sat_width"],
          "reward_weights": ["coverage", "holes", "repair"],
          "strikes": ["rate", "uavs_per_strike", "targeting", "start_time", "max_strikes",
                      "region", "schedule"]}
TRIALS = 150


def _fuzzed_configs(trials: int) -> list[tuple[dict, str]]:
    """Random (field or nested field) x odd value: keyword arguments and the field name."""
    rng = np.random.default_rng(0)
    out = []
    for _ in range(trials):
        value = ODD_VALUES[rng.integers(len(ODD_VALUES))]
        if rng.random() < 0.7:
            name = FIELDS[rng.integers(len(FIELDS))]
            out.append(({name: value}, name))
        else:
            outer = list(NESTED)[rng.integers(len(NESTED))]
            inner = NESTED[outer][rng.integers(len(NESTED[outer]))]
            out.append(({outer: {inner: value}}, inner))
    return out


@pytest.mark.parametrize("kwargs, field", _fuzzed_configs(TRIALS),
                         ids=lambda x: repr(x)[:60] if isinstance(x, dict) else "")
def test_a_fuzzed_config_works_or_names_its_field(kwargs, field):
    try:
        env = swarm_env.parallel_env(max_cycles=5, **kwargs)
    except (ValueError, TypeError) as exc:
        assert field in str(exc), f"error does not name {field!r}: {exc}"
        return
    env.reset(seed=0)
    for _ in range(5):
        if not env.agents:
            break
        obs, rew, *_ = env.step({a: np.ones(env.action_space(a).shape) for a in env.agents})
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())


# (action for uav_1, what must happen): "reject" = an error naming uav_1, nothing changed
ODD_ACTIONS = [
    (np.array(["a", "b", "c"]), "reject"), (["x", "y", "z"], "reject"), ({"a": 1}, "reject"),
    (np.array([1j, 0, 0]), "reject"), (np.array([np.nan, 0, 0]), "reject"),
    (np.array([0, np.inf, 0]), "reject"), (np.zeros(2), "reject"), (np.zeros(4), "reject"),
    (np.zeros((3, 1)), "reject"), (5.0, "reject"), (object(), "reject"),
    ([0.1, "a", 0.3], "reject"), (None, "accept"), (np.array([True, False, True]), "accept"),
    (np.array([3, -7, 1]), "accept"), (np.array([1e300, -1e300, 0.0]), "accept"),
    ([0.1, 0.2, 0.3], "accept"), (np.float32([0.5, 0.5, 0.5]), "accept"),
]
ACTION_IDS = [f"{k}-{want}" for k, (_, want) in enumerate(ODD_ACTIONS)]


@pytest.mark.parametrize("action, want", ODD_ACTIONS, ids=ACTION_IDS)
def test_an_odd_parallel_action_is_used_or_refused_naming_the_agent(action, want):
    env = swarm_env.parallel_env(max_cycles=10)
    env.reset(seed=0)
    before = [x.copy() for x in env.unwrapped.engine.backend.arrays]
    try:
        obs, *_ = env.step({"uav_1": action})
    except (ValueError, TypeError) as exc:
        assert want == "reject" and "uav_1" in str(exc), f"unexpected error: {exc}"
        after = env.unwrapped.engine.backend.arrays
        assert all(np.array_equal(a, b) for a, b in zip(before, after)), "state changed"
        env.step({})  # and the env goes on
        return
    assert want == "accept", "accepted an action that must be refused"
    assert all(np.isfinite(o).all() for o in obs.values())


@pytest.mark.parametrize("action, want", [a for a in ODD_ACTIONS if a[0] is not None],
                         ids=[i for i, a in zip(ACTION_IDS, ODD_ACTIONS) if a[0] is not None])
def test_an_odd_aec_action_is_used_or_refused_at_that_agents_turn(action, want):
    env = swarm_env.env(max_cycles=10)
    env.reset(seed=0)
    try:
        env.step(action)
    except (ValueError, TypeError) as exc:
        assert want == "reject" and "uav_1" in str(exc), f"unexpected error: {exc}"
        assert env.agent_selection == "uav_1"
        env.step(np.zeros(3))  # a good action at the same turn goes through
        assert env.agent_selection == "uav_2"
        return
    assert want == "accept", "accepted an action that must be refused"


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, True, "3", [1], float("nan")], ids=repr)
def test_a_bad_seed_is_refused_naming_it(seed):
    expect_error(lambda: swarm_env.parallel_env().reset(seed=seed), "seed")


@pytest.mark.parametrize("seed", [0, np.int64(5), np.uint32(7), 2**63 - 1, None], ids=repr)
def test_a_good_seed_is_taken(seed):
    obs, _ = swarm_env.parallel_env().reset(seed=seed)
    assert len(obs) == 36


def test_the_engine_checks_every_seed_before_it_resets_any_swarm():
    engine = swarm_env.SwarmEngine(swarm_env.make_config(), 2)
    engine.reset(seeds=0)
    for _ in range(20):
        engine.step(np.zeros((2, 36, 3)))
    state, steps = engine.state.copy(), engine.steps.copy()
    for seeds in ([5, -1], 1.5, "x", [1, 2, 3], [True, 2]):
        expect_error(lambda s=seeds: engine.reset(seeds=s), "seed")
    assert np.array_equal(state, engine.state) and np.array_equal(steps, engine.steps)
    assert (engine.steps == 20).all()
