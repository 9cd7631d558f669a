"""The benchmarks behind ``bench/``: one harness, one module per benchmark.

:mod:`.harness` holds the rules every benchmark keeps: timings are medians of interleaved
repeats (the entries of one table row take turns inside each repeat, so that load on a
shared machine hits them alike), ratios are taken against a peer measured in the same
run, a peer a benchmark asked for that does not import is an error (never a silent gap in
the table), and every results file starts with the command, the date, the machine, its
load and the versions. The modules beside it measure: :mod:`.env` (the PettingZoo env,
the batched engine and its physics floor next to MPE2 and VMAS), :mod:`.ppo` (PPO on
``SwarmVecEnv`` against the SuperSuit route), :mod:`.torch_backend` (the torch backend
next to numba and VMAS), :mod:`.marl` (BenchMARL MAPPO on the native env, TorchRL's
PettingZoo wrapper and VMAS), :mod:`.rllib` (RLlib sampling and training) and
:mod:`.collocation` (eq. 34 collocation solve time against swarm size). The scripts in
``bench/`` are their command lines. The layer sits above training (the MARL benchmark
trains with BenchMARL); nothing in the package imports it.
"""
