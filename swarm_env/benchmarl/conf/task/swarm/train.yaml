# The training distribution: SB3's default TrainConfig (swarm_env.training.sb3.config),
# its final curriculum phase. tests/test_torchrl.py keeps the two equal.
defaults:
  - swarm_train_config
  - _self_

scenario: null
seeds: null
env:
  max_cycles: 300
  strikes:
    rate: 0.5
    uavs_per_strike: 4
    max_strikes: 1
    start_time: 2.0
    targeting: interior
  reward_weights:
    coverage: 0.0
