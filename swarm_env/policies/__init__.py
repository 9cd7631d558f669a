"""Policies that drive the env through its public interface."""

from swarm_env.policies.ccc import CCCPolicy, CCCSettings, NoRepairPolicy, RandomPolicy
from swarm_env.policies.distributed_ccc import DistributedCCCPolicy, DistributedCCCSettings
from swarm_env.policies.local_scripted import LocalScriptedPolicy
from swarm_env.policies.reconfiguration import (
    CollocationPolicy,
    PSOPolicy,
    ReconfigurationPolicy,
    ReconfigurationSettings,
    RRTPolicy,
    WholeFormationPolicy,
)
from swarm_env.policies.sb3 import SB3Policy
from swarm_env.policies.tracking import FormationTracker

__all__ = [
    "CCCPolicy",
    "CCCSettings",
    "CollocationPolicy",
    "DistributedCCCPolicy",
    "DistributedCCCSettings",
    "FormationTracker",
    "LocalScriptedPolicy",
    "NoRepairPolicy",
    "PSOPolicy",
    "RRTPolicy",
    "RandomPolicy",
    "ReconfigurationPolicy",
    "ReconfigurationSettings",
    "SB3Policy",
    "WholeFormationPolicy",
]
