"""Env-agnostic controllers of the paper: consensus formation (eq. 13), NFTSM tracking
(eq. 17-18) and the repair planner (eq. 14-16), plus the CCC policy that drives the env."""

from swarm_env.control.consensus import ConsensusGains, consensus_acceleration
from swarm_env.control.nftsm import NFTSMGains, nftsm_acceleration, sig
from swarm_env.control.repair import (
    NoInterceptError,
    RepairPlan,
    assign_repairs,
    intercept_time,
    plan_repair,
)

__all__ = [
    "ConsensusGains",
    "NFTSMGains",
    "NoInterceptError",
    "RepairPlan",
    "assign_repairs",
    "consensus_acceleration",
    "intercept_time",
    "nftsm_acceleration",
    "plan_repair",
    "sig",
]
