# The 'overload' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_overload_config
  - _self_

scenario: overload
seeds: null
env: {}
