"""Policies that drive the env through its public interface."""

from swarm_env.policies.ccc import CCCPolicy, CCCSettings, NoRepairPolicy, RandomPolicy

__all__ = ["CCCPolicy", "CCCSettings", "NoRepairPolicy", "RandomPolicy"]
