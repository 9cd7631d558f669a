"""The CCC reference policy through the env, and the ccc_policy.py command."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import load_script

import swarm_env
from swarm_env.config import make_config
from swarm_env.evaluation.metrics import fill_time_bound, strike_summary
from swarm_env.evaluation.runner import run_scenario
from swarm_env.policies import CCCPolicy, NoRepairPolicy, RandomPolicy
from swarm_env.scenarios import SCENARIOS, scenario_kwargs

ROOT = Path(__file__).resolve().parents[1]


def run(scenario, seed, **overrides):
    kwargs = scenario_kwargs(scenario, seed, **overrides)
    return run_scenario(CCCPolicy(make_config(**kwargs)), scenario, seed, record=True,
                       **overrides)


@pytest.fixture(scope="module")
def paper():
    return run("paper", 0)


def test_consensus_from_formed_holds_velocity_and_formation():
    """Random-phase disturbances, 30 s: |v - 4| <= 2% per axis, formation error < 1%.

    Measured: 1.8% worst velocity error (the 0.1 sin disturbance through the a1 = 1
    velocity loop), 0.3-0.4% formation error.
    """
    env = swarm_env.parallel_env(max_cycles=300)
    policy = CCCPolicy.for_env(env)
    observations, _ = env.reset(seed=3)
    policy.reset()
    worst_v, worst_form = 0.0, 0.0
    while env.agents:
        observations, *_ = env.step(policy.act(observations, env))
        v = env.engine.state[0, :, 3:5]
        worst_v = max(worst_v, np.abs(v - 4.0).max())
        worst_form = max(worst_form, env.engine.formation_error_pct()[0])
    assert worst_v <= 0.02 * 4.0
    assert worst_form < 1.0


def test_consensus_from_eq_31_converges(paper):
    """From the eq. 31 scatter: velocity within 2% by 30 s, altitude within 1 m by 100 s.

    Measured: 24.6 s and 87.4 s (altitude gains b1 = b2 = 0.05 give a ~20 s time constant).
    """
    tr = paper.trace.arrays()
    t = tr["time"]
    settle_v = np.abs(tr["velocity"][..., :2] - 4.0).max(axis=(1, 2))
    settle_z = np.abs(tr["position"][..., 2] - 100.0).max(axis=1)
    window = (t >= 30.0) & (t < 120.0)
    assert settle_v[window].max() <= 0.08
    assert settle_z[(t >= 100.0) & (t < 120.0)].max() <= 1.0
    assert tr["formation_error_pct"][(t > 60) & (t < 120)].max() < 1.0


def test_paper_scenario_repairs_uav_26_hole_with_uav_1(paper):
    m = paper.metrics
    assert m["uavs_lost"] == 1 and m["strikes"][0]["uavs"] == ["uav_26"]
    first = paper.plans[0]
    assert first.uav == 0 and first.slot == 25  # UAV 1 fills UAV 26's slot
    tr = paper.trace.arrays()
    t = tr["time"]
    after = t > 120.0
    assert tr["holes"][-1] == 0 and tr["coverage"][-1] >= 0.99
    assert all(tr["connected"])
    assert np.isfinite(tr["position"]).all() and np.isfinite(tr["attitude"]).all()
    assert np.abs(np.where(tr["alive"][after][..., None], tr["attitude"][after], 0)).max() < 0.6
    assert tr["slot"][-1][0] == 25  # topology reconstruction: UAV 1 owns slot 26 now
    # Reconfiguration time: measured 16.1 s; t_b = 15.85 s to the slot centre, and no
    # UAV at 8 m/s can enter the 0.5 m fill radius before 15.65 s.
    rec = m["strikes"][0]["reconfiguration_time"]
    bound = fill_time_bound(np.array([10.0, 40.0]), np.array([4.0, 4.0]), 8.0, 0.5)
    assert rec >= first.duration >= bound
    assert rec < first.duration + 3.0
    errors = strike_summary(paper)["max_tracking_error"]
    assert errors[0]["horizontal"] < 1.0  # paper: below the safe distance


@pytest.mark.parametrize("scenario, seed", [("several", 10_000), ("several", 10_003),
                                            ("overload", 10_001), ("overload", 10_002),
                                            ("cluster", 10_000)])
def test_several_holes_and_overload_end_hole_free_without_collision(scenario, seed):
    result = run(scenario, seed)
    tr = result.trace.arrays()
    assert tr["holes"][-1] == 0 and tr["coverage"][-1] >= 0.99
    assert result.metrics["collision_events"] == 0
    assert result.metrics["min_distance"] >= 1.0
    assert result.metrics["unrestored_strikes"] == 0
    kinds = {e["event"] for e in result.events}
    assert ("overload" in kinds) == (scenario == "overload")


def test_a_repair_uav_that_would_split_the_graph_waits():
    """UAVs 3 and 8 struck: UAV 1 is then the only link of UAV 2, so UAV 2 goes first."""
    env = swarm_env.parallel_env(strikes=[(2.0, ["uav_3", "uav_8"])], max_cycles=250)
    policy = CCCPolicy.for_env(env)
    observations, _ = env.reset(seed=1)
    policy.reset()
    while env.agents:
        observations, *_ = env.step(policy.act(observations, env))
    first, second = policy.history
    assert first.uav == 1 and first.t_start == pytest.approx(2.0)
    assert second.uav == 0 and second.t_start > first.t_start
    assert env.episode_metrics()["unrestored_strikes"] == 0


def test_policy_rejects_thrust_torque_envs():
    with pytest.raises(ValueError, match="acceleration"):
        CCCPolicy(make_config(action_mode="thrust_torque"))


def test_scenarios_are_deterministic_and_named():
    assert scenario_kwargs("several", 5) == scenario_kwargs("several", 5)
    assert scenario_kwargs("several", 5) != scenario_kwargs("several", 6)
    for name in SCENARIOS:
        swarm_env.parallel_env(**scenario_kwargs(name, 1))
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario_kwargs("nope", 0)


def test_ccc_policy_eval_command_runs(tmp_path):
    """The README's main job, end to end, as a user runs it (about 8 s)."""
    out = tmp_path / "paper.json"
    proc = subprocess.run(
        [sys.executable, "baselines/ccc_policy.py", "--eval", "--json", str(out),
         "--plot", str(tmp_path / "figs")],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "the paper's figures next to ours" in proc.stdout
    report = json.loads(out.read_text())
    assert {"scenario", "seeds", "settings", "episodes", "summary",
            "paper_comparison"} <= set(report)
    plan = report["episodes"][0]["plans"][0]
    assert {"t_b", "heading_deg", "leap_height", "zd", "xd", "yd"} <= set(plan)
    eq33 = [r for r in report["paper_comparison"] if "eq. 33" in r["quantity"]][0]
    assert eq33["reproduces"] is True
    assert len(list((tmp_path / "figs").glob("*.png"))) >= 7


def test_ccc_policy_run_several_episodes(tmp_path):
    ccc_policy = load_script("baselines/ccc_policy.py")
    report = ccc_policy.run("single", episodes=2, seed=10_000, json_path=str(tmp_path / "r.json"),
                            progress=False, quiet=True)
    assert len(report["episodes"]) == 2
    assert report["summary"]["unrestored_strikes"]["mean"] == 0


@pytest.mark.parametrize("args, message", [
    ([], "pass --eval"), (["--eval", "--episodes", "0"], "must be >= 1"),
    (["--eval", "--scenario", "nope"], "invalid choice"),
    (["--eval", "--control-dt", "-1"], "control-dt"),
])
def test_ccc_policy_bad_arguments(args, message):
    proc = subprocess.run([sys.executable, "baselines/ccc_policy.py", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and message in proc.stderr


def test_no_repair_baseline_leaves_the_hole_open():
    result = run_scenario(NoRepairPolicy(make_config(**scenario_kwargs("single", 10_000))),
                         "single", 10_000)
    assert result.metrics["unrestored_strikes"] == 1
    assert result.plans == []
    assert result.metrics["hole_seconds"] > 25.0  # the hole stays open from 5 s to 35 s


def test_random_policy_is_seeded():
    env = swarm_env.parallel_env(max_cycles=5)
    env.reset(seed=0)
    a, b = RandomPolicy.for_env(env, seed=3), RandomPolicy.for_env(env, seed=3)
    first, second = a.act({}, env), b.act({}, env)
    assert all(np.array_equal(first[k], second[k]) for k in first)
