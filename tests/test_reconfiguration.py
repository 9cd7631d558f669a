"""The Fig. 13 comparison policies through the env (whole-formation, PSO, RRT, collocation)."""

import numpy as np
import pytest

import swarm_env
from swarm_env.config import make_config
from swarm_env.evaluation.runner import run_scenario
from swarm_env.planning import PSOSettings, RRTSettings, plan_straight
from swarm_env.policies.reconfiguration import (
    CollocationPolicy,
    PSOPolicy,
    ReconfigurationPolicy,
    ReconfigurationSettings,
    RRTPolicy,
    WholeFormationPolicy,
)
from swarm_env.scenarios import scenario_kwargs

PLANNED = {  # the paper's PSO and RRT settings, seeded
    "whole-formation": WholeFormationPolicy,
    "pso": lambda config, seed: PSOPolicy(config, PSOSettings(seed=seed)),
    "rrt": lambda config, seed: RRTPolicy(config, RRTSettings(seed=seed)),
    "collocation": CollocationPolicy,
}
LENGTH = {"single": 200, "several": 250}  # control steps: strikes at 5 s, restored by ~15 s


def run(method, scenario, seed=10_000, **overrides):
    config = make_config(**scenario_kwargs(scenario, seed, **overrides))
    make = PLANNED[method]
    policy = make(config, seed) if method in ("pso", "rrt") else make(config)
    return policy, run_scenario(policy, scenario, seed, record=True, **overrides)


@pytest.mark.parametrize("scenario", ["single", "several"])
@pytest.mark.parametrize("method", PLANNED)
def test_each_method_fills_every_hole_without_collision(method, scenario):
    policy, result = run(method, scenario, max_cycles=LENGTH[scenario])
    tr = result.trace.arrays()
    m = result.metrics
    assert tr["holes"][-1] == 0 and tr["coverage"][-1] >= 0.99
    assert m["unrestored_strikes"] == 0
    assert m["collision_events"] == 0 and m["min_distance"] >= 1.0
    plan = [e for e in result.events if e["event"] == "plan"]
    assert len(plan) == 1 and plan[0]["feasible"], plan
    # every mover arrived and rejoined the formation; the planner's time was recorded
    kinds = [e["event"] for e in result.events]
    assert kinds.count("rejoined_formation") == plan[0]["movers"]
    assert policy.planning_time > 0
    # the whole-formation family moves more UAVs than there are holes (CCC moves one each)
    assert plan[0]["movers"] > len(m["strikes"][0]["uavs"])


def test_single_hole_is_restored_within_the_planned_time_plus_settling():
    """Single hole: restored within the plan's T plus 2 s of settling (measured 4.5 s)."""
    policy, result = run("whole-formation", "single", max_cycles=LENGTH["single"])
    rec = result.metrics["strikes"][0]["reconfiguration_time"]
    assert 0.5 * policy.plans[0].duration < rec < policy.plans[0].duration + 2.0


def test_repeated_strikes_are_replanned_and_restored():
    policy, result = run("whole-formation", "repeated")
    assert result.metrics["unrestored_strikes"] == 0
    assert result.metrics["collision_events"] == 0
    assert len(policy.plans) == 3


def test_the_policy_acts_from_the_state_vector_and_the_links_alone():
    env = swarm_env.parallel_env(**scenario_kwargs("single", 10_000, max_cycles=80))
    env.reset(seed=10_000)
    policy = WholeFormationPolicy.for_env(env)
    while env.agents:
        actions = policy(env.state(), env.geometry.adjacency)
        assert actions.shape == (36, 3) and np.isfinite(actions).all()
        assert np.abs(actions).max() <= 1.0
        env.step({a: actions[int(a.split("_")[1]) - 1] for a in env.agents})
    assert policy.plans and policy.history[0].reference(6.0)[0].shape == (3,)


def test_a_custom_planner_plugs_into_the_same_execution_layer():
    calls = []

    def planner(problem):
        calls.append(problem.count)
        return plan_straight(problem)

    config = make_config(**scenario_kwargs("single", 10_000, max_cycles=120))
    policy = ReconfigurationPolicy(config, planner, method="mine")
    result = run_scenario(policy, "single", 10_000, max_cycles=120)
    assert calls == [5] and result.events[0]["method"] == "mine"


def test_bad_settings_and_configs_raise():
    with pytest.raises(ValueError, match="a_max"):
        ReconfigurationSettings(a_max=0.0).validate()
    with pytest.raises(ValueError, match="acceleration"):
        WholeFormationPolicy(make_config(action_mode="thrust_torque"))
    with pytest.raises(ValueError, match="v_max"):
        WholeFormationPolicy(make_config(formation_velocity=(6.0, 6.0)))
    with pytest.raises(TypeError, match="callable"):
        ReconfigurationPolicy(make_config(), planner=None)
