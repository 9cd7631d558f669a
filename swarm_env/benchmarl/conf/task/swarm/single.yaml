# The 'single' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_single_config
  - _self_

scenario: single
seeds: null
env: {}
