"""Layer 5, evaluation: the one episode runner, statistics, episode metrics, the Fig. 13
comparison, the paper reproduction, reports across training seeds, plots and videos.

Nothing here trains; :mod:`swarm_env.training` (layer 6) trains and evaluates through it.
"""
