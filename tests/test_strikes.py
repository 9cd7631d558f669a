"""Strike process: schedules, random modes, holes and the death contract."""

import numpy as np
import pytest
from conftest import make_engine

import swarm_env


def test_scheduled_strike_removes_exactly_the_named_uav_at_the_named_time():
    # no disturbance: the zero-action formation stays perfect, so coverage is exact
    env = swarm_env.parallel_env(strikes=[(2.0, ["uav_26"])], max_cycles=40,
                                 quadrotor={"disturbance_amplitude": 0.0})
    env.reset(seed=0)
    for step in range(1, 41):
        actions = {a: np.zeros(3) for a in env.agents}
        _, _, terms, truncs, infos = env.step(actions)
        t = infos["uav_1"]["metrics"]["time"]
        if step < 20:
            assert not any(terms.values()) and len(env.agents) == 36
            assert infos["uav_1"]["metrics"]["holes"] == 0
        elif step == 20:
            assert t == pytest.approx(2.0)
            assert [a for a, d in terms.items() if d] == ["uav_26"]
            assert "uav_26" not in env.agents and len(env.agents) == 35
            metrics = infos["uav_26"]["metrics"]
            assert metrics["holes"] == 1 and metrics["num_alive"] == 35
            # 35 target slots (trailing slot of UAV 1 dropped), one of them empty
            assert metrics["coverage"] == pytest.approx(34 / 35, abs=1e-6)
        else:
            assert "uav_26" not in terms and "uav_26" not in env.agents
    assert all(truncs.values()) and env.agents == []


def test_striking_the_trailing_corner_leaves_no_hole():
    engine = make_engine(strikes=[(0.5, [1])])
    for _ in range(5):
        engine.step(np.zeros((1, 36, 3)))
    assert not engine.alive[0, 0]
    assert engine.geometry.holes[0].sum() == 0
    assert engine.episode_metrics(0)["strikes"][0]["reconfiguration_time"] == 0.0


def test_schedule_accepts_names_and_numbers_and_several_uavs():
    engine = make_engine(strikes=[(0.2, ["uav_8", 15]), (0.3, "uav_22")])
    for _ in range(3):
        engine.step(np.zeros((1, 36, 3)))
    assert set(np.flatnonzero(~engine.alive[0]) + 1) == {8, 15, 22}
    assert engine.geometry.holes[0].sum() == 3


def _strike_victims(seed, **strikes):
    engine = make_engine(seed=seed, max_cycles=200, strikes=strikes)
    hits = []
    for _ in range(200):
        result = engine.step(np.zeros((1, 36, 3)))
        hits.extend((float(engine.time[0]), int(i)) for i in np.flatnonzero(result.died[0]))
    return hits, engine


def test_random_strikes_are_reproducible_and_respect_the_rate():
    a, _ = _strike_victims(3, rate=0.2, start_time=1.0)
    b, _ = _strike_victims(3, rate=0.2, start_time=1.0)
    c, _ = _strike_victims(4, rate=0.2, start_time=1.0)
    assert a == b and a != c
    assert all(t >= 1.0 for t, _ in a)
    counts = [len(_strike_victims(s, rate=0.2, start_time=0.0)[0]) for s in range(20)]
    assert 2.0 < np.mean(counts) < 6.0  # Poisson mean 0.2 * 20 s = 4


@pytest.mark.parametrize("seed", range(5))
def test_targeting_modes(seed):
    interior, _ = _strike_victims(seed, rate=1.0, uavs_per_strike=2, targeting="interior",
                                  max_strikes=4)
    for _, i in interior:
        assert 1 <= i % 6 <= 4 and 1 <= i // 6 <= 4
    region = (8, 9, 14, 15)
    hits, _ = _strike_victims(seed, rate=1.0, targeting="region", region=region)
    assert {i + 1 for _, i in hits} <= set(region) and len(hits) == 4
    cluster, engine = _strike_victims(seed, rate=0.01, uavs_per_strike=3,
                                      targeting="cluster", max_strikes=1, start_time=0.0)
    cluster = [i for _, i in cluster]
    if cluster:
        pos = engine.state[0, cluster, :2]
        spread = np.linalg.norm(pos[:, None] - pos[None], axis=-1).max()
        assert len(cluster) == 3 and spread < 21.0


def test_max_strikes_caps_the_random_process():
    hits, _ = _strike_victims(0, rate=5.0, max_strikes=2, uavs_per_strike=3)
    assert len(hits) == 6


def test_dead_agents_never_come_back_over_a_random_episode():
    env = swarm_env.parallel_env(strikes={"rate": 1.0, "uavs_per_strike": 2}, max_cycles=150)
    env.reset(seed=11)
    dead: set[str] = set()
    rng = np.random.default_rng(0)
    while env.agents:
        actions = {a: rng.uniform(-1, 1, 3) for a in env.agents}
        _, _, terms, _, _ = env.step(actions)
        assert not (set(terms) & dead), "a dead agent was stepped again"
        assert not (set(env.agents) & dead), "a dead agent came back"
        dead |= {a for a, d in terms.items() if d}
    assert len(dead) > 10


def _process(horizon=1e7, **strikes):
    from swarm_env.config import StrikeConfig
    from swarm_env.sim.strikes import StrikeProcess

    config = StrikeConfig(**strikes).validate(36)
    return StrikeProcess(config, 6, 6, np.arange(36.0), horizon)


def test_random_strike_times_are_drawn_one_at_a_time():
    """Reset draws only the next random strike, whatever the rate and the horizon."""
    process = _process(rate=100.0, schedule=((5.0, (3,)),))
    process.reset(np.random.default_rng(0))
    pending = process.pending
    assert [t for t, targets in pending if targets is None] == [process.next_time]
    assert len(pending) == 2 and 0.0 < process.next_time < 5.0


def test_several_random_strikes_can_fire_in_one_step_and_are_seeded():
    def hits(seed):
        process = _process(rate=50.0)
        process.reset(np.random.default_rng(seed))
        alive, slots, pos = np.ones(36, bool), np.arange(36), np.zeros((36, 3))
        first = process.fire(0.4, alive, slots, pos)  # about 20 strikes of one UAV each
        assert process.next_time > 0.4
        return first

    first = hits(1)
    assert 8 <= len(first) <= 36 and len(set(first)) == len(first)
    np.testing.assert_array_equal(first, hits(1))
    assert not np.array_equal(first, hits(2))


def test_max_strikes_and_the_horizon_end_the_lazy_process():
    process = _process(rate=100.0, max_strikes=3, horizon=1e7)
    process.reset(np.random.default_rng(0))
    alive, slots, pos = np.ones(36, bool), np.arange(36), np.zeros((36, 3))
    assert len(process.fire(10.0, alive, slots, pos)) == 3
    assert process.next_time == np.inf
    short = _process(rate=1e-3, horizon=1.0)
    for seed in range(20):  # the first gap (mean 1000 s) nearly always passes the horizon
        short.reset(np.random.default_rng(seed))
        assert short.next_time <= 1.0 or short.next_time == np.inf


@pytest.mark.parametrize("rate", [1e-3, 100.0])
def test_reset_time_and_memory_do_not_depend_on_the_rate(rate):
    import time
    import tracemalloc

    env = swarm_env.parallel_env(strikes={"rate": rate}, max_cycles=10**7, control_dt=1.0,
                                 sim_dt=0.05)
    tracemalloc.start()
    start = time.perf_counter()
    env.reset(seed=0)
    elapsed = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20e6 and elapsed < 2.0  # a 1e7 s horizon: 1e9 strikes were it drawn ahead
    env.step({a: np.zeros(3) for a in env.agents})
    dead = 36 - len(env.agents)
    assert (dead > 30) if rate == 100.0 else (dead == 0)  # 100 strikes in the first second


# ------------------------------------------------------------ per-swarm strikes (engine)
def test_per_swarm_strikes_are_set_at_a_reset_and_kept_by_later_ones():
    from swarm_env.config import StrikeConfig
    engine = make_engine(num_swarms=3)  # the config has no strikes
    engine.reset(seeds=0, indices=[1], strikes=[StrikeConfig(schedule=[(0.3, ["uav_8"])])])
    for again in (None, "all"):
        if again:
            engine.reset(seeds=0)  # strikes=None: every swarm keeps its own
        for _ in range(5):
            engine.step(np.zeros((3, 36, 3)))
        assert engine.alive.sum(axis=1).tolist() == [36, 35, 36] and not engine.alive[1, 7]
    engine.reset(seeds=0, strikes=StrikeConfig())  # one config for every swarm
    for _ in range(5):
        engine.step(np.zeros((3, 36, 3)))
    assert engine.alive.all()
    with pytest.raises(TypeError):
        engine.strikes[0] = engine.strikes[1]  # read-only: change them through reset


def test_two_swarms_on_one_seed_do_not_share_strike_state():
    """Two swarms with one strike config and one seed meet the same random strikes: a
    shared process would fire each event once for both, or draw the second swarm's
    targets from the first one's generator."""
    from swarm_env.config import StrikeConfig
    engine = make_engine(num_swarms=2)
    engine.reset(seeds=[5, 5], strikes=StrikeConfig(rate=2.0, uavs_per_strike=2))
    assert engine.strikes[0] is not engine.strikes[1]
    for _ in range(30):
        engine.step(np.zeros((2, 36, 3)))
    records = [engine.strike_records(b) for b in range(2)]
    assert len(records[0]) >= 3 and records[0] == records[1]
    np.testing.assert_array_equal(engine.state[0], engine.state[1])


def _bad_strikes():
    from swarm_env.config import StrikeConfig
    ok = StrikeConfig(rate=1.0)
    return [
        ([ok, StrikeConfig(rate=-1.0)], r"strikes\[1\]: StrikeConfig\.rate must be"),
        (StrikeConfig(schedule=[(1.0, ["uav_40"])]),
         r"strikes: StrikeConfig\.schedule\[0\]\.uavs .*uav_40"),
        ([ok], "got 1 strike configs for 2 swarms"),
        ({"rate": 1.0}, "strikes must be None, a StrikeConfig or a sequence"),
        ([ok, "uav_3"], r"strikes\[1\] must be a StrikeConfig or None"),
    ]


@pytest.mark.parametrize("case", range(len(_bad_strikes())))
def test_bad_per_swarm_strikes_name_the_field_and_change_nothing(case):
    strikes, message = _bad_strikes()[case]
    engine = make_engine(num_swarms=2, strikes=[(0.2, ["uav_3"])])
    for _ in range(4):
        engine.step(np.zeros((2, 36, 3)))
    before = (engine.strikes, engine.state.copy(), engine.steps.copy(),
              [engine.strike_records(b) for b in range(2)])
    with pytest.raises(ValueError, match=message):
        engine.reset(seeds=9, strikes=strikes)
    with pytest.raises(ValueError, match=r"seeds\[1\]"):  # good strikes, a bad seed
        engine.reset(seeds=[1, "x"], strikes=_bad_strikes()[0][0][0])
    assert all(a is b for a, b in zip(engine.strikes, before[0]))
    np.testing.assert_array_equal(engine.state, before[1])
    np.testing.assert_array_equal(engine.steps, before[2])
    assert [engine.strike_records(b) for b in range(2)] == before[3]
