"""What swarm-env changes on BenchMARL's ``Experiment`` (none of it changes the data).

BenchMARL wraps every env in a TorchRL ``TransformedEnv``, which TorchRL creates with its
specs unlocked (its transforms may still change them). TorchRL caches an env's step
bookkeeping (the ``_StepMDP`` that moves ``("next", ...)`` to the root each step) only
while its specs are locked, so an unlocked one rebuilds it, key lists and all, at every
step: locked, a repair-suite collection is 1.06-1.24x faster on this project's machine,
the less the faster the machine runs that day (``bench/bench_marl.py --recipes``).
:func:`lock_env_specs` locks the specs once the experiment is built, when nothing changes
them any more; a collected batch is the same to the bit (``tests/test_marl_benchmark.py``).

:func:`progress_bar` turns BenchMARL's iteration bar off for ``--no-progress``. Setting
``TQDM_DISABLE`` does not: tqdm reads its environment variables when it is first
imported, before a command line is parsed.
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import partial


def lock_env_specs(experiment) -> None:
    """Lock the specs of ``experiment``'s collector env and test env (module docstring), so
    that TorchRL builds their step bookkeeping once instead of at every step."""
    for env in (experiment.collector.env, getattr(experiment, "test_env", None)):
        if env is not None and not env.is_spec_locked:
            env.set_spec_lock_(True)


@contextmanager
def progress_bar(shown: bool):
    """BenchMARL's iteration bar on, or off (``shown`` False), inside the block; as it
    was after it (module docstring)."""
    if shown:
        yield
        return
    from benchmarl.experiment import experiment

    saved = experiment.tqdm
    experiment.tqdm = partial(saved, disable=True)
    try:
        yield
    finally:
        experiment.tqdm = saved
