"""Throughput of swarm-env next to its bare physics and its peers (MPE2, VMAS).

Entries (N = 36 agents everywhere, random actions, no episode ends while timing):

- ``parallel_env()``: env-steps/s of the PettingZoo env, and of MPE2 ``simple_spread``
  (N = 36, continuous actions);
- per batch size B: the batched engine (``step`` + ``observations``), the ``SwarmVecEnv``
  SB3 API on top of it, the bare physics substeps of the same B x N UAVs (the floor), and
  VMAS ``navigation`` (N = 36, CPU, ``world_spawning_x = y = 3``, else its reset never ends).

:func:`measure` times them (entries of one table row interleaved, :mod:`.harness`),
:func:`report` writes the markdown of ``bench/RESULTS.md``; :mod:`.ppo` adds the PPO
section.
"""

from __future__ import annotations

import importlib
import importlib.util

import numpy as np

from swarm_env.benchmarking.harness import N, fmt, header, interleaved, require_peer
from swarm_env.config import MAX_CYCLES, make_config
from swarm_env.envs.pettingzoo import parallel_env
from swarm_env.sim import physics
from swarm_env.sim.engine import SwarmEngine

ENDLESS = MAX_CYCLES  # the longest accepted episode: none ends while timing
# Random actions climb (docs/design.md, section 7) and the flight envelope would end the
# UAVs one by one: the timed episodes run without it, so every entry does the same work.
TIMED = {"max_cycles": ENDLESS, "ground_level": None, "envelope_radius": None}


def parallel_env_step():
    """One ``parallel_env().step`` with random actions (drawn in advance)."""
    env = parallel_env(**TIMED)
    env.reset(seed=0)
    pool = np.random.default_rng(0).uniform(-1, 1, (16, N, 3))
    count = [0]

    def step():
        a = pool[count[0] % len(pool)]
        count[0] += 1
        env.step(dict(zip(env.agents, a)))

    return step


def engine_step(num_swarms: int, backend: str = "auto", **config):
    """One batched ``SwarmEngine.step`` plus ``observations`` (host arrays) for
    ``num_swarms`` swarms (``config``: more ``make_config`` keywords)."""
    engine = SwarmEngine(make_config(backend=backend, **TIMED, **config), num_swarms)
    engine.reset(seeds=0)
    pool = np.random.default_rng(0).uniform(-1, 1, (4, num_swarms, N, 3))
    count = [0]

    def step():
        engine.step(pool[count[0] % len(pool)])
        engine.observations()
        count[0] += 1

    return step


def vec_env_step(num_swarms: int):
    """One ``SwarmVecEnv.step`` (the SB3 API: float32 actions per slot, infos list)."""
    from swarm_env.envs.vec_env import SwarmVecEnv
    venv = SwarmVecEnv(num_swarms=num_swarms, seed=0, **TIMED)
    venv.reset()
    pool = np.random.default_rng(0).uniform(-1, 1, (4, venv.num_envs, 3)).astype(np.float32)
    count = [0]

    def step():
        venv.step(pool[count[0] % len(pool)])
        count[0] += 1

    return step


def physics_step(num_swarms: int):
    """The bare physics of one control step (all RK4 substeps) of num_swarms x N UAVs."""
    engine = SwarmEngine(make_config(), num_swarms)
    engine.reset(seeds=0)
    backend = engine.backend
    backend.prepare(np.zeros((num_swarms, N, 3)))  # hover commands
    m = num_swarms * N
    state = engine.state.reshape(m, 12).copy()
    cmd = backend.commands.reshape(m, 4).copy()
    alive, t, energy = np.ones(m, bool), np.zeros(m), np.zeros(m)
    pc, ps = engine.phase_cos.reshape(m, 6), engine.phase_sin.reshape(m, 6)
    cfg = engine.config

    def step():
        physics.integrate(state, cmd, alive, t, pc, ps, backend.mode, cfg.substeps,
                          cfg.sim_dt, cfg.quad.disturbance_amplitude,
                          cfg.quad.disturbance_frequency, backend.params, energy,
                          backend.physics_backend)

    return step


def mpe2_step():
    """One MPE2 ``simple_spread`` step, N = 36, continuous actions (mpe2 1.1 names it
    ``simple_spread_v3``, 1.2 ``simple_spread_v4``)."""
    require_peer("mpe2")
    names = [n for n in ("simple_spread_v4", "simple_spread_v3")
             if importlib.util.find_spec(f"mpe2.{n}") is not None]
    if not names:
        raise ImportError("mpe2 has neither simple_spread_v4 nor simple_spread_v3: install a "
                          "tested release (pip install -e '.[bench]') or pass --no-peers")
    simple_spread = importlib.import_module(f"mpe2.{names[0]}")
    env = simple_spread.parallel_env(N=N, continuous_actions=True, max_cycles=ENDLESS)
    env.reset(seed=0)
    space = env.action_space(env.agents[0])
    pool = np.random.default_rng(0).uniform(space.low, space.high, (16, N, space.shape[0]))
    pool = pool.astype(np.float32)
    count = [0]

    def step():
        env.step(dict(zip(env.agents, pool[count[0] % len(pool)])))
        count[0] += 1

    return step


def vmas_step(num_envs: int, device: str = "cpu",
              hint: str = "pip install -e '.[bench]', or pass --no-peers"):
    """One VMAS ``navigation`` step, N = 36, ``num_envs`` envs on ``device``
    (``world_spawning_x = y = 3``); on a GPU the step waits for the device."""
    vmas = require_peer("vmas", hint)
    env = vmas.make_env("navigation", num_envs=num_envs, device=device, continuous_actions=True,
                        seed=0, n_agents=N, world_spawning_x=3, world_spawning_y=3)
    actions = [env.get_random_action(agent) for agent in env.agents]
    gpu = device.startswith("cuda")

    def step():
        env.step(actions)
        if gpu:
            import torch
            torch.cuda.synchronize()

    return step


def measure(sizes: list[int], repeats: int, seconds: float,
            peers: bool) -> tuple[dict[str, float], list[dict]]:
    """Env-steps/s of the single-swarm entries, and one row per batch size B of
    env-steps/s per entry and the engine / physics time ratio (module doc)."""
    entries = {"parallel_env": parallel_env_step(), "physics": physics_step(1)}
    if peers:
        entries["mpe2"] = mpe2_step()
    t = interleaved(entries, repeats, seconds)
    single = {name: 1.0 / value for name, value in t.items()}
    rows = []
    for b in sizes:
        entries = {"engine": engine_step(b), "vec_env": vec_env_step(b),
                   "physics": physics_step(b)}
        if peers:
            entries["vmas"] = vmas_step(b)
        t = interleaved(entries, repeats if b < 1024 or not peers else min(repeats, 3),
                        seconds)
        rows.append({"B": b, **{name: b / value for name, value in t.items()},
                     "overhead": t["engine"] / t["physics"]})
    return single, rows


def report(single: dict, rows: list[dict], command: str, repeats: int, load_before: str,
           elapsed: float, thread_text: str) -> list[str]:
    """Markdown lines of the single-swarm and batched tables (``bench/RESULTS.md``)."""
    out = header("swarm-env benchmark", command, elapsed, load_before, thread_text) + [
        "Random actions, N = 36 agents, no episode ends while timing; medians of "
        f"{repeats} interleaved repeats.",
        "",
        "## PettingZoo parallel_env (one swarm)",
        "",
        "| entry | env-steps/s | agent-steps/s |",
        "|---|---:|---:|",
        f"| `swarm_env.parallel_env()` | {fmt(single['parallel_env'])} | "
        f"{fmt(single['parallel_env'] * N)} |",
        f"| bare physics of one env step (10 RK4 substeps) | {fmt(single['physics'])} | "
        f"{fmt(single['physics'] * N)} |",
    ]
    if "mpe2" in single:
        out.append(f"| MPE2 `simple_spread` (continuous) | {fmt(single['mpe2'])} | "
                   f"{fmt(single['mpe2'] * N)} |")
    cost = single["physics"] / single["parallel_env"]
    out += ["", f"- `parallel_env().step()` costs {cost:.1f}x its physics (goal <= 1.5x)"]
    if "mpe2" in single:
        out.append(f"- `parallel_env()` / MPE2 = {single['parallel_env'] / single['mpe2']:.1f}x "
                   "env-steps/s (goal >= 20x)")
    out += ["", "## Batched engine (B swarms x 36 UAVs)", "",
            "| B | engine env-steps/s | engine agent-steps/s | SwarmVecEnv agent-steps/s | "
            "physics floor agent-steps/s | engine / physics time | VMAS navigation "
            "agent-steps/s | engine / VMAS |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        vm = r.get("vmas")
        ratio = "-" if vm is None else f"{r['engine'] / vm:.1f}x"
        out.append(
            f"| {r['B']} | {fmt(r['engine'])} | {fmt(r['engine'] * N)} | "
            f"{fmt(r['vec_env'] * N)} | {fmt(r['physics'] * N)} | {r['overhead']:.2f}x | "
            f"{fmt(None if vm is None else vm * N)} | {ratio} |")
    out += ["", "Goals: engine / physics time <= 1.5x; engine / VMAS >= 15x at B = 1024."]
    return out
