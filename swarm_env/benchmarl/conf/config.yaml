# BenchMARL's primary config (benchmarl/conf/config.yaml) with this folder on hydra's search
# path first, so that task=swarm/<name> resolves here and everything else in BenchMARL.
defaults:
  - experiment: base_experiment
  - algorithm: ???
  - task: ???
  - model: layers/mlp
  - model@critic_model: layers/mlp
  - _self_

hydra:
  searchpath:
    - pkg://benchmarl/conf

seed: 0
