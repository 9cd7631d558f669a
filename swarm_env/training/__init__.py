"""Layer 6, training: one sub-package per library (:mod:`~swarm_env.training.sb3`,
:mod:`~swarm_env.training.rllib`, :mod:`~swarm_env.training.benchmarl`); every run is
scored through :mod:`swarm_env.evaluation`.

Importing this package or its sub-packages imports no learning library; the modules that
need one say which extra.
"""
