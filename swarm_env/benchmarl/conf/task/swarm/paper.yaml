# The 'paper' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_paper_config
  - _self_

scenario: paper
seeds: null
env: {}
