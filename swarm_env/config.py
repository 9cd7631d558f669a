"""Validated, frozen configuration of the swarm environment.

Defaults are the paper's Tables 1 and 2 (quadrotor and controller parameters) and its
Section IV scenario (6 x 6 grid, 10 m spacing, 100 m altitude, formation velocity (4, 4) m/s).
Every dataclass has ``validate()``, which raises ``ValueError`` naming the field and the rule.
:func:`make_config` builds an :class:`EnvConfig` from the flat keyword arguments accepted by
``swarm_env.parallel_env(...)`` and rejects unknown names with ``TypeError``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

INITIAL_CONDITIONS = ("formed", "paper", "scatter")
ACTION_MODES = ("acceleration", "thrust_torque")
TARGETING_MODES = ("random", "interior", "region", "cluster", "leading")
BACKENDS = ("auto", "numba", "numpy")
DISTURBANCE_PHASES = ("random", "zero")


def _fail(owner: str, name: str, rule: str, value: Any) -> None:
    raise ValueError(f"{owner}.{name} {rule} (got {value!r})")


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            _fail(owner, name, "must be a finite number > 0", value)


def _non_negative(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            _fail(owner, name, "must be a finite number >= 0", value)


@dataclass(frozen=True)
class QuadrotorParams:
    """Quadrotor model of eq. 2 with the values of Table 1 (SI units)."""

    mass: float = 2.0  # kg
    gravity: float = 9.8  # m/s^2
    arm_length: float = 0.2  # m, the paper's d^u
    inertia: tuple[float, float, float] = (1.25, 1.25, 2.5)  # kg m^2, roll, pitch, yaw
    drag: tuple[float, ...] = (0.01, 0.01, 0.01, 0.012, 0.012, 0.012)  # Gamma_1..6
    disturbance_amplitude: float = 0.1  # m/s^2 and rad/s^2, the paper's 0.1 sin(t)
    disturbance_frequency: float = 1.0  # rad/s

    @property
    def linear_drag(self) -> tuple[float, float, float]:
        """Translational drag per unit mass, Gamma_1..3 / m (1/s), of eq. 2."""
        return tuple(gamma / self.mass for gamma in self.drag[:3])

    def validate(self) -> QuadrotorParams:
        """Check every field; return self so calls can be chained."""
        owner = "QuadrotorParams"
        _positive(owner, mass=self.mass, gravity=self.gravity, arm_length=self.arm_length)
        _non_negative(
            owner,
            disturbance_amplitude=self.disturbance_amplitude,
            disturbance_frequency=self.disturbance_frequency,
        )
        if len(self.inertia) != 3:
            _fail(owner, "inertia", "must have 3 entries (roll, pitch, yaw)", self.inertia)
        for value in self.inertia:
            _positive(owner, inertia=value)
        if len(self.drag) != 6:
            _fail(owner, "drag", "must have 6 entries (Gamma_1..Gamma_6)", self.drag)
        for value in self.drag:
            _non_negative(owner, drag=value)
        return self


@dataclass(frozen=True)
class AttitudeGains:
    """Sliding-mode attitude law of eq. 20-21 with Table 2 values and the eq. 32 boundary layer."""

    h: float = 30.0  # 1/s, sliding-surface slope
    k: float = 50.0  # 1/s, reaching gain
    robust: float = 0.2  # rad/s^2, D^u + eta_(4..6)
    sat_width: float = 0.3  # boundary-layer thickness Delta of eq. 32

    def validate(self) -> AttitudeGains:
        """Check every field; return self."""
        _positive("AttitudeGains", h=self.h, k=self.k, sat_width=self.sat_width)
        _non_negative("AttitudeGains", robust=self.robust)
        return self


@dataclass(frozen=True)
class StrikeConfig:
    """Enemy strikes: an explicit schedule, a random Poisson process, or both.

    ``schedule`` is a sequence of ``(t_seconds, [agent names or 1-based UAV numbers])``; each
    event fires at the first control step whose time is >= ``t_seconds``. The random process
    fires at ``rate`` strikes per second after ``start_time`` (at most ``max_strikes``), each
    destroying ``uavs_per_strike`` alive UAVs chosen by ``targeting``:

    - ``random``: uniformly among alive UAVs;
    - ``interior``: among alive UAVs whose slot is not on the grid border;
    - ``region``: among alive UAVs whose slot is in ``region`` (1-based slot numbers);
    - ``cluster``: one random alive UAV plus its nearest alive UAVs (adjacent slots);
    - ``leading``: among alive UAVs on the leading edge (slots farthest along the heading).
    """

    schedule: tuple[tuple[float, tuple[int, ...]], ...] = ()
    rate: float = 0.0
    uavs_per_strike: int = 1
    targeting: str = "random"
    region: tuple[int, ...] = ()
    start_time: float = 0.0
    max_strikes: int | None = None

    def validate(self, num_uavs: int | None = None) -> StrikeConfig:
        """Check every field (UAV numbers against ``num_uavs`` when given); return self."""
        owner = "StrikeConfig"
        _non_negative(owner, rate=self.rate, start_time=self.start_time)
        if not isinstance(self.uavs_per_strike, int) or self.uavs_per_strike < 1:
            _fail(owner, "uavs_per_strike", "must be an integer >= 1", self.uavs_per_strike)
        if self.targeting not in TARGETING_MODES:
            _fail(owner, "targeting", f"must be one of {TARGETING_MODES}", self.targeting)
        if self.targeting == "region" and not self.region:
            _fail(owner, "region", "must list slot numbers when targeting='region'", self.region)
        if self.max_strikes is not None and (
            not isinstance(self.max_strikes, int) or self.max_strikes < 0
        ):
            _fail(owner, "max_strikes", "must be None or an integer >= 0", self.max_strikes)
        numbers = [n for _, targets in self.schedule for n in targets] + list(self.region)
        for t, targets in self.schedule:
            _non_negative(owner, schedule_time=t)
            if not targets:
                _fail(owner, "schedule", "events must name at least one UAV", self.schedule)
        if num_uavs is not None:
            for n in numbers:
                if not 1 <= n <= num_uavs:
                    _fail(owner, "schedule/region", f"UAV numbers must be in 1..{num_uavs}", n)
        return self


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named per-agent reward terms (see the README's reward table)."""

    coverage: float = 1.0  # + coverage fraction of the target shape (shared)
    holes: float = 1.0  # - holes / target slots (shared)
    formation: float = 0.1  # - own distance to own slot / spacing (UAVs in target slots)
    collision: float = 1.0  # - number of UAVs closer than safe_distance
    connectivity: float = 0.5  # - 1 when the communication graph is split (shared)
    effort: float = 0.01  # - |normalised action|^2
    repair: float = 1.0  # + a surplus UAV's progress towards its hole (reward.repair_potential)

    def validate(self) -> RewardWeights:
        """Check every weight is finite; return self."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                _fail("RewardWeights", f.name, "must be a finite number", value)
        return self


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an episode of the swarm environment.

    Lengths in metres, times in seconds, angles in radians. The grid has ``cols`` slots
    along x and ``rows`` along y; UAV ``k`` (1-based) owns slot ``k`` at
    ``x = spacing * ((k - 1) % cols)``, ``y = spacing * ((k - 1) // cols)``.
    """

    rows: int = 6
    cols: int = 6
    spacing: float = 10.0
    altitude: float = 100.0
    formation_velocity: tuple[float, float] = (4.0, 4.0)
    sim_dt: float = 0.01
    control_dt: float = 0.1
    max_cycles: int = 600
    initial: str = "formed"
    scatter_xy: float = 5.0
    scatter_z: tuple[float, float] = (0.0, 50.0)
    action_mode: str = "acceleration"
    accel_limit_xy: float = 8.0
    accel_limit_z: float = 8.0
    torque_limit: float = 50.0
    max_speed: float | None = 8.0
    footprint: float | None = None
    footprint_scales_with_altitude: bool = True
    fill_radius: float = 0.5
    fill_altitude_tolerance: float = 2.0
    safe_distance: float = 1.0
    restored_coverage: float = 0.99
    comm_radius: float | None = None
    disturbance_phase: str = "random"
    obs_clip: float = 10.0
    backend: str = "auto"
    strikes: StrikeConfig = field(default_factory=StrikeConfig)
    reward: RewardWeights = field(default_factory=RewardWeights)
    quad: QuadrotorParams = field(default_factory=QuadrotorParams)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)

    @property
    def num_uavs(self) -> int:
        """Number of UAVs (= grid slots)."""
        return self.rows * self.cols

    @property
    def accel_limits(self) -> tuple[float, float, float]:
        """Limits (x, y, z) of the 'acceleration' action's desired acceleration (m/s^2)."""
        return (self.accel_limit_xy, self.accel_limit_xy, self.accel_limit_z)

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.control_dt / self.sim_dt))

    @property
    def footprint_side(self) -> float:
        """Side of a UAV's square sensor footprint at the nominal altitude (m)."""
        return self.spacing if self.footprint is None else float(self.footprint)

    def validate(self) -> EnvConfig:
        """Check every field and the nested configs; return self."""
        owner = "EnvConfig"
        for name in ("rows", "cols", "max_cycles"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                _fail(owner, name, "must be an integer >= 1", value)
        if self.rows * self.cols < 2:
            _fail(owner, "rows*cols", "must be at least 2 UAVs", self.rows * self.cols)
        _positive(
            owner,
            spacing=self.spacing,
            altitude=self.altitude,
            sim_dt=self.sim_dt,
            control_dt=self.control_dt,
            accel_limit_xy=self.accel_limit_xy,
            accel_limit_z=self.accel_limit_z,
            torque_limit=self.torque_limit,
            fill_radius=self.fill_radius,
            fill_altitude_tolerance=self.fill_altitude_tolerance,
            safe_distance=self.safe_distance,
            obs_clip=self.obs_clip,
        )
        _non_negative(owner, scatter_xy=self.scatter_xy)
        if not 0.0 < self.restored_coverage <= 1.0:
            _fail(owner, "restored_coverage", "must be in (0, 1]", self.restored_coverage)
        if self.fill_radius >= 0.5 * self.spacing:
            _fail(owner, "fill_radius", "must be below half the spacing", self.fill_radius)
        if len(self.formation_velocity) != 2 or not all(
            isinstance(v, (int, float)) and math.isfinite(v) for v in self.formation_velocity
        ):
            _fail(owner, "formation_velocity", "must be two finite numbers (vx, vy)",
                  self.formation_velocity)
        ratio = self.control_dt / self.sim_dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            _fail(owner, "control_dt", "must be a whole multiple of sim_dt", self.control_dt)
        if self.sim_dt > 0.05:
            _fail(owner, "sim_dt", "must be <= 0.05 s (the attitude loop is unstable beyond)",
                  self.sim_dt)
        if self.accel_limit_z >= self.quad.gravity:
            _fail(owner, "accel_limit_z", "must be below gravity (thrust must stay positive)",
                  self.accel_limit_z)
        if self.initial not in INITIAL_CONDITIONS:
            _fail(owner, "initial", f"must be one of {INITIAL_CONDITIONS}", self.initial)
        if self.initial == "paper" and (self.rows, self.cols) != (6, 6):
            _fail(owner, "initial", "'paper' (eq. 31) needs the 6 x 6 grid", self.initial)
        if self.action_mode not in ACTION_MODES:
            _fail(owner, "action_mode", f"must be one of {ACTION_MODES}", self.action_mode)
        if self.backend not in BACKENDS:
            _fail(owner, "backend", f"must be one of {BACKENDS}", self.backend)
        if self.disturbance_phase not in DISTURBANCE_PHASES:
            _fail(owner, "disturbance_phase", f"must be one of {DISTURBANCE_PHASES}",
                  self.disturbance_phase)
        if len(self.scatter_z) != 2 or not self.scatter_z[0] <= self.scatter_z[1]:
            _fail(owner, "scatter_z", "must be (low, high) with low <= high", self.scatter_z)
        if self.footprint is not None:
            _positive(owner, footprint=self.footprint)
        if self.max_speed is not None:
            _positive(owner, max_speed=self.max_speed)
        if self.comm_radius is not None:
            _positive(owner, comm_radius=self.comm_radius)
            if self.comm_radius < self.spacing:
                _fail(owner, "comm_radius", "must be >= spacing or grid neighbours never link",
                      self.comm_radius)
        self.strikes.validate(self.num_uavs)
        self.reward.validate()
        self.quad.validate()
        self.attitude.validate()
        return self


def agent_number(name: str | int, num_uavs: int) -> int:
    """1-based UAV number of an agent name (``"uav_26"``) or number; ValueError if unknown."""
    if isinstance(name, (int,)) and not isinstance(name, bool):
        number = int(name)
    elif isinstance(name, str) and name.startswith("uav_") and name[4:].isdigit():
        number = int(name[4:])
    else:
        raise ValueError(f"unknown agent {name!r}: expected 'uav_<k>' or an integer k")
    if not 1 <= number <= num_uavs:
        raise ValueError(f"unknown agent {name!r}: UAV numbers run from 1 to {num_uavs}")
    return number


def _strike_config(value: Any, num_uavs: int) -> StrikeConfig:
    """Build a StrikeConfig from None, a StrikeConfig, a mapping, or a schedule list."""
    if value is None:
        return StrikeConfig()
    if isinstance(value, StrikeConfig):
        return value
    if isinstance(value, Mapping):
        kwargs = dict(value)
        if "schedule" in kwargs:
            kwargs["schedule"] = _schedule(kwargs["schedule"], num_uavs)
        if "region" in kwargs:
            kwargs["region"] = tuple(agent_number(n, num_uavs) for n in kwargs["region"])
        return _construct(StrikeConfig, kwargs, "strikes")
    if isinstance(value, Sequence) and not isinstance(value, str):
        return StrikeConfig(schedule=_schedule(value, num_uavs))
    raise TypeError(
        "strikes must be None, a StrikeConfig, a dict of StrikeConfig fields, or a schedule "
        f"[(t_seconds, ['uav_26', ...]), ...]; got {type(value).__name__}"
    )


def _schedule(value: Any, num_uavs: int) -> tuple[tuple[float, tuple[int, ...]], ...]:
    events = []
    for event in value:
        try:
            t, targets = event
        except (TypeError, ValueError):
            raise ValueError(
                f"strike schedule entries must be (t_seconds, [uav names]); got {event!r}"
            ) from None
        if isinstance(targets, (str, int)):
            targets = [targets]
        events.append((float(t), tuple(agent_number(n, num_uavs) for n in targets)))
    return tuple(sorted(events, key=lambda e: e[0]))


def _construct(cls: type, kwargs: Mapping[str, Any], what: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise TypeError(_unknown_message(unknown, names, what))
    return cls(**kwargs)


def _unknown_message(unknown: Sequence[str], valid: set[str], what: str) -> str:
    hints = []
    for name in unknown:
        close = difflib.get_close_matches(name, sorted(valid), n=1)
        hints.append(f"{name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    return f"unknown {what} argument(s): {', '.join(hints)}; valid: {', '.join(sorted(valid))}"


def _as_tuple(value: Any) -> Any:
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        return tuple(value.tolist() if hasattr(value, "tolist") else value)
    return value


_NESTED = {
    "reward_weights": ("reward", RewardWeights),
    "quadrotor": ("quad", QuadrotorParams),
    "attitude_gains": ("attitude", AttitudeGains),
}


def make_config(**kwargs: Any) -> EnvConfig:
    """Build and validate an EnvConfig from ``parallel_env`` keyword arguments.

    Accepts every EnvConfig field plus ``strikes`` (see :func:`_strike_config`),
    ``reward_weights``, ``quadrotor`` and ``attitude_gains`` (dataclass or dict).
    Raises TypeError for unknown names and ValueError for bad values.
    """
    fields = {f.name for f in dataclasses.fields(EnvConfig)} - {"reward", "quad", "attitude"}
    valid = fields | set(_NESTED)
    unknown = sorted(set(kwargs) - valid)
    if unknown:
        raise TypeError(_unknown_message(unknown, valid, "swarm_env"))
    values: dict[str, Any] = {}
    for name, value in kwargs.items():
        if name in _NESTED:
            target, cls = _NESTED[name]
            values[target] = value if isinstance(value, cls) else _construct(
                cls, dict(value), name)
        elif name != "strikes":
            values[name] = _as_tuple(value)
    rows, cols = values.get("rows", 6), values.get("cols", 6)
    num_uavs = rows * cols if isinstance(rows, int) and isinstance(cols, int) else 1
    values["strikes"] = _strike_config(kwargs.get("strikes"), max(num_uavs, 1))
    return EnvConfig(**values).validate()
