"""What swarm-env changes on a built BenchMARL ``Experiment`` (none of it changes the data).

BenchMARL wraps every env in a TorchRL ``TransformedEnv``, which TorchRL creates with its
specs unlocked (its transforms may still change them). TorchRL caches an env's step
bookkeeping (the ``_StepMDP`` that moves ``("next", ...)`` to the root each step) only
while its specs are locked, so an unlocked one rebuilds it, key lists and all, at every
step: about 15 % of a repair-suite collection on this project's machine.
:func:`lock_env_specs` locks the specs once the experiment is built, when nothing changes
them any more; a collected batch is the same to the bit (``tests/test_marl_benchmark.py``).
"""

from __future__ import annotations


def lock_env_specs(experiment) -> None:
    """Lock the specs of ``experiment``'s collector env and test env (module docstring), so
    that TorchRL builds their step bookkeeping once instead of at every step."""
    for env in (experiment.collector.env, getattr(experiment, "test_env", None)):
        if env is not None and not env.is_spec_locked:
            env.set_spec_lock_(True)
