"""Stable-Baselines3 training: parameter-shared PPO (:mod:`.trainer`), its callbacks
(:mod:`.callbacks`) and the run's config (:mod:`.config`, importable without SB3 or torch).
"""
