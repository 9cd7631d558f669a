"""An input campaign against swarm-env, run the way an outside tester would.

    python tools/campaign.py                 # every group (about 10 minutes on 2 cores)
    python tools/campaign.py --groups cli memory --json out/campaign.json

Groups: PettingZoo's own test block on several configs, PettingZoo conversions and
wrappers, RLlib's env checker with early strikes, the SB3 VecEnv contract, fuzzed configs,
actions and seeds, abuse of every command-line script, long random episodes and memory at
the largest accepted configs. A check passes when the input either works (and the env stays
finite) or gets the documented error: ValueError/TypeError naming the field, agent or seed
with nothing changed, or for a script one ``error:`` line on stderr and exit status 2.
Prints checks tried / passed per group and every failure; exit status 1 if any failed.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import tempfile
import traceback
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import swarm_env  # noqa: E402

CONFIGS = {
    "default": {},
    "strikes": {"strikes": {"rate": 1.0, "start_time": 0.5, "uavs_per_strike": 2}},
    "scatter": {"initial": "scatter"},
    "thrust_torque": {"action_mode": "thrust_torque"},
    "numpy_backend": {"backend": "numpy"},
    "paper": {"initial": "paper", "disturbance_phase": "zero"},
    "small_grid_comm": {"rows": 2, "cols": 3, "comm_radius": 12.0},
    "cluster_strikes": {"strikes": {"rate": 0.5, "targeting": "cluster",
                                    "uavs_per_strike": 3}},
}
RESULTS: list[dict] = []


def check(group: str, name: str, fn: Callable[[], object]) -> None:
    """Run one check; record pass/fail with the exception text."""
    try:
        fn()
        RESULTS.append({"group": group, "check": name, "passed": True})
    except Exception as exc:  # noqa: BLE001 - every failure is a finding
        RESULTS.append({"group": group, "check": name, "passed": False,
                        "error": f"{type(exc).__name__}: {exc}"[:400],
                        "where": traceback.format_exc(limit=3)[-600:]})


def expect_error(fn: Callable[[], object], *words: str) -> None:
    """``fn()`` must raise ValueError/TypeError whose message names every word."""
    try:
        fn()
    except (ValueError, TypeError) as exc:
        text = str(exc)
        missing = [w for w in words if w not in text]
        if missing:
            raise AssertionError(f"error {text!r} does not name {missing}") from None
        return
    raise AssertionError(f"no error (expected one naming {words})")


# ------------------------------------------------------------------- PettingZoo
def group_pettingzoo() -> None:
    from pettingzoo.test import (
        api_test,
        max_cycles_test,
        parallel_api_test,
        parallel_seed_test,
        render_test,
        seed_test,
    )

    for name, kw in CONFIGS.items():
        check("pettingzoo", f"parallel_api_test[{name}]", lambda kw=kw: parallel_api_test(
            swarm_env.parallel_env(max_cycles=100, **kw), num_cycles=100))
        check("pettingzoo", f"api_test[{name}]", lambda kw=kw: api_test(
            swarm_env.env(max_cycles=60, **kw), num_cycles=60))
        check("pettingzoo", f"parallel_seed_test[{name}]", lambda kw=kw: parallel_seed_test(
            lambda **k: swarm_env.parallel_env(max_cycles=50, **kw, **k)))
        check("pettingzoo", f"seed_test[{name}]", lambda kw=kw: seed_test(
            lambda **k: swarm_env.env(max_cycles=50, **kw, **k)))
    check("pettingzoo", "max_cycles_test", lambda: max_cycles_test(swarm_env))
    check("pettingzoo", "render_test", lambda: render_test(
        lambda render_mode=None: swarm_env.env(render_mode=render_mode)))
    for name, kw in (("strikes", CONFIGS["strikes"]), ("scatter", CONFIGS["scatter"])):
        check("pettingzoo", f"full_episode_determinism[{name}]",
              lambda kw=kw: _full_episode_determinism(kw))


def _full_episode_determinism(kw: dict) -> None:
    def run():
        env = swarm_env.parallel_env(max_cycles=300, **kw)
        obs, _ = env.reset(seed=12)
        rng, total = np.random.default_rng(3), []
        while env.agents:
            obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
            total.append(sum(rew.values()))
        return total, env.episode_metrics()
    assert run() == run()


def group_conversions() -> None:
    from pettingzoo.test import api_test, parallel_api_test
    from pettingzoo.utils import aec_to_parallel, parallel_to_aec
    from pettingzoo.utils.wrappers import BaseParallelWrapper, ClipOutOfBoundsWrapper

    check("conversions", "aec_to_parallel(env())", lambda: parallel_api_test(
        aec_to_parallel(swarm_env.env(max_cycles=40, **CONFIGS["strikes"])), num_cycles=40))
    check("conversions", "parallel_to_aec(parallel_env())", lambda: api_test(
        parallel_to_aec(swarm_env.parallel_env(max_cycles=40, **CONFIGS["strikes"])),
        num_cycles=40))
    check("conversions", "ClipOutOfBoundsWrapper", lambda: api_test(
        ClipOutOfBoundsWrapper(swarm_env.raw_env(max_cycles=30)), num_cycles=30))
    check("conversions", "BaseParallelWrapper", lambda: parallel_api_test(
        BaseParallelWrapper(swarm_env.parallel_env(max_cycles=30)), num_cycles=30))

    def pickled():
        import pickle
        env = swarm_env.parallel_env(max_cycles=20, **CONFIGS["strikes"])
        env.reset(seed=0)
        clone = pickle.loads(pickle.dumps(env))
        clone.reset(seed=0)
        a = env.step({})[0]
        b = clone.step({})[0]
        assert all(np.array_equal(a[k], b[k]) for k in a)
    check("conversions", "pickle round trip", pickled)
    check("conversions", "deepcopy", lambda: copy.deepcopy(swarm_env.parallel_env()).reset(seed=1))


# ------------------------------------------------------------------------ RLlib
def group_rllib() -> None:
    try:
        from ray.rllib.utils.pre_checks.env import check_multiagent_environments

        from swarm_env.rllib import SwarmRLlibEnv
    except ImportError as exc:
        check("rllib", "import", lambda exc=exc: (_ for _ in ()).throw(exc))
        return
    cases = {
        "default": {},
        "strike_at_step_1": {"strikes": [(0.1, ["uav_3"])]},
        "rate_from_t0": {"strikes": {"rate": 5.0, "start_time": 0.0}},
        "everyone_struck": {"rows": 1, "cols": 2, "strikes": [(0.1, ["uav_1", "uav_2"])]},
        "thrust_torque": {"action_mode": "thrust_torque", "strikes": [(0.1, ["uav_7"])]},
        "time_limit_strike": {"max_cycles": 3, "strikes": [(0.3, ["uav_2"])]},
    }
    for name, kw in cases.items():
        check("rllib", f"check_multiagent_environments[{name}]",
              lambda kw=kw: check_multiagent_environments(SwarmRLlibEnv(kw)))


# ------------------------------------------------------------------------ VecEnv
def group_vecenv() -> None:
    from stable_baselines3.common.vec_env import VecNormalize

    from swarm_env.envs.vec_env import SwarmVecEnv, SwarmVecMonitor

    def contract():
        venv = SwarmVecEnv(num_swarms=3, seed=0, max_cycles=30, **CONFIGS["strikes"])
        obs = venv.reset()
        assert obs.shape == (108, 55) and obs.dtype == np.float32
        for _ in range(40):
            obs, rew, done, infos = venv.step(np.zeros((108, 3), np.float32))
            assert obs.shape == (108, 55) and rew.shape == done.shape == (108,)
            assert len(infos) == 108 and np.isfinite(obs).all()
        assert len(venv.get_attr("swarm")) == 108
    check("vecenv", "step/reset contract", contract)
    check("vecenv", "VecNormalize", lambda: VecNormalize(
        SwarmVecEnv(num_swarms=2, seed=0, max_cycles=10)).reset())
    check("vecenv", "SwarmVecMonitor", lambda: SwarmVecMonitor(
        SwarmVecEnv(num_swarms=2, seed=0, max_cycles=10)).reset())
    for bad, words in ((True, ("num_swarms",)), (0, ("num_swarms",)), (2.5, ("num_swarms",))):
        check("vecenv", f"num_swarms={bad!r}", lambda b=bad, w=words: expect_error(
            lambda: SwarmVecEnv(num_swarms=b), *w))
    for bad in (-1, 1.5, "3", True):
        check("vecenv", f"seed={bad!r}", lambda b=bad: expect_error(
            lambda: SwarmVecEnv(num_swarms=2, seed=b), "seed"))

    def bad_actions():
        venv = SwarmVecEnv(num_swarms=2, seed=0)
        venv.reset()
        for actions in (np.full((72, 3), "x"), np.zeros((72, 2)), np.zeros((72, 3)) + 1j):
            expect_error(lambda a=actions: venv.step(a), "actions")
    check("vecenv", "odd actions rejected", bad_actions)


# ------------------------------------------------------------------- fuzzing
ODD_VALUES = [np.int64(3), np.float64(2.5), np.float32(7.0), True, False, None, "x", "5",
              float("nan"), float("inf"), -float("inf"), -1, 0, 1e300, -1e300, 1e-300,
              [1, 2], (3.0,), {"a": 1}, np.array([1.0, 2.0]), 10**30, 2]


def group_config_fuzz(trials: int) -> None:
    """Random field x odd value: accepted and finite, or an error naming the field."""
    from swarm_env.config import EnvConfig

    fields = [f for f in EnvConfig.__dataclass_fields__ if f not in ("reward", "quad",
                                                                     "attitude", "strikes")]
    nested = {"quadrotor": ["mass", "gravity", "inertia", "drag", "arm_length"],
              "attitude_gains": ["h", "k", "robust", "sat_width"],
              "reward_weights": ["coverage", "holes", "repair"],
              "strikes": ["rate", "uavs_per_strike", "targeting", "start_time",
                          "max_strikes", "region", "schedule"]}
    rng = np.random.default_rng(0)
    for k in range(trials):
        value = ODD_VALUES[rng.integers(len(ODD_VALUES))]
        if rng.random() < 0.7:
            name = fields[rng.integers(len(fields))]
            kwargs, label = {name: value}, name
        else:
            outer = list(nested)[rng.integers(len(nested))]
            inner = nested[outer][rng.integers(len(nested[outer]))]
            kwargs, label = {outer: {inner: value}}, inner
        check("config_fuzz", f"{k}: {kwargs!r}"[:120],
              lambda kw=kwargs, lb=label: _accepted_or_named(kw, lb))


def _accepted_or_named(kwargs: dict, label: str) -> None:
    try:
        env = swarm_env.parallel_env(max_cycles=5, **kwargs)
    except (ValueError, TypeError) as exc:
        if label not in str(exc):
            raise AssertionError(f"error does not name {label!r}: {exc}") from None
        return
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        if not env.agents:
            break
        obs, rew, *_ = env.step({a: np.ones(env.action_space(a).shape) for a in env.agents})
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())


# (action for uav_1, what must happen): "reject" = an error naming uav_1, nothing changed
ODD_ACTIONS = [
    (np.array(["a", "b", "c"]), "reject"), (["x", "y", "z"], "reject"), ({"a": 1}, "reject"),
    (np.array([1j, 0, 0]), "reject"), (np.array([np.nan, 0, 0]), "reject"),
    (np.array([0, np.inf, 0]), "reject"), (np.zeros(2), "reject"), (np.zeros(4), "reject"),
    (np.zeros((3, 1)), "reject"), (5.0, "reject"), (object(), "reject"),
    ([0.1, "a", 0.3], "reject"), (None, "accept"), (np.array([True, False, True]), "accept"),
    (np.array([3, -7, 1]), "accept"), (np.array([1e300, -1e300, 0.0]), "accept"),
    ([0.1, 0.2, 0.3], "accept"), (np.float32([0.5, 0.5, 0.5]), "accept"),
]


def group_action_fuzz() -> None:
    """Every odd action for uav_1: accepted (finite), or an error naming uav_1 and
    nothing changed; the same through the AEC env at uav_1's turn."""
    for k, (action, want) in enumerate(ODD_ACTIONS):
        check("action_fuzz", f"parallel[{k}] {action!r} -> {want}"[:80],
              lambda a=action, w=want: _parallel_action(a, w))
        if action is not None:
            check("action_fuzz", f"aec[{k}] {action!r} -> {want}"[:80],
                  lambda a=action, w=want: _aec_action(a, w))


def _parallel_action(action, want: str) -> None:
    env = swarm_env.parallel_env(max_cycles=10)
    env.reset(seed=0)
    before = [x.copy() for x in env.unwrapped.engine.backend.arrays]
    try:
        obs, *_ = env.step({"uav_1": action})
    except (ValueError, TypeError) as exc:
        if want != "reject" or "uav_1" not in str(exc):
            raise AssertionError(f"unexpected error: {exc}") from None
        after = env.unwrapped.engine.backend.arrays
        assert all(np.array_equal(a, b) for a, b in zip(before, after)), "state changed"
        env.step({})  # and the env goes on
        return
    assert want == "accept", "accepted an action that must be rejected"
    assert all(np.isfinite(o).all() for o in obs.values())


def _aec_action(action, want: str) -> None:
    env = swarm_env.env(max_cycles=10)
    env.reset(seed=0)
    try:
        env.step(action)
    except (ValueError, TypeError) as exc:
        if want != "reject" or "uav_1" not in str(exc):
            raise AssertionError(f"unexpected error: {exc}") from None
        assert env.agent_selection == "uav_1"
        env.step(np.zeros(3))  # a good action at the same turn goes through
        assert env.agent_selection == "uav_2"
        return
    assert want == "accept", "accepted an action that must be rejected"


def group_seed_fuzz() -> None:
    for seed in (-1, 2**64, 1.5, True, "3", [1], float("nan")):
        check("seed_fuzz", f"parallel_env.reset(seed={seed!r})", lambda s=seed: expect_error(
            lambda: swarm_env.parallel_env().reset(seed=s), "seed"))
    for seed in (0, np.int64(5), np.uint32(7), 2**63 - 1, None):
        check("seed_fuzz", f"parallel_env.reset(seed={seed!r}) works",
              lambda s=seed: swarm_env.parallel_env().reset(seed=s))

    def engine_half_reset():
        engine = swarm_env.SwarmEngine(swarm_env.make_config(), 2)
        engine.reset(seeds=0)
        for _ in range(20):
            engine.step(np.zeros((2, 36, 3)))
        before = engine.state.copy(), engine.steps.copy()
        for seeds in ([5, -1], 1.5, "x", [1, 2, 3], [True, 2]):
            expect_error(lambda s=seeds: engine.reset(seeds=s), "seed")
        assert np.array_equal(before[0], engine.state) and (engine.steps == 20).all()
    check("seed_fuzz", "engine reset validates before it changes anything", engine_half_reset)


# ------------------------------------------------------------------------- CLIs
def _scripts() -> dict[str, list[list[str]]]:
    """Per script, argument lists that are user errors."""
    tmp = Path(tempfile.mkdtemp(prefix="campaign-"))
    text_zip = tmp / "text.zip"
    text_zip.write_text("not a model")
    empty_zip = tmp / "empty.zip"
    zipfile.ZipFile(empty_zip, "w").close()
    junk_zip = tmp / "junk.zip"
    with zipfile.ZipFile(junk_zip, "w") as z:
        z.writestr("data", "{not json")
    folder = tmp / "folder.zip"
    folder.mkdir()
    unwritable = "/proc/campaign/out.json"
    common = [["--bogus"], ["--seed", "-1"], ["--seed", "x"], ["--episodes", "0"]]
    models = [["--model", str(p)] for p in (tmp / "missing.zip", text_zip, empty_zip,
                                            junk_zip, folder)]
    out = {
        "baselines/ccc_policy.py": [["--eval", *a] for a in common] + [
            ["--eval", "--control-dt", "0.015"], ["--eval", "--control-dt", "abc"],
            ["--eval", "--json", unwritable], ["--eval", "--plot", "/etc/passwd"],
            ["--eval", "--video", str(tmp / "v.avi")], ["--eval", "--scenario", "nope"], []],
        "baselines/compare.py": common + [["--quick", *m] for m in models] + [
            ["--json", unwritable], ["--plot", str(tmp / "x.jpg")],
            ["--methods", "nope"], ["--video", unwritable + ".mp4"]],
        "agents/evaluate.py": common + [["--quick", "--episodes", "1", *m] for m in models]
        + [["--algo", "A2C", "--model", str(ROOT / "agents/models/ppo_repair.zip"),
            "--quick", "--episodes", "1"], ["--json", unwritable]],
        "agents/train_ppo.py": [["--output", str(tmp / "run"), *a] for a in (
            ["--bogus"], ["--seed", "-1"], ["--timesteps", "0"],
            ["--resume", str(tmp / "missing.zip")], ["--resume", str(text_zip)],
            ["--learning-rate", "nan"], ["--shift-setting", "nope=1"],
            ["--action-layer", "shift", "--shift-setting", "brake_accel=-1"],
            ["--shift-setting", "brake_accel=3"])] + [["--output", unwritable]],
        "agents/train_rllib.py": [["--bogus"], ["--iterations", "0"], ["--seed", "-1"],
                                  ["--evaluate", str(tmp / "missing")],
                                  ["--evaluate", str(text_zip)],
                                  ["--env-kwargs", "{not json"],
                                  ["--env-kwargs", '{"spacing": -1}']],
        "bench/bench_env.py": [["--bogus"], ["--sizes", "0"], ["--repeats", "0"],
                               ["--output", unwritable]],
        "bench/collocation_scaling.py": [["--bogus"], ["--sizes", "1"], ["--sizes", "2"]],
        "agents/seed_table.py": [["--bogus"], ["--learned", str(tmp / "missing.json"),
                                              "--baselines", str(tmp / "missing.json")],
                                 ["--learned", str(text_zip), "--baselines", str(text_zip)]],
        "tools/shift_sweep.py": [["--bogus"], ["--episodes", "0"],
                                 ["--settings", "{not json"], ["--settings", '{"nope": 1}'],
                                 ["--settings", '{"brake_accel": -1}'], ["--settings", "[1]"]],
    }
    if (ROOT / "agents/marl_benchmark.py").is_file():
        out["agents/marl_benchmark.py"] = [
            ["--bogus"], ["--frames", "0"], ["--algorithms", "nope"], ["--seeds", "-1"],
            ["--frames", "1000", "--frames-per-batch", "300"], ["--out", unwritable]]
    for extra in ("bench/bench_marl.py", "bench/bench_torch.py",
                  "bench/bench_rllib.py"):
        if (ROOT / extra).is_file():
            out[extra] = [["--bogus"]]
    return out


def group_cli() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "SWARM_ENV_DEBUG": ""}
    for script, cases in _scripts().items():
        for argv in cases:
            label = f"{script} {' '.join(argv)}"[:110]
            check("cli", label, lambda s=script, a=argv: _cli_user_error(s, a, env))


def _cli_user_error(script: str, argv: list[str], env: dict) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / script), *argv], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    if "Traceback" in proc.stderr:
        raise AssertionError(f"traceback: {proc.stderr[-300:]}")
    if proc.returncode != 2:
        raise AssertionError(f"exit status {proc.returncode}, stderr {proc.stderr[-200:]!r}")
    last = [line for line in proc.stderr.strip().splitlines() if line.strip()][-1]
    if "error:" not in last:
        raise AssertionError(f"last stderr line is not an error: {last!r}")


# ---------------------------------------------------------------- long episodes
def group_long() -> None:
    for mode in ("acceleration", "thrust_torque"):
        for initial in ("scatter", "formed"):
            check("long", f"3000 random steps [{mode}, {initial}]",
                  lambda m=mode, i=initial: _long_episode(m, i))


def _long_episode(mode: str, initial: str) -> None:
    env = swarm_env.parallel_env(action_mode=mode, initial=initial, max_cycles=3000,
                                 strikes={"rate": 0.05, "start_time": 10.0})
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    while env.agents:
        obs, rew, *_ = env.step({a: rng.uniform(-1, 1, env.action_space(a).shape)
                                 for a in env.agents})
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())
    g = env.geometry
    assert np.isfinite(g.pos).all() and np.abs(g.pos).max() < 1e4
    json.dumps(env.episode_metrics(), allow_nan=False)


# ---------------------------------------------------------------------- memory
MEMORY_LIMIT_MB = 500


def group_memory() -> None:
    cases = {"4096 UAVs (numba)": "rows=64, cols=64",
             "256 UAVs (numpy)": "rows=16, cols=16, backend='numpy'",
             "strike rate at its bound": "strikes={'rate': 100.0}",
             "max_cycles 1e7 with strikes": "max_cycles=10**7, strikes={'rate': 100.0}"}
    for name, kwargs in cases.items():
        check("memory", f"reset {name} < {MEMORY_LIMIT_MB} MB",
              lambda kw=kwargs: _peak_memory(kw))
    check("memory", "strike rate 1e9 is refused", lambda: expect_error(
        lambda: swarm_env.parallel_env(strikes={"rate": 1e9}), "StrikeConfig.rate"))


def _peak_memory(kwargs: str) -> None:
    code = ("import resource, swarm_env\n"
            "base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            f"env = swarm_env.parallel_env({kwargs})\n"
            "env.reset(seed=0)\n"
            "env.step({})\n"
            "print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1024)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    if proc.returncode != 0:
        raise AssertionError(proc.stderr[-300:])
    grown = float(proc.stdout.split()[-1])
    if grown > MEMORY_LIMIT_MB:
        raise AssertionError(f"{grown:.0f} MB")


GROUPS = {"pettingzoo": group_pettingzoo, "conversions": group_conversions,
          "rllib": group_rllib, "vecenv": group_vecenv,
          "config_fuzz": lambda: group_config_fuzz(150), "action_fuzz": group_action_fuzz,
          "seed_fuzz": group_seed_fuzz, "cli": group_cli, "long": group_long,
          "memory": group_memory}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--groups", nargs="+", choices=list(GROUPS), default=list(GROUPS))
    parser.add_argument("--json", metavar="PATH", help="write every check as JSON")
    args = parser.parse_args(argv)
    for name in args.groups:
        GROUPS[name]()
        done = [r for r in RESULTS if r["group"] == name]
        print(f"{name:<12} {sum(r['passed'] for r in done):>4} / {len(done):<4} passed",
              flush=True)
    failed = [r for r in RESULTS if not r["passed"]]
    print(f"{'total':<12} {len(RESULTS) - len(failed):>4} / {len(RESULTS):<4} passed")
    for r in failed:
        print(f"FAIL [{r['group']}] {r['check']}: {r['error']}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(RESULTS, indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
