# The 'cluster' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = EVAL_SEEDS).
defaults:
  - swarm_cluster_config
  - _self_

scenario: cluster
seeds: null
env: {}
