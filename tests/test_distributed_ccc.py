"""Distributed CCC and the local scripted rule: they restore what the oracle restores on
perfect links, they act on local information only, and the auction resolves conflicts."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import swarm_env
from swarm_env.config import make_config
from swarm_env.control.repair import plan_repair
from swarm_env.evaluation.runner import run_episode, run_scenario
from swarm_env.policies import auction
from swarm_env.policies.belief_repair import flight_reference
from swarm_env.policies.distributed_ccc import DistributedCCCPolicy, DistributedCCCSettings
from swarm_env.policies.local_scripted import LocalScriptedPolicy
from swarm_env.policies.registry import make_policy
from swarm_env.scenarios import SUITE, scenario_kwargs

HOLE_SECONDS_TOLERANCE = 1.1
"""Distributed CCC's hole-seconds on perfect links are at most this times the oracle's:
measured on all 20 held-out seeds of single, several, cluster, leading and repeated
(docs/communication.md). Overload is the exception: every strike restored by both, but
up to 1.25 x the oracle's hole-seconds on a seed (seed 10005; mean 1.01); seed 10000
holds the tolerance."""


def _episode(method: str, scenario: str, seed: int):
    kwargs = scenario_kwargs(scenario, seed)
    return run_episode(make_policy(method, make_config(**kwargs)), kwargs, seed,
                       scenario=scenario)


@pytest.mark.parametrize("name", SUITE)
def test_distributed_ccc_restores_what_the_oracle_restores_on_perfect_links(name):
    scenario = f"local-{name}"
    oracle = _episode("ccc", scenario, 10_000).metrics
    mine = _episode("distributed-ccc", scenario, 10_000).metrics
    assert mine["unrestored_strikes"] == oracle["unrestored_strikes"] == 0
    assert mine["hole_seconds_after_strike"] <= \
        HOLE_SECONDS_TOLERANCE * oracle["hole_seconds_after_strike"]
    assert mine["collision_events"] == 0


TRUTH = ("owner", "holes", "assigned", "adjacency", "target", "cut", "connected",
         "partitions", "slot_world", "origin", "coverage", "best_overlap")


def test_distributed_ccc_never_reads_the_truth():
    """Scrambling every field of the sim's truth (owners, holes, matching, links, target)
    leaves the actions unchanged, at a step where a repair is being planned."""
    env = swarm_env.parallel_env(**scenario_kwargs("local-several", 10_000))
    env.reset(seed=10_000)
    policy = DistributedCCCPolicy(env.unwrapped.config)
    policy.reset()
    rng = np.random.default_rng(0)
    checked = 0
    while env.agents and env.unwrapped.geometry.time < 6.0:
        g = env.unwrapped.geometry
        if g.time >= 4.95:  # the strike at 5 s and the flights it starts
            fields = g._asdict()
            fields = {k: (rng.permutation(v.reshape(-1)).reshape(v.shape) if k in TRUTH
                          else np.array(v)) for k, v in fields.items()}
            twin = copy.deepcopy(policy)
            scrambled = twin.step(type(g)(**fields))
            actions = policy.step(g)
            np.testing.assert_array_equal(actions, scrambled)
            np.testing.assert_array_equal(policy.flights.slot, twin.flights.slot)
            checked += 1
        else:
            actions = policy.step(g)
        env.step(policy.tracker.for_agents(actions, env.agents))
    assert checked >= 10 and (policy.flights.slot >= 0).sum() == 3


def test_no_uav_flies_to_a_hole_before_its_news_can_have_reached_it():
    """Latency 5 steps per hop: the hole at slot 26 (row 4, col 1) is sensed by its grid
    neighbours, 4 hops from the trailing corner's UAV 1; the repair cannot start before
    5 s + 4 x 0.5 s, and does start once the news is there."""
    kwargs = scenario_kwargs("local-single", 10_000, comm={"latency": 5})
    assert kwargs["strikes"] == [(5.0, [26])]
    result = run_episode(DistributedCCCPolicy(make_config(**kwargs)), kwargs, 10_000)
    starts = [(p.uav, p.slot, p.t_start) for p in result.plans]
    assert starts and starts[0][:2] == (0, 25)
    assert 7.0 - 1e-9 <= starts[0][2] <= 7.5


@pytest.mark.parametrize("scenario", ["lossy", "partitioned"])
def test_distributed_ccc_repairs_under_loss_and_partitions(scenario):
    result = _episode("distributed-ccc", scenario, 10_000)
    assert result.metrics["unrestored_strikes"] == 0
    assert result.metrics["collision_events"] == 0


@pytest.mark.parametrize("seed", [10_005, 10_007, 10_010])
def test_distributed_ccc_restores_every_overload_strike(seed):
    # 10005, 10010: an isolated corner UAV's vacated slot stayed believed owned (nobody
    # within sensing range); 10007: the formation drifted 0.9 m off the plan while seven
    # UAVs were away, and three repair UAVs hovered at the plan's slot outside the fill
    # radius. Both left one strike unrestored before.
    result = _episode("distributed-ccc", "local-overload", seed)
    assert result.metrics["unrestored_strikes"] == 0
    assert result.metrics["holes_final"] == 0
    assert result.metrics["collision_events"] == 0


def test_distributed_ccc_restores_under_latency():
    # 5 steps per hop: eq. 13 on the sender's own dead reckoning oscillated and nobody
    # restored (0/20); with the reference prediction the formation holds, and a UAV that
    # lost its hole flies back to its slot (seed 10000 kept a hole at its slot before).
    result = _episode("distributed-ccc", "delayed", 10_000)
    assert result.metrics["unrestored_strikes"] == 0
    assert result.metrics["collision_events"] == 0


def test_a_uav_listed_on_two_slots_holds_only_the_newest():
    from swarm_env.sim.knowledge import current_owners
    # 4 UAVs, 4 slots; believer 0 lists UAV 0 on slot 0 (stamp 11.4) and on slot 3 (15)
    owner = np.array([[0, 1, -1, 0], [2, 1, 0, 3], [0, 1, 2, 3], [0, 1, 2, 3]])
    stamp = np.array([[11.4, 3.0, 5.0, 15.0], [1.0] * 4, [1.0] * 4, [0.0] * 4])
    out = current_owners(owner, stamp)
    np.testing.assert_array_equal(out, [[-1, 1, -1, 0], *owner[1:]])


def test_local_scripted_flies_each_surplus_uav_to_its_own_matched_hole():
    result = run_scenario(make_policy("local-scripted", make_config(
        **scenario_kwargs("local-single", 10_000))), "local-single", 10_000)
    assert [(p.uav, p.slot) for p in result.plans] == [(0, 25)]
    assert result.metrics["unrestored_strikes"] == 0


def test_the_auction_keeps_the_earlier_arrival_and_drops_the_dead_and_the_superseded():
    own = auction.empty_claims((2, 3))
    own = auction.Claims(own.eta.copy(), own.winner.copy(), own.stamp.copy())
    own.eta[0, 1], own.winner[0, 1], own.stamp[0, 1] = 12.0, 1, 5.0
    incoming = auction.empty_claims((2, 3))
    incoming = auction.Claims(incoming.eta.copy(), incoming.winner.copy(),
                              incoming.stamp.copy())
    incoming.eta[0, 1], incoming.winner[0, 1], incoming.stamp[0, 1] = 9.0, 0, 4.0
    merged = auction.merge(own, incoming)
    assert merged.winner[0, 1] == 0 and merged.eta[0, 1] == 9.0  # earlier arrival wins
    holes = np.ones((2, 3), dtype=bool)
    alive = np.array([[True, False], [True, True]])  # UAV 0 believes UAV 1 struck
    ok = auction.admissible(own, holes, alive, np.array([-1, -1]), 6.0, 5.0)
    assert not ok[0, 1]
    twice = auction.Claims(own.eta.copy(), own.winner.copy(), own.stamp.copy())
    twice.eta[0, 2], twice.winner[0, 2], twice.stamp[0, 2] = 20.0, 1, 7.0
    kept = auction.drop_superseded(twice)
    assert kept.winner[0, 1] == -1 and kept.winner[0, 2] == 1  # UAV 1's newer claim


def test_flight_reference_is_the_repair_plan_reference():
    plan = plan_repair(3, 20, 5.0, np.array([1.0, 2.0, 100.0]), np.array([30.0, 40.0, 100.0]),
                       np.array([4.0, 4.0]), 8.0, 20.0, max_climb_rate=8.0)
    from swarm_env.policies.belief_repair import Flights
    f = Flights(np.array([plan.slot]), np.array([plan.t_start]), np.array([plan.duration]),
                np.array([plan.start]), np.array([plan.velocity]), np.array([plan.leap_height]))
    for t in (4.0, 5.0, 7.3, plan.t_start + plan.duration, 30.0):
        ours = flight_reference(f, t, np.array([4.0, 4.0]))
        for a, b in zip(ours, plan.reference(t)):
            np.testing.assert_allclose(a[0], b, atol=1e-12)


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="comm.knowledge"):
        DistributedCCCPolicy(make_config())
    with pytest.raises(ValueError, match="comm.knowledge"):
        LocalScriptedPolicy(make_config())
    with pytest.raises(ValueError, match="claim_timeout"):
        DistributedCCCSettings(claim_timeout=-1.0).validate()
    with pytest.raises(ValueError, match="cut_penalty"):
        DistributedCCCSettings(cut_penalty=-1.0).validate()
