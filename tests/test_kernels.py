"""The numba backend (compiled kernels) equals the numpy reference backend."""

import numpy as np
import pytest

from swarm_env.config import make_config
from swarm_env.sim.backends import numba_available
from swarm_env.sim.backends.numba import backend as numba_backend
from swarm_env.sim.backends.numba import kernels as numba_kernels
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.reward import REWARD_TERMS

pytestmark = pytest.mark.skipif(not numba_available(), reason="numba not installed")

B = 4
PARALLEL_B = numba_backend.PARALLEL_FROM  # enough swarms for the parallel kernels


def _episode_log(backend, steps, teleport_at=None, scale=0.3, collide_at=None, swarms=B,
                 **kwargs):
    """Run B swarms for ``steps`` control steps with seeded random actions; log everything.

    Finished swarms are reset (auto-reset), and their episode metrics logged. At step
    ``teleport_at`` UAV 1 of every swarm is put on the first hole (or its own slot's
    neighbour), which makes it claim that slot (topology reconstruction). At step
    ``collide_at`` UAV 2 is put 0.5 m from UAV 1 (a collision event in every swarm).
    """
    engine = SwarmEngine(make_config(backend=backend, **kwargs), swarms)
    engine.reset(seeds=11)
    rng = np.random.default_rng(5)
    log = [("reset", engine.observations(),
            {k: v.copy() for k, v in engine.geometry._asdict().items()})]
    episodes = []
    for t in range(steps):
        if t == teleport_at:
            for b in range(swarms):
                holes = np.flatnonzero(engine.geometry.holes[b])
                slot = holes[0] if holes.size else 7
                engine.state[b, 0, :3] = engine.geometry.slot_world[b, slot]
        if t == collide_at:
            engine.state[:, 1, :3] = engine.state[:, 0, :3] + [0.5, 0.0, 0.0]
        result = engine.step(rng.uniform(-1, 1, (swarms, 36, engine.act_dim)) * scale)
        log.append(("step", engine.observations(),
                    {k: v.copy() for k, v in engine.geometry._asdict().items()},
                    result.rewards, result.terms, result.died, engine.global_state(),
                    engine.energy.copy()))
        finished = np.flatnonzero(engine.finished())
        episodes.extend(engine.episode_metrics(b) for b in finished)
        if finished.size:
            engine.reset(indices=finished)
            log.append(("reset", engine.observations(finished),
                        {k: v[finished].copy() for k, v in engine.geometry._asdict().items()}))
    episodes.extend(engine.episode_metrics(b) for b in range(swarms))
    return log, episodes


def _assert_same_geometry(a, b, where):
    for key in a:
        if a[key].dtype.kind in "bi":
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{where}: geo[{key!r}]")
        else:
            np.testing.assert_allclose(a[key], b[key], rtol=1e-10, atol=1e-10,
                                       err_msg=f"{where}: geo[{key!r}]")


def _assert_same_metrics(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], float):
            assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-9, nan_ok=True), key
        else:
            assert a[key] == b[key], key


def _compare(steps, **kwargs):
    """Run the numpy and the numba backend on the same episodes; assert they agree."""
    ref, ref_episodes = _episode_log("numpy", steps, **kwargs)
    fast, fast_episodes = _episode_log("numba", steps, **kwargs)
    assert [r[0] for r in ref] == [f[0] for f in fast]
    for t, (r, f) in enumerate(zip(ref, fast)):
        np.testing.assert_allclose(r[1], f[1], rtol=1e-6, atol=1e-6, err_msg=f"obs at {t}")
        _assert_same_geometry(r[2], f[2], f"entry {t}")
        if r[0] == "step":
            np.testing.assert_allclose(r[3], f[3], rtol=1e-10, atol=1e-12)
            for name in REWARD_TERMS:
                np.testing.assert_allclose(r[4][name], f[4][name], rtol=1e-10, atol=1e-12)
            np.testing.assert_array_equal(r[5], f[5])
            np.testing.assert_allclose(r[6], f[6], rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(r[7], f[7], rtol=1e-10)
    assert len(ref_episodes) == len(fast_episodes)
    for a, b in zip(ref_episodes, fast_episodes):
        _assert_same_metrics(a, b)
    return ref, ref_episodes


def test_parallel_kernels_at_many_swarms():
    """From PARALLEL_FROM swarms on the drivers run their parallel builds (prange over
    swarms, and the physics over UAVs): they must agree with numpy too."""
    log, episodes = _compare(45, swarms=PARALLEL_B, max_cycles=30, initial="scatter",
                             strikes={"rate": 1.0, "uavs_per_strike": 2})
    assert numba_backend.driver("update", PARALLEL_B).py_func.__qualname__.startswith(
        "_update_driver_parallel_")
    assert len(episodes) > PARALLEL_B and sum(e["uavs_lost"] for e in episodes) > 50


def test_random_strikes_scatter_start_and_auto_resets():
    log, episodes = _compare(140, initial="scatter", max_cycles=60,
                             strikes={"rate": 0.5, "uavs_per_strike": 2})
    assert sum(e["uavs_lost"] for e in episodes) > 20
    assert any(np.any(entry[5]) for entry in log if entry[0] == "step")


def test_flight_envelope_deaths_agree():
    """Random thrusts and torques tumble the UAVs: they crash or leave the envelope, on the
    same steps with the same causes in both backends (auto-resets included)."""
    _, episodes = _compare(120, max_cycles=60, action_mode="thrust_torque", scale=1.0,
                           ground_level=75.0, envelope_radius=26.0)
    assert sum(e["crashed"] for e in episodes) > 10
    assert sum(e["out_of_bounds"] for e in episodes) > 0


def test_cluster_strikes_comm_radius_and_collisions():
    _, episodes = _compare(90, max_cycles=90, comm_radius=12.0, scale=1.0, collide_at=30,
                           strikes={"rate": 0.3, "targeting": "cluster", "uavs_per_strike": 3})
    assert sum(e["collision_events"] for e in episodes) > 0
    assert any(e["disconnected_seconds"] > 0.0 for e in episodes)


def test_thrust_torque_fixed_footprint_and_slot_takeover():
    """A calm formation, a strike, then UAV 1 put on the hole: it claims the slot and the
    strike counts as repaired (reconfiguration time) in both paths."""
    log, episodes = _compare(40, max_cycles=40, teleport_at=10, scale=0.0,
                             action_mode="thrust_torque", footprint=15.0,
                             footprint_scales_with_altitude=False,
                             quadrotor={"disturbance_amplitude": 0.0},
                             strikes=[(0.5, ["uav_15"])])
    after = log[12][2]
    assert (after["slot_of"][:, 0] == 14).all()  # uav_1 took over uav_15's slot
    assert all(e["strikes"][0]["reconfiguration_time"] is not None for e in episodes[:B])


JAMMING = [{"time": 1.0, "duration": 2.5, "centre": (24.0, 24.0), "radius": 12.0,
            "velocity": (4.0, 4.0)},
           {"time": 0.0, "duration": 9.0, "centre": (0.0, 50.0), "radius": 15.0}]


def test_comm_episodes_lossy_flooded_knowledge_and_local_observations_agree():
    """Latency 0: loss, a hold, two jamming zones, knowledge flooding over the lossy
    (directed) links, the local observation, random strikes and auto-resets."""
    log, episodes = _compare(120, max_cycles=50, observation="local",
                             comm={"packet_loss": 0.3, "hold": 2},
                             strikes={"rate": 0.5, "uavs_per_strike": 2, "jamming": JAMMING})
    assert sum(e["messages_dropped"] for e in episodes) > 1000
    assert sum(e["messages_blocked"] for e in episodes) > 100
    assert any(e["partitions_max"] > 1 for e in episodes)
    geo = log[-1][2]
    stamps = geo["known_time"][geo["alive"]]  # the jammed corner keeps plan facts (0)
    assert stamps.max() > 0 and (stamps == 0).any() and geo["heard_age"].max() == 2


def test_comm_episodes_with_latency_takeovers_and_global_observations_agree():
    """Latency 3 with knowledge in flight, a comm radius, a scattered start, a slot
    takeover and cluster strikes (the global observation with the comm model underneath)."""
    log, episodes = _compare(90, max_cycles=45, initial="scatter", teleport_at=20,
                             comm_radius=12.0, comm={"latency": 3, "packet_loss": 0.1,
                                                     "hold": 4, "knowledge": True},
                             strikes={"rate": 0.5, "targeting": "cluster",
                                      "uavs_per_strike": 3, "jamming": JAMMING[:1]})
    steps = [entry[2] for entry in log if entry[0] == "step"]
    assert max(g["heard_age"].max() for g in steps) >= 3
    assert any((g["known_owner"] == -1).any() for g in steps)


def test_parallel_comm_kernels_at_many_swarms():
    _, episodes = _compare(40, swarms=PARALLEL_B, max_cycles=25, observation="local",
                           comm={"packet_loss": 0.2, "latency": 2, "hold": 1},
                           strikes={"rate": 1.0, "uavs_per_strike": 2, "jamming": JAMMING})
    assert sum(e["messages_dropped"] for e in episodes) > 1000


def test_non_finite_actions_of_dead_uavs_are_ignored_in_both_paths():
    for backend in ("numpy", "numba"):
        engine = SwarmEngine(make_config(backend=backend, strikes=[(0.1, ["uav_3"])]), 2)
        engine.reset(seeds=0)
        engine.step(np.zeros((2, 36, 3)))
        actions = np.zeros((2, 36, 3))
        actions[:, 2] = np.nan  # uav_3 is dead in both swarms
        engine.step(actions)
        actions[1, 4, 0] = np.inf
        before = engine.state.copy()
        with pytest.raises(ValueError, match="uav_5 in swarm 1"):
            engine.step(actions)
        np.testing.assert_array_equal(before, engine.state)


def test_kernels_guard_the_observation_layout():
    starts = numba_backend.observation_layout()
    assert starts[numba_kernels.O_SLOT] == 0 and starts[numba_kernels.O_ALIVE] == 54


def test_compiled_names_carry_the_source_stamp_and_the_parallel_flag():
    """numba's disk cache must not serve code compiled from other sources or options."""
    from swarm_env.sim import jit, physics
    stamp = jit.source_stamp()
    for parallel in (False, True):
        name = physics._get_numba_kernel(parallel).py_func.__qualname__
        assert name.endswith(stamp) and ("_parallel_" in name) == parallel
        assert numba_backend.driver("observe", 64 if parallel else 1).py_func.__qualname__ == \
            f"_observe_driver_{'parallel' if parallel else 'serial'}_{stamp}"
    here = jit.Path(jit.__file__).parent
    assert all((here / name).exists() for name in jit.SOURCES)
    # every module of the numba backend is compiled code: its source must salt the names
    package = here / "backends" / "numba"
    compiled = {p.relative_to(here).as_posix() for p in package.glob("*.py")
                if p.name != "__init__.py"}
    assert compiled <= set(jit.SOURCES)


def test_the_backend_registry_names_each_sub_package():
    """Every registry entry is a sub-package whose Backend subclass carries the name it is
    registered under; 'auto' is numba here; an unknown name lists the known ones."""
    from swarm_env.sim.backends import BACKENDS, Backend, backend_class, resolve_backend
    for name, entry in BACKENDS.items():
        if name == "torch":
            pytest.importorskip("torch")
        cls = backend_class(name)
        assert issubclass(cls, Backend) and cls.name == name
        assert cls.__module__.startswith(entry.module + ".")
    assert resolve_backend("auto") == "numba"
    with pytest.raises(ValueError, match=r"unknown backend 'jax'.*'numba', 'numpy', 'torch'"):
        resolve_backend("jax")


@pytest.mark.skipif(not numba_available(), reason="needs numba")
def test_the_first_parallel_step_leaves_torchs_thread_count_alone():
    """A process that set ``torch.set_num_threads(1)`` keeps it through the first parallel
    engine step (numba's OpenMP layer, started lazily, used to leave the shared OpenMP
    count at 2: training processes then oversubscribed the cores). A fresh process, since
    numba's pool starts once per process."""
    import os
    import subprocess
    import sys

    pytest.importorskip("torch")
    code = ("import numpy as np, torch\n"
            "torch.set_num_threads(1)\n"
            "from swarm_env.config import make_config\n"
            "from swarm_env.sim.engine import SwarmEngine\n"
            "e = SwarmEngine(make_config(), 30)\n"
            "e.reset(seeds=list(range(30)))\n"
            "assert torch.get_num_threads() == 1\n"  # read, as TorchRL's collector does
            "e.step(np.zeros((30, 36, 3)))\n"
            "print(torch.get_num_threads())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "NUMBA_NUM_THREADS": "2"})
    assert out.stdout.split()[-1] == "1"
