"""The benchmark script runs end to end in --quick mode (no timing assertions)."""

import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_env.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_env", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
    for bad in (["--sizes", "0"], ["--sizes", "a,b"], ["--repeats", "0"]):
        with pytest.raises(SystemExit):
            bench.main(bad)


def test_a_requested_peer_that_does_not_import_is_an_error(bench, monkeypatch):
    """The MPE2 row silently disappeared when mpe2 1.2 renamed its env: never again."""
    import importlib

    real = importlib.import_module

    def broken(name, *args):
        if name.startswith("mpe2"):
            raise ImportError("No module named 'mpe2'")
        return real(name, *args)

    monkeypatch.setattr(bench.importlib, "import_module", broken)
    with pytest.raises(ImportError, match="--no-peers"):
        bench.main(["--quick", "--sizes", "1"])


def test_the_committed_record_is_written_only_when_asked(bench, monkeypatch, tmp_path):
    monkeypatch.setattr(bench, "RESULTS", tmp_path / "RESULTS.md")
    monkeypatch.setattr(bench, "RUNS", tmp_path / "runs")
    bench.main(["--sizes", "1", "--repeats", "1", "--seconds", "0.01", "--no-peers"])
    assert not (tmp_path / "RESULTS.md").exists() and len(list((tmp_path / "runs").iterdir())) == 1
    bench.main(["--sizes", "1", "--repeats", "1", "--seconds", "0.01", "--no-peers",
                "--update-record"])
    assert (tmp_path / "RESULTS.md").exists()


def _load(name):
    path = BENCH.with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_torch_bench_quick_run_and_missing_peers(tmp_path):
    """bench/bench_torch.py end to end on the CPU (no timing assertions); a requested peer
    that does not import is an error, not a silent gap."""
    torch = pytest.importorskip("torch")
    module = _load("bench_torch")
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
    with pytest.raises(SystemExit, match="peer 'no_such_peer' was requested"):
        module.check_peers(["no_such_peer"])
    with pytest.raises(SystemExit):
        module.main(["--quick", "--peers", "mpe2"])
