# The repair ladder's tuned recipe (swarm_env.training.benchmarl.recipe). Generated
# by tools/gen_docs.py: edit the Python definition, then run it.
name: "deepsets"
aggr: "sum"
local_nn_num_cells: [64]
local_nn_activation_class: "torch.nn.Tanh"
out_features_local_nn: 64
global_nn_num_cells: [128, 128]
global_nn_activation_class: "torch.nn.Tanh"
