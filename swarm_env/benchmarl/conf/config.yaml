# BenchMARL's primary config (benchmarl/conf/config.yaml) with this folder on hydra's search
# path first, so that task=swarm/<name> resolves here and everything else in BenchMARL.
# The defaults are the repair ladder's tuned recipe (swarm_env.training.benchmarl.recipe):
# experiment=swarm_repair, this folder's algorithm/{mappo,ippo,masac}.yaml (they shadow
# BenchMARL's own) and the MLP model=layers/swarm_mlp. BenchMARL's defaults:
# experiment=base_experiment model=layers/mlp model@critic_model=layers/mlp.
defaults:
  - experiment: swarm_repair
  - algorithm: ???
  - task: ???
  - model: layers/swarm_mlp
  - model@critic_model: layers/swarm_mlp
  - _self_

hydra:
  searchpath:
    - pkg://benchmarl/conf

seed: 0
