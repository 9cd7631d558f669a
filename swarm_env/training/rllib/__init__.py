"""Ray RLlib training: shared-policy PPO and its evaluation (:mod:`.trainer`, the ``rllib``
extra); :mod:`swarm_env.rllib` gathers its public names."""
