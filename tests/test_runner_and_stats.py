"""The one episode loop feeds every policy the env's observations; the one statistics module
gives known values."""

import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

import swarm_env
from swarm_env.evaluation import stats
from swarm_env.evaluation.runner import evaluate, run_episode, run_scenario
from swarm_env.policies import CCCPolicy
from swarm_env.policies.base import Policy

KWARGS = {"rows": 3, "cols": 3, "max_cycles": 25, "strikes": [(0.5, ["uav_5"])]}


class Recorder:
    """Hovers and remembers what the runner handed it."""

    def __init__(self):
        self.seeds, self.calls = [], []

    def reset(self, seed=None):
        self.seeds.append(seed)

    def act(self, observations, env):
        self.calls.append(({a: o.copy() for a, o in observations.items()}, list(env.agents)))
        return {a: np.zeros(3) for a in env.agents}


def test_the_runner_feeds_back_each_steps_observations_of_the_live_agents():
    policy = Recorder()
    assert isinstance(policy, Policy)
    result = run_episode(policy, KWARGS, seed=7)
    env = swarm_env.parallel_env(**KWARGS)
    observations, _ = env.reset(seed=7)
    for given, agents in policy.calls:
        assert list(given) == agents == list(env.agents)  # only the live agents
        for a in agents:
            np.testing.assert_array_equal(given[a], observations[a])
        observations, *_ = env.step({a: np.zeros(3) for a in env.agents})
    assert policy.seeds == [7] and len(policy.calls) == 25
    assert "uav_5" not in policy.calls[-1][1]  # struck at 0.5 s, never asked again
    assert result.metrics == env.episode_metrics()
    assert result.metrics["hole_seconds_after_strike"] > 0 and result.seed == 7


def test_scenarios_and_evaluate_use_the_scenario_seeds():
    built = []

    def make(config, seed):
        built.append((config.max_cycles, seed))
        return CCCPolicy(config)

    results = evaluate(make, "single", [10_000, 10_001], record_first=True, max_cycles=60)
    assert built == [(60, 10_000), (60, 10_001)]
    assert results[0].trace is not None and results[1].trace is None
    again = run_scenario(CCCPolicy(swarm_env.make_config(
        **results[1].env_kwargs)), "single", 10_001, max_cycles=60)
    assert again.metrics == results[1].metrics  # the same seeded strikes, the same episode


def test_estimate_rules_for_small_samples_and_missing_values():
    assert stats.estimate([]) == {"mean": None, "low": None, "high": None, "n": 0}
    assert stats.estimate([None, float("nan"), 3.0]) == {"mean": 3.0, "low": None,
                                                         "high": None, "n": 1}
    est = stats.estimate([1.0, 2.0, 3.0, 4.0])
    half = scipy_stats.t.ppf(0.975, 3) * np.std([1, 2, 3, 4], ddof=1) / 2
    assert est["mean"] == 2.5 and est["n"] == 4
    assert est["low"] == pytest.approx(2.5 - half) and est["high"] == pytest.approx(2.5 + half)
    assert stats.format_estimate(est, "{:.2f}") == f"2.50 [{2.5 - half:.2f}, {2.5 + half:.2f}]"
    assert stats.format_estimate(stats.estimate([1.0, 2.0]), "{:.1f}") == "1.5 (n = 2)"
    assert stats.format_estimate(stats.estimate([]), "{:.1f}") == "n/a"
    assert stats.format_number(16.099999999999994, "{:.1f}") == "16.1"


def test_iqm_matches_the_quartile_trimmed_mean():
    rng = np.random.default_rng(0)
    for n in (4, 5, 8, 13, 40):
        x = rng.normal(size=n)
        assert stats.iqm(x) == pytest.approx(scipy_stats.trim_mean(x, 0.25))
    assert stats.iqm([1, 2, 3, 100]) == 2.5
    assert math.isnan(stats.iqm([]))


def test_stratified_bootstrap_resamples_runs_within_each_task():
    scores = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]])  # 3 runs x 2 tasks
    point, low, high = stats.stratified_bootstrap(scores, np.mean, reps=500, seed=1)
    assert point == pytest.approx(11.0)
    assert low < point < high
    # every replicate keeps one value per run and task: its mean stays within the extremes
    assert 5.5 <= low and high <= 16.5
    assert stats.stratified_bootstrap(scores, np.mean, reps=500, seed=1) == (point, low, high)
    flat = stats.stratified_bootstrap(np.full((4, 3), 2.0), stats.iqm, reps=100)
    assert flat == (2.0, 2.0, 2.0)


def test_probability_of_improvement_counts_ties_half():
    assert stats.probability_of_improvement([1, 2], [0, 3]) == 0.5
    assert stats.probability_of_improvement([5, 5], [5, 5]) == 0.5
    assert stats.probability_of_improvement([3, 4], [1, 2]) == 1.0
    x, y = np.arange(10.0), np.arange(10.0) + 0.5
    u = scipy_stats.mannwhitneyu(x, y).statistic
    assert stats.probability_of_improvement(x, y) == pytest.approx(u / 100)


def test_mean_probability_of_improvement_averages_the_tasks_and_respects_the_direction():
    runs = np.array([[1.0, 9.0], [2.0, 8.0]])  # task 0: lower than the reference, task 1 higher
    reference = np.array([[5.0, 5.0]])
    assert stats.mean_probability_of_improvement(runs, reference, lower_is_better=True) == 0.5
    both_lower = np.array([[1.0, 1.0], [2.0, 2.0]])
    assert stats.mean_probability_of_improvement(both_lower, reference) == 1.0
    assert stats.mean_probability_of_improvement(both_lower, reference,
                                                 lower_is_better=False) == 0.0
    spread = stats.probability_of_improvement_interval(runs, reference, reps=200)
    assert spread["low"] <= spread["point"] <= spread["high"]
    assert stats.probability_of_improvement_interval(reference, runs)["low"] is None  # 1 run


def test_the_shared_report_helpers_format_intervals_and_tables():
    from swarm_env.evaluation.report import bootstrap_interval, format_interval, markdown_table

    one_run = bootstrap_interval(np.array([[3.0, 5.0]]), np.mean)
    assert one_run == {"point": 4.0, "low": None, "high": None}
    runs = bootstrap_interval(np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]]), np.mean)
    assert runs["point"] == pytest.approx(11.0)
    assert runs["low"] < runs["point"] < runs["high"]
    assert format_interval(one_run, "{:.1f}") == "4.0"
    assert format_interval((1.234, 1.0, float("nan")), "{:.2f}") == "1.23 [1.00, -]"
    assert format_interval({"point": 0.5, "low": 0.25, "high": 0.75}, "{:.2f}") == \
        "0.50 [0.25, 0.75]"
    assert markdown_table(["a", "b"], [["1", "2"]]) == ["| a | b |", "|---|---|", "| 1 | 2 |"]


def test_learning_statistics_agree_with_rliable():
    """IQM, the stratified-bootstrap interval and the probability of improvement are the
    statistics of rliable (Agarwal et al. 2021), the library MARL papers report with."""
    rliable_metrics = pytest.importorskip("rliable.metrics")
    rliable_library = pytest.importorskip("rliable.library")
    rng = np.random.default_rng(7)
    scores = rng.gamma(2.0, 1.0, size=(5, 6))  # 5 training runs x 6 scenarios
    other = rng.gamma(2.5, 1.0, size=(5, 6))
    assert stats.iqm(scores.reshape(-1)) == pytest.approx(
        rliable_metrics.aggregate_iqm(scores))
    point, low, high = stats.stratified_bootstrap(scores, stats.iqm, reps=20000, seed=3)
    points, intervals = rliable_library.get_interval_estimates(
        {"x": scores}, lambda x: np.array([rliable_metrics.aggregate_iqm(x)]), reps=20000,
        random_state=np.random.RandomState(3))
    assert point == pytest.approx(points["x"][0])
    # two independent bootstraps of the same statistic: the ends agree to Monte Carlo error
    width = intervals["x"][1, 0] - intervals["x"][0, 0]
    assert low == pytest.approx(intervals["x"][0, 0], abs=0.05 * width)
    assert high == pytest.approx(intervals["x"][1, 0], abs=0.05 * width)
    # rliable's P(X > Y), averaged over tasks: higher is better there
    ours = stats.mean_probability_of_improvement(scores, other, lower_is_better=False)
    assert ours == pytest.approx(rliable_metrics.probability_of_improvement(scores, other))
