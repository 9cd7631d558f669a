# The repair ladder's tuned recipe (swarm_env.training.benchmarl.recipe). Generated
# by tools/gen_docs.py: edit the Python definition, then run it.
defaults:
  - swarm_ippo_config
  - _self_

share_param_critic: true
clip_epsilon: 0.2
entropy_coef: 0.0
critic_coef: 1.0
loss_critic_type: "l2"
lmbda: 0.95
scale_mapping: "biased_softplus_1.0"
use_tanh_normal: true
minibatch_advantage: false
