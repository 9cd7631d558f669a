# The 'leading' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_leading_config
  - _self_

scenario: leading
seeds: null
env: {}
