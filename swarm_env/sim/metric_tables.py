"""The metrics the engine reports, as tables: key, unit, meaning.

``SwarmEngine.step_metrics(b)`` returns the keys of :data:`STEP_METRICS` (the faces put
them in ``infos[agent]["metrics"]``), ``SwarmEngine.episode_metrics(b)`` those of
:data:`EPISODE_METRICS` (``infos[agent]["episode"]`` on the last step); the docs' tables
are generated from here. The communication metrics count directed messages
(:mod:`swarm_env.sim.comm`) and connected components of the physical link graph.
"""

from __future__ import annotations

STEP_METRICS = (
    ("time", "s", "episode time"),
    ("coverage", "", "coverage fraction of the target shape"),
    ("holes", "", "target slots with no UAV within the fill tolerances"),
    ("connected", "", "communication graph of the alive UAVs connected"),
    ("num_alive", "", "alive UAVs"),
    ("min_distance", "m", "smallest distance between two alive UAVs (None with fewer than 2)"),
    ("formation_error_pct", "%", "mean horizontal slot distance of UAVs in target slots, "
                                 "% of spacing"),
    ("partitions", "", "connected components of the alive UAVs' communication graph"),
    ("messages_sent", "", "messages this step: directed grid pairs meant to talk"),
    ("messages_delivered", "", "... carried and not lost (arriving after the latency)"),
    ("messages_dropped", "", "... carried but lost (packet loss)"),
    ("messages_blocked", "", "... whose channel did not carry (comm_radius, jamming)"),
)
"""``step_metrics(b)``: (key, unit, meaning); ``infos[agent]["metrics"]`` in the faces."""
EPISODE_METRICS = (
    ("length", "", "control steps"),
    ("time", "s", "episode time"),
    ("hole_seconds", "slot s", "integral of the number of holes over the episode"),
    ("hole_seconds_after_strike", "slot s", "the same from the step after the first strike"),
    ("disconnected_seconds", "s", "time with a split communication graph"),
    ("min_distance", "m", "smallest distance between two alive UAVs over the episode"),
    ("collision_events", "", "onsets of pairs closer than safe_distance"),
    ("energy", "", "integral of |U|^2 over all UAVs"),
    ("coverage_mean", "", "mean per-step coverage"),
    ("coverage_final", "", "coverage at the last step"),
    ("formation_error_pct", "%", "formation error at the last step"),
    ("formation_error_pct_mean", "%", "mean per-step formation error"),
    ("holes_final", "", "holes at the last step"),
    ("uavs_lost", "", "UAVs dead at the end (struck + crashed + out_of_bounds)"),
    ("struck", "", "UAVs destroyed by strikes"),
    ("crashed", "", "UAVs that went below ground_level"),
    ("out_of_bounds", "", "UAVs that left the envelope_radius around their slot"),
    ("strikes", "", "per strike: time (s), uavs, slots, reconfiguration_time (s or None)"),
    ("reconfiguration_time_mean", "s", "mean over the restored strikes (None if none): "
                                       "strike to no hole and coverage >= restored_coverage, "
                                       "and staying so"),
    ("unrestored_strikes", "", "strikes whose holes were not (or no longer) restored"),
    ("connected_fraction", "", "share of the steps with a connected communication graph"),
    ("partitions_mean", "", "mean per-step connected components of the graph"),
    ("partitions_max", "", "most connected components at a step"),
    ("messages_sent", "", "messages over the episode (step metric messages_sent)"),
    ("messages_delivered", "", "... delivered"),
    ("messages_dropped", "", "... lost to packet loss"),
    ("messages_blocked", "", "... blocked by range or jamming"),
)
"""``episode_metrics(b)``: (key, unit, meaning); ``infos[agent]["episode"]`` at the end."""
MESSAGE_COUNTS = ("messages_sent", "messages_delivered", "messages_dropped",
                  "messages_blocked")

__all__ = ["EPISODE_METRICS", "MESSAGE_COUNTS", "STEP_METRICS"]
