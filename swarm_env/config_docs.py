"""The texts of the generated config table (docs/env.md): one line per ``EnvConfig`` field
and the rules between fields that ``EnvConfig.validate()`` enforces. Imports only
:mod:`swarm_env.parameters`; :mod:`swarm_env.config` re-exports both tables."""

from __future__ import annotations

from swarm_env.parameters import MAX_FORMATION_SPEED, MAX_UAVS, MAX_UAVS_NUMPY, RK4_STABILITY

FIELD_RULES: dict[str, str] = {
    "rows": f"rows x cols in [2, {MAX_UAVS}] UAVs ([2, {MAX_UAVS_NUMPY}] on numpy and torch)",
    "cols": "see rows",
    "formation_velocity": f"speed \\|(vx, vy)\\| <= {MAX_FORMATION_SPEED:g} m/s",
    "scatter_z": "low <= high; >= ground_level with initial='scatter'",
    "control_dt": "a whole multiple of sim_dt",
    "sim_dt": f"sim_dt x the model's fastest rate <= {RK4_STABILITY:g} (RK4 stability)",
    "accel_limit_z": "< quadrotor gravity",
    "fill_radius": "< spacing / 2",
    "footprint": "in [0.01, 100] x spacing",
    "comm_radius": ">= spacing",
    "altitude": "> ground_level",
    "ground_level": "< altitude; <= scatter_z with initial='scatter'",
    "envelope_radius": ">= 2 x spacing",
    "initial": "'paper' only on the 6 x 6 grid",
}
"""The rules between fields that ``EnvConfig.validate()`` enforces, per field it names in
the error (the docs' config table shows them next to the field's range)."""

FIELD_DOCS: dict[str, str] = {
    "rows": "grid rows (along y); N = rows x cols UAVs",
    "cols": "grid columns (along x)",
    "spacing": "distance between neighbour slots (m)",
    "altitude": "nominal altitude z0 of the formation (m)",
    "formation_velocity": "commanded formation velocity v0 (vx, vy) (m/s)",
    "sim_dt": "physics step: RK4 with the attitude loop (s)",
    "control_dt": "control period, a whole multiple of sim_dt (s)",
    "max_cycles": "episode length in control steps (then truncation)",
    "initial": "'formed' (on the slots at v0), 'paper' (eq. 31) or 'scatter' (seeded)",
    "scatter_xy": "'scatter': horizontal spread around each slot (m)",
    "scatter_z": "'scatter': altitude range (low, high) (m)",
    "action_mode": "'acceleration' (desired acceleration, 0 = hover) or 'thrust_torque'",
    "accel_limit_xy": "horizontal acceleration of a unit action (m/s^2)",
    "accel_limit_z": "vertical acceleration of a unit action, below gravity (m/s^2)",
    "torque_limit": "'thrust_torque': angular acceleration of a unit action (rad/s^2)",
    "max_speed": "speed governor on the horizontal speed, the paper's v_max (m/s; None: off)",
    "footprint": "side of a UAV's square sensor footprint at altitude (m; None: spacing)",
    "footprint_scales_with_altitude": "footprint grows linearly with altitude",
    "fill_radius": "a slot is filled by a UAV within this horizontal distance (m)",
    "fill_altitude_tolerance": "... and within this vertical distance (m)",
    "safe_distance": "pairs closer than this collide (m)",
    "restored_coverage": "coverage that counts as restored (with no hole)",
    "comm_radius": "communication range of the grid links (m; None: unlimited)",
    "ground_level": "a UAV below it has crashed (m; None: no ground)",
    "envelope_radius": "a UAV farther than this from its slot is out of bounds (m; None: off)",
    "disturbance_phase": "'random' phases per UAV and channel, or 'zero' (the paper's)",
    "obs_clip": "observations are clipped to +-obs_clip",
    "observation": "'global' (the sim's geometry) or 'local' (what reached the UAV; docs/env.md)",
    "backend": "per-step work: 'auto' (numba when installed), 'numba', 'numpy' or 'torch'",
    "device": "'torch' only: 'cpu' (None), 'cuda', 'cuda:<index>' (docs/backends.md)",
    "dtype": "'torch' only: 'float64' (None) or 'float32'",
    "strikes": "a schedule [(t, ['uav_26', ...]), ...] or a dict of StrikeConfig fields",
    "comm": "the communication model (CommConfig or a dict of its fields; see below)",
    "reward": "reward weights (RewardWeights; keyword reward_weights)",
    "quad": "quadrotor model, Table 1 (QuadrotorParams; keyword quadrotor)",
    "attitude": "attitude-loop gains, Table 2 (AttitudeGains; keyword attitude_gains)",
}
"""One line per :class:`EnvConfig` field for the docs' argument table (tested complete)."""


__all__ = ["FIELD_DOCS", "FIELD_RULES"]
