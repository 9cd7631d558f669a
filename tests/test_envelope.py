"""The flight envelope: below the ground a UAV has crashed, far from its slot it has left;
either way it dies with the cause in the infos and the episode metrics."""

import numpy as np
import pytest

import swarm_env
from swarm_env.evaluation.runner import run_scenario
from swarm_env.policies import CCCPolicy
from swarm_env.scenarios import scenario_kwargs


def _play(env, action):
    causes = {}
    while env.agents:
        _, _, terms, _, infos = env.step({a: action for a in env.agents})
        causes.update({a: infos[a]["death"] for a, t in terms.items() if t})
    return causes


def test_a_uav_without_thrust_falls_and_crashes_on_the_ground():
    env = swarm_env.parallel_env(action_mode="thrust_torque", max_cycles=100)
    env.reset(seed=0)
    causes = _play(env, np.array([-1.0, 0.0, 0.0, 0.0]))  # U1 = 0: free fall from 100 m
    assert set(causes.values()) == {"crashed"} and len(causes) == 36
    m = env.episode_metrics()
    assert (m["crashed"], m["struck"], m["out_of_bounds"], m["uavs_lost"]) == (36, 0, 0, 36)
    assert 4.0 < m["time"] < 5.0  # sqrt(2 * 100 m / 9.8 m/s^2) = 4.5 s, minus drag effects


def test_a_uav_far_from_its_slot_leaves_the_envelope():
    env = swarm_env.parallel_env(envelope_radius=30.0, max_cycles=100)
    env.reset(seed=0)
    causes = {}
    while env.agents:
        actions = {a: np.array([1.0, -1.0, 0.0]) for a in ("uav_1", "uav_2") if a in env.agents}
        _, _, terms, _, infos = env.step(actions)
        causes.update({a: infos[a]["death"] for a, t in terms.items() if t})
    assert causes == {"uav_1": "out_of_bounds", "uav_2": "out_of_bounds"}
    assert env.episode_metrics()["out_of_bounds"] == 2


def test_none_switches_the_envelope_off():
    env = swarm_env.parallel_env(action_mode="thrust_torque", max_cycles=60, ground_level=None,
                                 envelope_radius=None)
    env.reset(seed=0)
    assert _play(env, np.array([-1.0, 0.0, 0.0, 0.0])) == {}
    assert (env.geometry.pos[:, 2] < -50).all()  # still flying, under the ground


def test_random_actions_for_3000_steps_stay_inside_the_envelope():
    """Random commands climb (docs/design.md, section 7): the envelope ends each UAV once it
    is more than envelope_radius from its slot, so nothing flies off to kilometres."""
    env = swarm_env.parallel_env(initial="scatter", max_cycles=3000)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    radius, farthest = env.config.envelope_radius, 0.0
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
        g = env.geometry
        farthest = max(farthest, float(g.slot_distance[g.alive].max(initial=0.0)))
    assert farthest <= radius + 8.0  # one control step of flight at most beyond it
    assert np.abs(env.geometry.pos).max() < 1000.0
    assert env.episode_metrics()["out_of_bounds"] > 0


@pytest.mark.parametrize("scenario", ["several", "leading", "overload"])
def test_ccc_never_trips_the_envelope(scenario):
    config = swarm_env.make_config(**scenario_kwargs(scenario, 10_000))
    result = run_scenario(CCCPolicy(config), scenario, 10_000)
    assert result.metrics["crashed"] == result.metrics["out_of_bounds"] == 0
