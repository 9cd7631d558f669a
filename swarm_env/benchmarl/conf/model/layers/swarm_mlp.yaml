# The repair ladder's tuned recipe (swarm_env.training.benchmarl.recipe). Generated
# by tools/gen_docs.py: edit the Python definition, then run it.
name: "mlp"
num_cells: [128, 128]
layer_class: "torch.nn.Linear"
activation_class: "torch.nn.Tanh"
activation_kwargs: null
norm_class: null
norm_kwargs: null
num_feature_dims: 1
