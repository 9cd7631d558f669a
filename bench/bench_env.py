"""Throughput of swarm-env next to its bare physics and its peers (MPE2, VMAS), in one run.

    python bench/bench_env.py                      # full table, to runs/bench/ (a new file)
    python bench/bench_env.py --update-record      # ... to bench/RESULTS.md, the record
    python bench/bench_env.py --quick              # a few seconds: smoke test, writes nothing
    python bench/bench_env.py --sizes 1,64 --ppo --no-peers   # chosen sizes, PPO, no peers

Entries (N = 36 agents everywhere, random actions, no episode ends while timing):

- ``parallel_env()``: env-steps/s of the PettingZoo env, and of MPE2 ``simple_spread``
  (N = 36, continuous actions);
- per batch size B: the batched engine (``step`` + ``observations``), the ``SwarmVecEnv``
  SB3 API on top of it, the bare physics substeps of the same B x N UAVs (the floor), and
  VMAS ``navigation`` (N = 36, CPU, ``world_spawning_x = y = 3``, else its reset never ends);
- ``--ppo``: PPO wall-clock timesteps/s on ``SwarmVecEnv`` versus the SuperSuit route
  (``black_death_v3`` + ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``) on the
  same env settings and PPO hyperparameters.

The peers (MPE2, VMAS, SuperSuit: the ``bench`` extra, pinned to the tested releases) are
asked for unless ``--no-peers``: a peer that fails to import is an error, not a silent gap
in the table. Timings are medians over repeats, and the entries of one table row are
interleaved inside each repeat, so that load on a shared machine hits them alike: compare
the ratios, which are measured in the same process, rather than the absolute numbers.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import importlib.util
import os
import platform
import statistics
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

import swarm_env
from swarm_env.cli import check_output, run_cli
from swarm_env.config import MAX_CYCLES, make_config
from swarm_env.sim import physics
from swarm_env.sim.engine import SwarmEngine

N = 36
RESULTS = Path(__file__).with_name("RESULTS.md")  # the committed record (--update-record)
RUNS = Path(__file__).resolve().parents[1] / "runs" / "bench"  # default: a new file here
ENDLESS = MAX_CYCLES  # the longest accepted episode: none ends while timing
# Random actions climb (docs/design.md, section 7) and the flight envelope would end the
# UAVs one by one: the timed episodes run without it, so every entry does the same work.
TIMED = {"max_cycles": ENDLESS, "ground_level": None, "envelope_radius": None}


def interleaved(entries: dict, repeats: int, seconds: float) -> dict[str, float]:
    """Median seconds per call of each ``entries`` callable, interleaved per repeat.

    Each callable is first timed once (warm-up) to pick how many calls fill ``seconds``.
    """
    calls = {}
    for name, func in entries.items():
        t0 = time.perf_counter()
        func()
        calls[name] = max(1, int(seconds / max(time.perf_counter() - t0, 1e-6)))
    samples: dict[str, list[float]] = {name: [] for name in entries}
    for _ in range(repeats):
        for name, func in entries.items():
            t0 = time.perf_counter()
            for _ in range(calls[name]):
                func()
            samples[name].append((time.perf_counter() - t0) / calls[name])
    return {name: statistics.median(s) for name, s in samples.items()}


# ---------------------------------------------------------------- the entries
def parallel_env_step():
    """One ``parallel_env().step`` with random actions (drawn in advance)."""
    env = swarm_env.parallel_env(**TIMED)
    env.reset(seed=0)
    pool = np.random.default_rng(0).uniform(-1, 1, (16, N, 3))
    count = [0]

    def step():
        a = pool[count[0] % len(pool)]
        count[0] += 1
        env.step(dict(zip(env.agents, a)))

    return step


def engine_step(num_swarms: int, backend: str = "auto"):
    """One batched ``SwarmEngine.step`` plus ``observations`` (host arrays) for
    ``num_swarms`` swarms."""
    engine = SwarmEngine(make_config(backend=backend, **TIMED), num_swarms)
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


def _peer(name: str):
    """Import the peer module ``name``; ImportError saying how to install it or skip it."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ImportError(f"the benchmark peer {name!r} does not import ({exc}): "
                          "pip install -e '.[bench]', or pass --no-peers") from None


def mpe2_step():
    """One MPE2 ``simple_spread`` step, N = 36, continuous actions (mpe2 1.1 names it
    ``simple_spread_v3``, 1.2 ``simple_spread_v4``)."""
    _peer("mpe2")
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


def vmas_step(num_envs: int):
    """One VMAS ``navigation`` step, N = 36 on CPU, ``num_envs`` envs."""
    vmas = _peer("vmas")
    env = vmas.make_env("navigation", num_envs=num_envs, device="cpu", continuous_actions=True,
                        seed=0, n_agents=N, world_spawning_x=3, world_spawning_y=3)
    actions = [env.get_random_action(agent) for agent in env.agents]

    def step():
        env.step(actions)

    return step


# ------------------------------------------------------------------------- PPO
class EndEpisodeForBlackDeath(BaseParallelWrapper):
    """ParallelEnv shim: flag every agent terminated *and* truncated when the episode ends.

    SuperSuit 3.11's ``black_death_v3`` ends an episode only when every agent of the step
    is ``terminations & truncations``; a time limit (truncation only) or the last UAV's
    death (termination only) never satisfy that, so without this shim the vector env never
    resets and steps a finished episode. The cost: SB3 then sees time-outs as terminal.
    """

    def step(self, actions):
        """Step the env; on its last step, flag all agents terminated and truncated."""
        obs, rew, term, trunc, info = self.env.step(actions)
        if not self.env.agents:
            term = dict.fromkeys(term, True)
            trunc = dict.fromkeys(trunc, True)
        return obs, rew, term, trunc, info


def supersuit_vec_env(num_swarms: int, **kwargs):
    """The standard SuperSuit route to an SB3 VecEnv of num_swarms x N slots."""
    from stable_baselines3.common.vec_env import VecMonitor

    ss = _peer("supersuit")

    env = ss.black_death_v3(EndEpisodeForBlackDeath(swarm_env.parallel_env(**kwargs)))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, num_swarms, num_cpus=0, base_class="stable_baselines3")
    # VecMonitor is needed, not optional: parallel_env's infos carry its own "episode"
    # metrics (no "r"), which SB3's logger would otherwise read and fail on.
    return VecMonitor(venv)


def bench_ppo(num_swarms: int, n_steps: int, rollouts: int, repeats: int,
              env_kwargs: dict) -> dict:
    """PPO wall-clock timesteps/s (and random-action VecEnv steps/s) of both routes.

    Torch runs one thread unless ``--threads`` says otherwise (SB3's advice for small MLP
    policies on CPU; with two threads on a busy 2-core machine every small op stalls).
    """
    import torch
    from stable_baselines3 import PPO

    from swarm_env.envs.vec_env import SwarmVecEnv
    routes = {"SwarmVecEnv": lambda: SwarmVecEnv(num_swarms=num_swarms, seed=0, **env_kwargs),
              "SuperSuit": lambda: supersuit_vec_env(num_swarms, **env_kwargs)}
    models, envs = {}, {}
    for name, make in routes.items():
        envs[name] = make()
        torch.manual_seed(0)  # SuperSuit's ConcatVecEnv has no seed(): PPO(seed=...) raises
        models[name] = PPO("MlpPolicy", envs[name], n_steps=n_steps,
                           batch_size=num_swarms * N * n_steps // 4, n_epochs=4,
                           policy_kwargs={"net_arch": [64, 64]}, device="cpu", verbose=0)
        models[name].learn(num_swarms * N * n_steps)  # warm-up: JIT cache, torch kernels
    timesteps = rollouts * num_swarms * N * n_steps
    wall: dict[str, list[float]] = {name: [] for name in routes}
    for _ in range(repeats):
        for name, model in models.items():
            t0 = time.perf_counter()
            model.learn(timesteps, reset_num_timesteps=False)
            wall[name].append(time.perf_counter() - t0)
    steppers = {}
    for name, venv in envs.items():
        venv.reset()
        pool = np.random.default_rng(0).uniform(-1, 1, (4, venv.num_envs, 3)).astype(np.float32)

        def step(venv=venv, pool=pool, count=[0]):  # noqa: B006 - a per-entry counter
            venv.step(pool[count[0] % len(pool)])
            count[0] += 1

        steppers[name] = step
    env_time = interleaved(steppers, repeats=3, seconds=0.3)
    return {name: {"ppo_timesteps_per_s": timesteps / statistics.median(wall[name]),
                   "vec_env_steps_per_s": venv_rate(envs[name], env_time[name])}
            for name in routes}


def venv_rate(venv, seconds_per_step: float) -> float:
    """Slot-steps (agent-steps) per second of a VecEnv stepping in ``seconds_per_step``."""
    return venv.num_envs / seconds_per_step


# ------------------------------------------------------------------ reporting
VERSIONED = ("swarm-env", "numpy", "numba", "torch", "stable-baselines3", "supersuit",
             "pettingzoo", "mpe2", "vmas")


def versions(names=VERSIONED) -> dict[str, str]:
    """Python's and the installed versions of the packages ``names`` the numbers depend on."""
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine() -> str:
    """CPU model, core count and OS of this machine."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical cores, {platform.system()} {platform.machine()}"


def load() -> str:
    """1-minute load average (how busy the machine was), or 'n/a'."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "n/a"


def threads() -> str:
    """Thread counts of numba and torch (the two parallel runtimes in play)."""
    import numba
    text = f"numba {numba.get_num_threads()} threads"
    if "torch" in sys.modules:
        text += f", torch {sys.modules['torch'].get_num_threads()} threads"
    return text


def _fmt(x: float | None, digits: int = 0) -> str:
    return "-" if x is None else f"{x:,.{digits}f}"


def main(argv=None) -> dict:
    """Run the benchmark (command-line options: ``--help``); returns the measured rates."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="tiny run for smoke tests (B in {1, 4}, short timings)")
    parser.add_argument("--sizes", type=sizes_arg, default=None,
                        help="comma-separated batch sizes B (default 1,64,256,1024)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per entry")
    parser.add_argument("--seconds", type=float, default=0.5,
                        help="target seconds per timed repeat of an entry")
    parser.add_argument("--threads", type=int, default=None,
                        help="numba and torch threads (default: the libraries' own)")
    parser.add_argument("--ppo", action="store_true", help="also time PPO on both SB3 routes")
    parser.add_argument("--ppo-swarms", type=int, default=8, help="swarms of the PPO runs")
    parser.add_argument("--no-peers", action="store_true", help="skip MPE2 and VMAS")
    parser.add_argument("--output", type=Path, default=None,
                        help="markdown results file (default: a new file in runs/bench/; "
                             "--quick: none)")
    parser.add_argument("--update-record", action="store_true",
                        help="write the committed record bench/RESULTS.md")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.seconds <= 0 or args.ppo_swarms < 1:
        parser.error("--repeats and --ppo-swarms must be >= 1 and --seconds > 0")
    if args.quick:
        sizes = args.sizes or [1, 4]
        repeats, seconds = 2, 0.02
    else:
        sizes = args.sizes or [1, 64, 256, 1024]
        repeats, seconds = args.repeats, args.seconds
    if args.threads is not None:
        import numba
        import torch
        numba.set_num_threads(args.threads)
        torch.set_num_threads(args.threads)
    if args.update_record and args.output is not None:
        parser.error("--update-record writes bench/RESULTS.md: give it or --output, not both")
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    output = RESULTS if args.update_record else args.output if args.output is not None \
        else None if args.quick else RUNS / f"bench_env-{stamp}.md"
    check_output(parser, "--output", None if output is None else str(output), suffix=".md")
    load_before = load()
    started = time.perf_counter()

    # parallel_env and MPE2 (B = 1)
    entries = {"parallel_env": parallel_env_step(), "physics": physics_step(1)}
    if not args.no_peers:
        entries["mpe2"] = mpe2_step()
    t = interleaved(entries, repeats, seconds)
    single = {name: 1.0 / value for name, value in t.items()}

    # the batched engine, its VecEnv, its physics floor and VMAS at each B
    rows = []
    for b in sizes:
        entries = {"engine": engine_step(b), "vec_env": vec_env_step(b),
                   "physics": physics_step(b)}
        if not args.no_peers:
            entries["vmas"] = vmas_step(b)
        t = interleaved(entries, repeats if b < 1024 or args.no_peers else min(repeats, 3),
                        seconds)
        rows.append({"B": b, **{name: b / value for name, value in t.items()},
                     "overhead": t["engine"] / t["physics"]})

    thread_text = threads()  # of the tables above (the PPO section may change torch's)
    ppo = None
    if args.ppo:
        import torch
        torch_threads = torch.get_num_threads()
        if args.threads is None:
            torch.set_num_threads(1)
        ppo_threads = torch.get_num_threads()
        env_kwargs = {"max_cycles": 100, "strikes": {"rate": 0.1}}
        try:
            if args.quick:
                ppo = bench_ppo(1, n_steps=8, rollouts=1, repeats=1, env_kwargs=env_kwargs)
            else:
                ppo = bench_ppo(args.ppo_swarms, n_steps=64, rollouts=2, repeats=2,
                                env_kwargs=env_kwargs)
        finally:
            torch.set_num_threads(torch_threads)
    elapsed = time.perf_counter() - started

    if ppo is not None:
        ppo["torch_threads"] = ppo_threads
    lines = report(single, rows, ppo, args, argv, load_before, elapsed, thread_text)
    publish(lines, output)
    return {"single": single, "batched": rows, "ppo": ppo}


def sizes_arg(text: str) -> list[int]:
    """argparse type of ``--sizes``: comma-separated swarm counts, each >= 1."""
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--sizes wants integers like 1,64,256; got {text!r}"
                                         ) from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"--sizes wants integers >= 1; got {text!r}")
    return sizes


def publish(lines: list[str], output: Path | None) -> None:
    """Print the report and write it to ``output`` (when there is one)."""
    print("\n".join(lines))
    if output is not None:
        output.write_text("\n".join(lines) + "\n")
        print(f"\nwritten to {output}")


def report(single, rows, ppo, args, argv, load_before, elapsed, thread_text) -> list[str]:
    """Markdown lines of the results (printed and written to the results file)."""
    cmd = " ".join(["python bench/bench_env.py", *(sys.argv[1:] if argv is None else argv)])
    v = versions()
    out = [
        "# swarm-env benchmark",
        "",
        f"Command: `{cmd}`  ",
        f"Date: {datetime.datetime.now().isoformat(timespec='seconds')}, run time "
        f"{elapsed:.0f} s  ",
        f"Machine: {machine()}; load average {load_before} before, {load()} after; "
        f"{thread_text}  ",
        "Versions: " + ", ".join(f"{k} {val}" for k, val in v.items()),
        "",
        "Random actions, N = 36 agents, no episode ends while timing; medians of "
        f"{'2' if args.quick else args.repeats} interleaved repeats.",
        "",
        "## PettingZoo parallel_env (one swarm)",
        "",
        "| entry | env-steps/s | agent-steps/s |",
        "|---|---:|---:|",
        f"| `swarm_env.parallel_env()` | {_fmt(single['parallel_env'])} | "
        f"{_fmt(single['parallel_env'] * N)} |",
        f"| bare physics of one env step (10 RK4 substeps) | {_fmt(single['physics'])} | "
        f"{_fmt(single['physics'] * N)} |",
    ]
    if "mpe2" in single:
        out.append(f"| MPE2 `simple_spread` (continuous) | {_fmt(single['mpe2'])} | "
                   f"{_fmt(single['mpe2'] * N)} |")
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
            f"| {r['B']} | {_fmt(r['engine'])} | {_fmt(r['engine'] * N)} | "
            f"{_fmt(r['vec_env'] * N)} | {_fmt(r['physics'] * N)} | {r['overhead']:.2f}x | "
            f"{_fmt(None if vm is None else vm * N)} | {ratio} |")
    out += ["", "Goals: engine / physics time <= 1.5x; engine / VMAS >= 15x at B = 1024."]
    if ppo is not None:
        ours, theirs = ppo["SwarmVecEnv"], ppo["SuperSuit"]
        out += ["", f"## PPO wall-clock ({'1' if args.quick else args.ppo_swarms} swarms x 36 "
                "slots, same env settings and hyperparameters)", "",
                "| route | PPO timesteps/s | VecEnv agent-steps/s (random actions) |",
                "|---|---:|---:|",
                f"| `SwarmVecEnv` | {_fmt(ours['ppo_timesteps_per_s'])} | "
                f"{_fmt(ours['vec_env_steps_per_s'])} |",
                f"| SuperSuit `black_death_v3` + `pettingzoo_env_to_vec_env_v1` + "
                f"`concat_vec_envs_v1` + `VecMonitor` | {_fmt(theirs['ppo_timesteps_per_s'])} | "
                f"{_fmt(theirs['vec_env_steps_per_s'])} |",
                "",
                f"- PPO on SwarmVecEnv / SuperSuit = "
                f"{ours['ppo_timesteps_per_s'] / theirs['ppo_timesteps_per_s']:.2f}x "
                "(goal >= 2x); the env alone: "
                f"{ours['vec_env_steps_per_s'] / theirs['vec_env_steps_per_s']:.1f}x",
                "- env settings `max_cycles=100, strikes={'rate': 0.1}`; PPO `MlpPolicy` "
                "[64, 64], n_steps 64 (8 in --quick), batch = rollout / 4, 4 epochs, CPU, "
                f"torch {ppo['torch_threads']} thread(s); SuperSuit serial (`num_cpus=0`)"]
    return out


if __name__ == "__main__":
    sys.exit(run_cli(main))
