"""The bench harness keeps its rules, and the bench scripts run end to end in their quick
modes (no timing assertions)."""

import importlib
from pathlib import Path

import pytest
from conftest import load_script

from swarm_env.benchmarking import harness
from swarm_env.cli import run_cli


@pytest.fixture(scope="module")
def bench():
    return load_script("bench/bench_env.py")


def test_interleaved_takes_medians_of_repeats_taken_in_turn(monkeypatch):
    """Each repeat times every entry once, in turn; the result is the median per call."""
    now = [0.0]
    monkeypatch.setattr(harness.time, "perf_counter", lambda: now[0])
    order, costs = [], {"a": iter([1.0, 1.0, 9.0, 1.0]), "b": iter([2.0, 2.0, 2.0, 50.0])}

    def entry(name):
        def call():
            order.append(name)
            now[0] += next(costs[name])
        return call

    t = harness.interleaved({"a": entry("a"), "b": entry("b")}, repeats=3, seconds=0.5)
    # one warm-up call each (it picks one call per repeat: 0.5 s / 1 s rounds to 1), then
    # the repeats take turns: a b a b a b
    assert order == ["a", "b", "a", "b", "a", "b", "a", "b"]
    assert t == {"a": 1.0, "b": 2.0}  # medians: the outliers 9 and 50 do not count


def test_a_peer_that_does_not_import_is_an_error_naming_it():
    with pytest.raises(ImportError, match="'no_such_peer' was asked for.*--no-peers"):
        harness.require_peer("no_such_peer")


def test_results_go_to_the_record_only_when_asked(tmp_path):
    record, runs = tmp_path / "RESULTS.md", tmp_path / "runs"
    assert harness.results_path("x", record, runs, None, True, False) == record
    assert harness.results_path("x", record, runs, tmp_path / "o.md", False, True) == \
        tmp_path / "o.md"
    assert harness.results_path("x", record, runs, None, False, True) is None
    new = harness.results_path("x", record, runs, None, False, False)
    assert new.parent == runs and new.name.startswith("x-") and new.suffix == ".md"


def test_quick_run_with_ppo_writes_a_results_table(bench, tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("supersuit")
    out = tmp_path / "RESULTS.md"
    result = bench.main(["--quick", "--ppo", "--output", str(out)])
    text = out.read_text()
    assert "## Batched engine" in text and "## PPO wall-clock" in text
    assert [row["B"] for row in result["batched"]] == [1, 4]
    for row in result["batched"]:
        assert row["engine"] > 0 and row["physics"] > 0 and row["overhead"] > 0
    assert result["ppo"]["SwarmVecEnv"]["ppo_timesteps_per_s"] > 0
    assert result["ppo"]["SuperSuit"]["ppo_timesteps_per_s"] > 0
    assert "Versions: python" in text and "load average" in text


def test_quick_run_without_peers_and_bad_arguments(bench):
    result = bench.main(["--quick", "--no-peers", "--sizes", "2"])
    assert [row["B"] for row in result["batched"]] == [2] and "vmas" not in result["batched"][0]
    assert "mpe2" not in result["single"]
    for bad in (["--sizes", "0"], ["--sizes", "a,b"], ["--repeats", "0"],
                ["--seconds", "nan"], ["--seconds", "inf"]):
        with pytest.raises(SystemExit):
            bench.main(bad)


def test_a_requested_peer_that_does_not_import_is_an_error(bench, monkeypatch, capsys):
    """The MPE2 row silently disappeared when mpe2 1.2 renamed its env: never again."""
    real = importlib.import_module

    def broken(name, *args):
        if name.startswith("mpe2"):
            raise ImportError("No module named 'mpe2'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", broken)
    with pytest.raises(ImportError, match="--no-peers"):
        bench.main(["--quick", "--sizes", "1"])
    assert run_cli(bench.main, ["--quick", "--sizes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error: the benchmark peer 'mpe2'" in err[0]


def test_the_committed_record_is_written_only_when_asked(bench, monkeypatch, tmp_path):
    monkeypatch.setattr(bench, "RESULTS", tmp_path / "RESULTS.md")
    monkeypatch.setattr(bench, "RUNS", tmp_path / "runs")
    bench.main(["--sizes", "1", "--repeats", "1", "--seconds", "0.01", "--no-peers"])
    assert not (tmp_path / "RESULTS.md").exists() and len(list((tmp_path / "runs").iterdir())) == 1
    bench.main(["--sizes", "1", "--repeats", "1", "--seconds", "0.01", "--no-peers",
                "--update-record"])
    assert (tmp_path / "RESULTS.md").exists()


def test_torch_bench_quick_run_and_bad_devices_and_peers(tmp_path, capsys):
    """bench/bench_torch.py end to end on the CPU (no timing assertions); a device the
    torch backend cannot use and a peer that is not one are one-line errors before any
    work (no results file of failed rows)."""
    torch = pytest.importorskip("torch")
    module = load_script("bench/bench_torch.py")
    threads = torch.get_num_threads()
    out = tmp_path / "torch.md"
    try:
        result = module.main(["--quick", "--threads", "1", "--output", str(out)])
    finally:
        torch.set_num_threads(threads)
    row = result["rows"][0]
    assert row["B"] == 2 and row["torch eager"] > 0 and row["numba"] > 0
    assert result["breakdown"]["eager"]["physics"]["launches"] > 1000
    text = out.read_text()
    assert "## Where the time goes" in text and "Device: `cpu`" in text
    capsys.readouterr()
    bad = tmp_path / "bad.md"
    for argv in (["--quick", "--peers", "mpe2"], ["--quick", "--device", "tpu"],
                 ["--quick", "--device", "cpu:0"], ["--quick", "--seconds", "nan"]):
        with pytest.raises(SystemExit) as exc:
            module.main([*argv, "--output", str(bad)])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and ": error: " in err[0], err
    if not torch.cuda.is_available():  # the default device is cuda, --quick's the CPU
        with pytest.raises(SystemExit, match="2"):
            module.main(["--output", str(bad)])
        assert "--device cuda" in capsys.readouterr().err
    assert not bad.exists()


def test_marl_recipes_quick_run_puts_the_tuned_recipe_beside_the_first_round(tmp_path,
                                                                            capsys):
    """bench/bench_marl.py --recipes end to end in quick mode (no timing assertions): the
    first round's MAPPO batches all 36 UAVs of a swarm, the tuned recipe's MAPPO and IPPO
    only the 8 repair roles, IPPO beside itself updating on the active roles' steps only
    and with its env's specs unlocked, and with 2 torch threads; --envs/--steps do not
    apply to it (one-line error)."""
    pytest.importorskip("benchmarl")
    module = load_script("bench/bench_marl.py")
    out = tmp_path / "recipes.md"
    result = module.main(["--recipes", "--quick", "--output", str(out)])
    assert {e: r["agents"] for e, r in result.items()} == {
        "first-round": 36, "tuned-mappo": 8, "tuned-ippo": 8, "tuned-ippo-active": 8,
        "tuned-ippo-unlocked": 8, "tuned-ippo-2-threads": 8}
    assert all(r["collection"] > 0 and r["update"] > 0 for r in result.values())
    from swarm_env.benchmarking.marl_recipes import make_experiment, recipe_settings

    settings = recipe_settings(quick=True)
    active = {e: s.algorithm_fields["ippo"].get("active_only", False)
              for e, s in settings.items() if "ippo" in e}
    assert active == {"tuned-ippo": False, "tuned-ippo-active": True,
                      "tuned-ippo-unlocked": False, "tuned-ippo-2-threads": False}
    assert {e for e, s in settings.items() if s.torch_threads != 1} == {"tuned-ippo-2-threads"}
    assert settings["tuned-ippo-2-threads"].torch_threads == 2
    built = {e: make_experiment(e, settings[e], tmp_path / e)
             for e in ("tuned-ippo", "tuned-ippo-unlocked")}
    locked = {e: experiment.collector.env.is_spec_locked for e, experiment in built.items()}
    for experiment in built.values():
        experiment.close()
    assert locked == {"tuned-ippo": True, "tuned-ippo-unlocked": False}
    text = out.read_text()
    assert "`swarm/repair_suite`, 8 roles" in text and "goal >= 3x" in text
    assert "IPPO on the active roles' steps only: update" in text
    assert "the env's specs locked (`lock_env_specs`): collection" in text
    assert "2 torch threads (`--torch-threads 2`, one run on the 2 cores): update" in text
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        module.main(["--recipes", "--quick", "--envs", "4", "--output", str(tmp_path / "b.md")])
    assert exc.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "--recipes" in line and not (tmp_path / "b.md").exists()


def test_collocation_scaling_rows(capsys):
    module = load_script("bench/collocation_scaling.py")
    rows = module.main(["--sizes", "3", "--solvers", "SLSQP", "--time-limit", "5"])
    assert [(r["form"], r["pairs"]) for r in rows] == [
        ("movers", "near"), ("movers", "all"), ("all UAVs", "near"), ("all UAVs", "all")]
    assert all(r["uavs"] == 8 for r in rows)
    # the movers' problem solves in a fraction of a second; the all-UAVs one takes seconds
    # and may hit the limit on a loaded machine (then the plan is not feasible)
    assert all(r["feasible"] for r in rows if r["form"] == "movers")
    assert all(r["feasible"] or r["wall_time"] >= 5 for r in rows)
    assert capsys.readouterr().out.count("\n") == 2 + len(rows)


def test_quick_comm_run_times_every_mode_and_names_the_goal(tmp_path):
    comm = load_script("bench/bench_comm.py")
    out = tmp_path / "RESULTS_COMM.md"
    rows = comm.main(["--quick", "--sizes", "2", "--output", str(out)])
    assert [r["B"] for r in rows] == [2]
    assert all(rows[0][m] > 0 for m in ("global", "local", "degraded"))
    assert rows[0]["local/global"] > 0 and "local / global >= 0.5x" in out.read_text()
    with pytest.raises(SystemExit):
        comm.main(["--sizes", "0"])


def test_bench_scripts_keep_no_logic_of_their_own():
    """The measuring lives in swarm_env.benchmarking; a bench script is its command line."""
    for path in sorted(Path(__file__).resolve().parents[1].glob("bench/*.py")):
        text = path.read_text()
        assert "time.perf_counter() - t0" not in text and "statistics" not in text, path
