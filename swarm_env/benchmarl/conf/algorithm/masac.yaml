# The repair ladder's tuned recipe (swarm_env.training.benchmarl.recipe). Generated
# by tools/gen_docs.py: edit the Python definition, then run it.
defaults:
  - masac_config
  - _self_

share_param_critic: false
num_qvalue_nets: 2
loss_function: "l2"
delay_qvalue: true
target_entropy: "auto"
discrete_target_entropy_weight: 0.2
alpha_init: 0.01
min_alpha: null
max_alpha: null
fixed_alpha: false
scale_mapping: "biased_softplus_1.0"
use_tanh_normal: true
coupled_discrete_values: true
