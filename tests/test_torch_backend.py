"""The torch backend (CPU here) equals the numpy reference: float64 to rounding, float32
within the tolerances stated in docs/backends.md; device-side results; config errors."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from swarm_env.config import make_config  # noqa: E402
from swarm_env.sim.engine import SwarmEngine  # noqa: E402
from swarm_env.sim.reward import REWARD_TERMS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
B = 4


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One torch thread: the test machines are small and shared."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _episode_log(steps, teleport_at=None, scale=0.3, collide_at=None, swarms=B, **kwargs):
    """B swarms for ``steps`` control steps with seeded random actions; everything logged.

    As tests/test_kernels.py: finished swarms are auto-reset (their episode metrics kept);
    at ``teleport_at`` UAV 1 is put on the first hole (a slot takeover), at ``collide_at``
    UAV 2 is put 0.5 m from UAV 1 (a collision). Writes go through ``engine.state``, the
    live host view of the CPU tensors.
    """
    engine = SwarmEngine(make_config(**kwargs), swarms)
    engine.reset(seeds=11)
    rng = np.random.default_rng(5)
    log = [("reset", engine.observations(), _geometry(engine))]
    episodes = []
    for t in range(steps):
        if t == teleport_at:
            for b in range(swarms):
                holes = np.flatnonzero(engine.geometry.holes[b])
                engine.state[b, 0, :3] = engine.geometry.slot_world[b, holes[0] if holes.size
                                                                    else 7]
        if t == collide_at:
            engine.state[:, 1, :3] = engine.state[:, 0, :3] + [0.5, 0.0, 0.0]
        result = engine.step(rng.uniform(-1, 1, (swarms, 36, engine.act_dim)) * scale)
        log.append(("step", engine.observations(), _geometry(engine), result.rewards.copy(),
                    {k: v.copy() for k, v in result.terms.items()}, result.died.copy(),
                    engine.global_state(), engine.energy.copy(), result.cause.copy()))
        finished = np.flatnonzero(engine.finished())
        episodes.extend(engine.episode_metrics(b) for b in finished)
        if finished.size:
            engine.reset(indices=finished)
            log.append(("reset", engine.observations(finished),
                        {k: v[finished] for k, v in _geometry(engine).items()}))
    episodes.extend(engine.episode_metrics(b) for b in range(swarms))
    return log, episodes


def _geometry(engine):
    return {k: np.array(v) for k, v in engine.geometry._asdict().items()}


def _compare(steps, tol=1e-9, **kwargs):
    """numpy and torch float64 on the same episodes: equal to ``tol``, events identical."""
    ref, ref_episodes = _episode_log(steps, backend="numpy", **kwargs)
    new, new_episodes = _episode_log(steps, backend="torch", dtype="float64", **kwargs)
    assert [r[0] for r in ref] == [n[0] for n in new]
    close = {"rtol": tol, "atol": tol}
    for t, (r, n) in enumerate(zip(ref, new)):
        np.testing.assert_allclose(r[1], n[1], rtol=1e-6, atol=1e-6, err_msg=f"obs at {t}")
        for key in r[2]:
            if r[2][key].dtype.kind in "bi":
                np.testing.assert_array_equal(r[2][key], n[2][key], err_msg=f"{t}: {key}")
            else:
                np.testing.assert_allclose(r[2][key], n[2][key], **close, err_msg=f"{t}: {key}")
        if r[0] == "step":
            np.testing.assert_allclose(r[3], n[3], **close)
            for name in REWARD_TERMS:
                np.testing.assert_allclose(r[4][name], n[4][name], **close, err_msg=name)
            np.testing.assert_array_equal(r[5], n[5])
            np.testing.assert_allclose(r[6], n[6], rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(r[7], n[7], **close)
            np.testing.assert_array_equal(r[8], n[8])
    assert len(ref_episodes) == len(new_episodes)
    for a, b in zip(ref_episodes, new_episodes):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], float):
                assert a[key] == pytest.approx(b[key], rel=tol, abs=tol), key
            else:
                assert a[key] == b[key], key
    return ref, ref_episodes


def test_float64_random_strikes_scatter_start_and_auto_resets():
    log, episodes = _compare(100, initial="scatter", max_cycles=45,
                             strikes={"rate": 0.5, "uavs_per_strike": 2})
    assert sum(e["uavs_lost"] for e in episodes) > 20 and len(episodes) > B


def test_float64_flight_envelope_deaths():
    _, episodes = _compare(100, max_cycles=50, action_mode="thrust_torque", scale=1.0,
                           ground_level=75.0, envelope_radius=26.0)
    assert sum(e["crashed"] for e in episodes) > 10
    assert sum(e["out_of_bounds"] for e in episodes) > 0


def test_float64_cluster_strikes_comm_radius_and_collisions():
    _, episodes = _compare(90, max_cycles=90, comm_radius=12.0, scale=1.0, collide_at=30,
                           strikes={"rate": 0.3, "targeting": "cluster", "uavs_per_strike": 3})
    assert sum(e["collision_events"] for e in episodes) > 0
    assert any(e["disconnected_seconds"] > 0.0 for e in episodes)


def test_float64_jamming_zones_partitions_and_the_perfect_heard_fields():
    """Jamming (fixed and moving zones) is the one comm feature of the torch backend: the
    links, partitions, message counts and the heard fields of the perfect links agree."""
    jamming = [{"time": 1.0, "duration": 2.0, "centre": (24.0, 24.0), "radius": 12.0,
                "velocity": (4.0, 4.0)}, {"time": 0.0, "duration": 9.0, "centre": (0.0, 50.0),
                                          "radius": 15.0}]
    _, episodes = _compare(60, max_cycles=30, comm_radius=12.0,
                           strikes={"rate": 0.5, "uavs_per_strike": 2, "jamming": jamming})
    assert sum(e["messages_blocked"] for e in episodes) > 100
    assert any(e["partitions_max"] > 1 for e in episodes)


def test_float64_slot_takeover_and_reconfiguration_time():
    log, episodes = _compare(40, max_cycles=40, teleport_at=10, scale=0.0,
                             action_mode="thrust_torque", footprint=15.0,
                             footprint_scales_with_altitude=False,
                             quadrotor={"disturbance_amplitude": 0.0},
                             strikes=[(0.5, ["uav_15"])])
    assert (log[12][2]["slot_of"][:, 0] == 14).all()  # uav_1 took over uav_15's slot
    assert all(e["strikes"][0]["reconfiguration_time"] is not None for e in episodes[:B])


def test_device_results_without_host_copies():
    """``host=False`` gives the backend's tensors; they equal the host results."""
    kwargs = {"backend": "torch", "max_cycles": 30, "strikes": {"rate": 2.0},
              "ground_level": 95.0}
    engine, twin = (SwarmEngine(make_config(**kwargs), 3) for _ in range(2))
    for e in (engine, twin):
        e.reset(seeds=3)
    rng = np.random.default_rng(0)
    deaths = 0
    for _ in range(30):
        a = rng.uniform(-1, 1, (3, 36, 3))
        dev = engine.step(torch.as_tensor(a), host=False)
        ref = twin.step(a)
        deaths += ref.died.sum()
        for got, want in ((dev.rewards, ref.rewards), (dev.died, ref.died),
                          (dev.truncated, ref.truncated), (dev.done, ref.done),
                          (dev.cause, ref.cause), *((dev.terms[n], ref.terms[n])
                                                    for n in REWARD_TERMS)):
            assert isinstance(got, torch.Tensor)
            np.testing.assert_array_equal(got.numpy(), want)
        obs = engine.observations(host=False)
        assert isinstance(obs, torch.Tensor) and obs.dtype == torch.float32
        np.testing.assert_array_equal(obs.numpy(), twin.observations())
        np.testing.assert_array_equal(engine.global_state(host=False).numpy(),
                                      twin.global_state())
    assert ref.done.all() and deaths > 3
    assert engine.episode_metrics(1) == twin.episode_metrics(1)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_host_false_is_the_same_api_on_the_numpy_backends(backend):
    kwargs = {"backend": backend, "max_cycles": 12, "strikes": [(0.3, ["uav_2", "uav_9"])]}
    engine, twin = (SwarmEngine(make_config(**kwargs), 2) for _ in range(2))
    for e in (engine, twin):
        e.reset(seeds=1)
    for _ in range(12):
        a = np.full((2, 36, 3), 0.2)
        dev, ref = engine.step(a, host=False), twin.step(a)
        for name in ("rewards", "died", "truncated", "done", "cause"):
            np.testing.assert_array_equal(getattr(dev, name), getattr(ref, name), name)
    assert ref.done.all() and engine.episode_metrics(0)["struck"] == 2


def test_gpu_host_copies_on_the_cpu():
    """The GPU's host path (read-only copies, taken once per change of the device arrays),
    run on the CPU: the same numbers as the live views, and writes raise."""
    kwargs = {"backend": "torch", "max_cycles": 20, "strikes": [(0.5, ["uav_8"])]}
    live, copied = (SwarmEngine(make_config(**kwargs), 2) for _ in range(2))
    copied.backend.shares_memory = False
    for e in (live, copied):
        e.reset(seeds=6)
    assert not copied.state.flags.writeable and copied.state is copied.state  # one copy
    with pytest.raises(ValueError, match="read-only"):
        copied.state[0, 0, 0] = 1.0
    for _ in range(20):
        before = copied.geometry.pos
        for e in (live, copied):
            e.step(np.full((2, 36, 3), 0.1))
        assert copied.geometry.pos is not before  # the step made the old copy stale
        np.testing.assert_array_equal(live.geometry.pos, copied.geometry.pos)
        np.testing.assert_array_equal(live.alive, copied.alive)
        np.testing.assert_array_equal(live.energy, copied.energy)
    assert live.episode_metrics(1) == copied.episode_metrics(1)
    assert copied.episode_metrics(1)["uavs_lost"] == 1


def test_non_finite_tensor_actions_raise_and_change_nothing():
    engine = SwarmEngine(make_config(backend="torch", strikes=[(0.1, ["uav_3"])]), 2)
    engine.reset(seeds=0)
    engine.step(torch.zeros((2, 36, 3)))
    actions = torch.zeros((2, 36, 3))
    actions[:, 2] = torch.nan  # uav_3 is dead in both swarms: ignored
    engine.step(actions)
    actions[1, 4, 0] = torch.inf
    before = engine.state.copy()
    with pytest.raises(ValueError, match="uav_5 in swarm 1"):
        engine.step(actions)
    np.testing.assert_array_equal(before, engine.state)
    with pytest.raises(ValueError, match="shape"):
        engine.step(torch.zeros((2, 36, 4)))
    with pytest.raises(ValueError, match="real numbers"):
        engine.step(torch.zeros((2, 36, 3), dtype=torch.complex64))


def test_float32_stays_within_tolerance_over_ten_seconds():
    """float32 against the float64 reference over 100 control steps (10 s) of random
    actions from a scattered start: the bounds docs/backends.md states."""
    kwargs = {"initial": "scatter", "max_cycles": 100}
    ref = SwarmEngine(make_config(backend="numpy", **kwargs), B)
    f32 = SwarmEngine(make_config(backend="torch", dtype="float32", **kwargs), B)
    for e in (ref, f32):
        e.reset(seeds=2)
    rng = np.random.default_rng(1)
    parts = {"position": slice(0, 3), "velocity": slice(3, 6), "attitude": slice(6, 9)}
    worst = dict.fromkeys([*parts, "reward"], 0.0)
    for _ in range(100):
        a = rng.uniform(-1, 1, (B, 36, 3)) * 0.5
        r, f = ref.step(a), f32.step(a)
        assert f.rewards.dtype == np.float32 and f32.state.dtype == np.float32
        for name, part in parts.items():
            gap = np.abs(ref.state[..., part] - f32.state[..., part]).max()
            worst[name] = max(worst[name], gap)
        worst["reward"] = max(worst["reward"], np.abs(r.rewards - f.rewards).max())
        np.testing.assert_array_equal(r.died, f.died)
    np.testing.assert_array_equal(ref.geometry.holes, f32.geometry.holes)
    np.testing.assert_array_equal(ref.geometry.slot_of, f32.geometry.slot_of)
    np.testing.assert_allclose(ref.observations(), f32.observations(), atol=2e-3)
    m_ref, m_f32 = ref.episode_metrics(0), f32.episode_metrics(0)
    for key in ("hole_seconds", "coverage_mean", "formation_error_pct_mean"):
        assert m_f32[key] == pytest.approx(m_ref[key], rel=1e-3, abs=1e-3), key
    assert m_f32["energy"] == pytest.approx(m_ref["energy"], rel=1e-5)
    print("float32 worst errors over 10 s:", worst)
    # measured 1.1e-4 m, 9e-6 m/s, 1.6e-6 rad, 2.3e-6: the bounds keep a factor ~10
    assert worst["position"] < 1e-3 and worst["velocity"] < 1e-4  # m, m/s
    assert worst["attitude"] < 2e-5 and worst["reward"] < 5e-5  # rad, reward units


@pytest.mark.parametrize("scenario, seed, steps", [
    ("cluster", 10_002, 170), ("cluster", 10_001, 200), ("repeated", 10_000, 150)])
def test_float32_ccc_episode_metrics_on_the_scenario_suite(scenario, seed, steps):
    """CCC through the one episode runner: float32 torch and the float64 reference give
    the same episode metrics within the bounds of docs/backends.md. Each episode runs
    until its (first) strike at 5 s is restored (CCC takes 9.3-14.6 s for these)."""
    from swarm_env.evaluation.runner import run_scenario
    from swarm_env.policies import CCCPolicy
    from swarm_env.scenarios import scenario_kwargs

    runs = {}
    for name, backend in (("ref", {"backend": "numba"}),
                          ("f32", {"backend": "torch", "dtype": "float32"})):
        kwargs = {"max_cycles": steps, **backend}
        policy = CCCPolicy(make_config(**scenario_kwargs(scenario, seed, **kwargs)))
        runs[name] = run_scenario(policy, scenario, seed, **kwargs).metrics
    ref, f32 = runs["ref"], runs["f32"]
    assert ref["strikes"][0]["reconfiguration_time"] is not None
    for key in ("uavs_lost", "holes_final", "unrestored_strikes", "collision_events",
                "strikes", "length"):
        assert f32[key] == ref[key], key  # the same events at the same steps
    for key in ("hole_seconds", "hole_seconds_after_strike", "reconfiguration_time_mean"):
        assert f32[key] == pytest.approx(ref[key], abs=1e-6), key
    for key in ("coverage_mean", "coverage_final", "min_distance", "formation_error_pct",
                "formation_error_pct_mean"):
        assert f32[key] == pytest.approx(ref[key], rel=2e-3, abs=1e-3), key
    assert f32["energy"] == pytest.approx(ref["energy"], rel=5e-4)


def test_vec_env_and_parallel_env_accept_the_torch_backend():
    pytest.importorskip("stable_baselines3")
    from swarm_env import parallel_env
    from swarm_env.envs.vec_env import SwarmVecEnv

    kwargs = {"max_cycles": 20, "strikes": [(0.5, ["uav_8"])]}
    venvs = [SwarmVecEnv(num_swarms=2, seed=4, **kwargs, **b)
             for b in ({"backend": "numpy"}, {"backend": "torch"})]
    first = [v.reset() for v in venvs]
    np.testing.assert_allclose(first[0], first[1], atol=1e-6)
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 72, 3)).astype(np.float32)
    for a in actions:
        (o0, r0, d0, i0), (o1, r1, d1, i1) = (v.step(a) for v in venvs)
        assert isinstance(o1, np.ndarray) and isinstance(r1, np.ndarray)
        np.testing.assert_allclose(o0, o1, atol=1e-6)
        np.testing.assert_allclose(r0, r1, atol=1e-6)
        np.testing.assert_array_equal(d0, d1)
    ended = d1.reshape(2, 36)  # the time limit: every slot but struck uav_8's (masked)
    assert ended[:, 7].sum() == 0 and ended.sum() == 70
    assert i1[0]["episode"]["metrics"]["uavs_lost"] == 1
    env = parallel_env(backend="torch", **kwargs)
    obs, _ = env.reset(seed=1)
    assert isinstance(obs["uav_1"], np.ndarray) and env.geometry.pos.shape == (36, 3)
    with pytest.raises(ValueError, match="read-only"):
        env.geometry.pos[0, 0] = 1.0


@pytest.mark.parametrize("kwargs, match", [
    ({"device": "cpu"}, r"EnvConfig.device must be None unless backend='torch'"),
    ({"backend": "numba", "dtype": "float32"}, r"EnvConfig.dtype must be None unless"),
    ({"backend": "torch", "dtype": "float16"}, r"EnvConfig.dtype must be one of"),
    ({"backend": "torch", "device": "gpu"}, r"EnvConfig.device must be 'cpu', 'cuda'"),
    ({"backend": "torch", "device": "cuda:x"}, r"EnvConfig.device must be"),
    ({"backend": "torch", "device": f"cuda:{torch.cuda.device_count()}"},
     r"EnvConfig.device must be a CUDA device that exists"),
    ({"backend": "torch", "rows": 17, "cols": 16}, r"256 UAVs on the torch backend"),
    ({"backend": "torch", "comm": {"latency": 2}}, r"EnvConfig.comm.latency must be 0 on"),
    ({"backend": "torch", "comm": {"hold": 1}}, r"EnvConfig.comm.hold must be 0 on the torch"),
    ({"backend": "torch", "comm": {"knowledge": True}}, r"EnvConfig.comm.knowledge must be"),
])
def test_bad_torch_settings_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_config(**kwargs)


def test_torch_stays_optional():
    """Without torch the numpy and numba engines run; backend='torch' says what is missing."""
    code = ("import sys\n"
            "sys.modules['torch'] = None  # importing it raises ImportError\n"
            "import importlib.util\n"
            "real = importlib.util.find_spec\n"
            "importlib.util.find_spec = lambda n, *a: None if n == 'torch' else real(n, *a)\n"
            "import numpy as np, swarm_env\n"
            "from swarm_env.sim.engine import SwarmEngine\n"
            "for b in ('numpy', 'numba'):\n"
            "    e = SwarmEngine(swarm_env.make_config(backend=b), 2)\n"
            "    e.reset(seeds=0); e.step(np.zeros((2, 36, 3)))\n"
            "swarm_env.parallel_env().reset(seed=0)\n"
            "try:\n"
            "    swarm_env.make_config(backend='torch')\n"
            "except ValueError as exc:\n"
            "    print(exc)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "EnvConfig.backend must be installed to be used" in proc.stdout
    assert "pip install torch" in proc.stdout


@pytest.mark.slow
def test_compiled_stages_equal_the_eager_ones():
    """``TorchBackend.compile()`` (torch.compile of every stage): the same numbers to
    rounding, strikes and auto-resets included. Minutes on a small CPU: slow suite."""
    kwargs = {"backend": "torch", "max_cycles": 12, "initial": "scatter",
              "strikes": {"rate": 2.0, "uavs_per_strike": 2}}
    eager, compiled = (SwarmEngine(make_config(**kwargs), 2) for _ in range(2))
    compiled.backend.compile()
    for e in (eager, compiled):
        e.reset(seeds=9)
    rng = np.random.default_rng(4)
    for _ in range(20):
        a = rng.uniform(-1, 1, (2, 36, 3)) * 0.3
        r0, r1 = eager.step(a), compiled.step(a)
        np.testing.assert_allclose(eager.state, compiled.state, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r0.rewards, r1.rewards, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(r0.died, r1.died)
        np.testing.assert_allclose(eager.observations(), compiled.observations(), atol=1e-6)
        np.testing.assert_allclose(eager.global_state(), compiled.global_state(), atol=1e-6)
        done = np.flatnonzero(r0.done)
        if done.size:
            for e in (eager, compiled):
                e.reset(indices=done)
