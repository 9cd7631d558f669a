# The 'repeated' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_repeated_config
  - _self_

scenario: repeated
seeds: null
env: {}
