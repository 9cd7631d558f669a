# The 'several' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_several_config
  - _self_

scenario: several
seeds: null
env: {}
