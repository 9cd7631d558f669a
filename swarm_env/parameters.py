"""Validated parameter dataclasses of the env: quadrotor, attitude loop, strikes, rewards.

Defaults are the paper's Tables 1 and 2. :data:`RANGES` is the one table of the accepted
range (and unit) of every physical field, of these classes and of
:class:`swarm_env.config.EnvConfig`; the rules are those of :mod:`swarm_env.validation`.
Import these names from :mod:`swarm_env.config`, which gathers them with ``EnvConfig``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from swarm_env.comm_config import COMM_RANGES, JamEvent, jam_event
from swarm_env.validation import (
    FieldTypeError,
    PlainFields,
    Range,
    check_choice,
    check_int,
    check_real,
    check_sequence,
    check_vector,
    fail,
    is_integer,
    is_number,
)

INITIAL_CONDITIONS = ("formed", "paper", "scatter")
ACTION_MODES = ("acceleration", "thrust_torque")
TARGETING: dict[str, str] = {
    "random": "uniformly among the alive UAVs",
    "interior": "among alive UAVs whose slot is off the grid border",
    "region": "among alive UAVs whose slot is in `region` (slot numbers or names; only with "
              "this targeting)",
    "cluster": "one random alive UAV and its nearest alive UAVs",
    "leading": "among alive UAVs on the leading edge (farthest along the heading)",
}
"""How a random strike picks its victims: mode -> description (``StrikeConfig.targeting``;
the rules are ``swarm_env.sim.strikes.TARGET_RULES``, the docs' table comes from here)."""
TARGETING_MODES = tuple(TARGETING)
OBSERVATIONS: dict[str, str] = {
    "global": "the sim's geometry: own state, linked neighbours, holes, the global matching "
              "and counts (docs/env.md, 'Observation')",
    "local": "only what reached the UAV: own state, heard neighbours' messages, relayed "
             "hole knowledge and a matching on its own beliefs (docs/env.md, 'Local "
             "observation')",
}
"""``EnvConfig.observation``: mode -> description (the layouts and builders are
``swarm_env.sim.observation_modes.OBSERVATION_MODES``; an import-time check keeps them
in step)."""
BACKENDS = ("auto", "numba", "numpy", "torch")
TORCH_DTYPES = ("float64", "float32")  # EnvConfig.dtype, torch backend only
DISTURBANCE_PHASES = ("random", "zero")

MAX_UAVS = 4096
"""Most UAVs (rows * cols) of one swarm: the compiled backend keeps N x N link tables
(about 230 MB at reset for 4096 UAVs)."""
MAX_UAVS_NUMPY = 256
"""Most UAVs on the numpy backend, whose cut-vertex search holds N^3 booleans (about 180 MB
at 256 UAVs, 5 GB at 1024), and on the torch backend, whose dense one costs N^3 operations
per graph-growth step (up to N of them) for every swarm whose links changed."""
MAX_STRIKE_RATE = 100.0
"""Highest random strike rate (strikes/s). At 100/s the mean gap (10 ms) is one default
physics step and a 36-UAV swarm is gone within half a second, so a higher rate changes
nothing an episode can show, while its cost (drawing and firing every event, rate x
control_dt of them per control step) keeps growing."""
MAX_FORMATION_SPEED = 50.0
"""Largest formation speed |formation_velocity| (m/s), six times the paper's v_max."""
RK4_STABILITY = 2.5
"""Largest ``sim_dt`` x rate of the model: classic RK4 is stable on a decay rate ``lambda``
while ``lambda dt <= 2.78``; 2.5 keeps a margin. The paper's k = 50 1/s at the largest
sim_dt (0.05 s) sits exactly on it."""

RANGES: dict[str, Range] = {
    # the grid and the flight (EnvConfig)
    "EnvConfig.spacing": Range(0.5, 1000.0, "m"),
    "EnvConfig.altitude": Range(1.0, 10_000.0, "m"),
    "EnvConfig.sim_dt": Range(1e-4, 0.05, "s"),  # the attitude loop is unstable beyond 0.05 s
    "EnvConfig.control_dt": Range(0.0, 1.0, "s", low_open=True),
    "EnvConfig.scatter_xy": Range(0.0, 10_000.0, "m"),
    "EnvConfig.scatter_z": Range(-10_000.0, 20_000.0, "m"),
    "EnvConfig.accel_limit_xy": Range(0.0, 100.0, "m/s^2", low_open=True),
    "EnvConfig.accel_limit_z": Range(0.0, 100.0, "m/s^2", low_open=True),  # and < gravity
    "EnvConfig.torque_limit": Range(0.0, 1000.0, "rad/s^2", low_open=True),
    "EnvConfig.max_speed": Range(0.0, 1000.0, "m/s", low_open=True),
    "EnvConfig.fill_altitude_tolerance": Range(1e-3, 10_000.0, "m"),
    "EnvConfig.safe_distance": Range(1e-3, 1000.0, "m"),
    "EnvConfig.restored_coverage": Range(0.0, 1.0, low_open=True),
    "EnvConfig.obs_clip": Range(0.0, 1e6, low_open=True),  # float32 observations stay finite
    # relative to the spacing (EnvConfig)
    "EnvConfig.footprint/spacing": Range(0.01, 100.0),
    "EnvConfig.fill_radius": Range(1e-3, None, "m"),  # and < spacing / 2
    "EnvConfig.comm_radius": Range(None, 1e6, "m"),  # and >= spacing
    "EnvConfig.ground_level": Range(-10_000.0, 10_000.0, "m"),  # and below altitude
    "EnvConfig.envelope_radius": Range(1.0, 1e7, "m"),  # and >= 2 x spacing
    # the quadrotor (QuadrotorParams)
    "QuadrotorParams.mass": Range(0.01, 1000.0, "kg"),
    "QuadrotorParams.gravity": Range(0.1, 100.0, "m/s^2"),
    "QuadrotorParams.arm_length": Range(0.01, 10.0, "m"),
    "QuadrotorParams.inertia": Range(1e-5, 1e4, "kg m^2"),
    "QuadrotorParams.drag": Range(0.0, 100.0, "kg/s (1-3), kg m/s (4-6)"),
    "QuadrotorParams.disturbance_amplitude": Range(0.0, 100.0, "m/s^2, rad/s^2"),
    "QuadrotorParams.disturbance_frequency": Range(0.0, 1000.0, "rad/s"),
    # the attitude loop (AttitudeGains)
    "AttitudeGains.h": Range(0.0, 1e4, "1/s", low_open=True),
    "AttitudeGains.k": Range(0.0, 1e4, "1/s", low_open=True),
    "AttitudeGains.robust": Range(0.0, 1000.0, "rad/s^2"),
    "AttitudeGains.sat_width": Range(1e-6, 100.0),
    # rewards and strikes
    "RewardWeights.*": Range(-1e6, 1e6),
    "StrikeConfig.rate": Range(0.0, MAX_STRIKE_RATE, "strikes/s"),
    "StrikeConfig.start_time": Range(0.0, None, "s"),
    "StrikeConfig.schedule.time": Range(0.0, None, "s"),
    **COMM_RANGES,  # jamming zones and the communication model (swarm_env.comm_config)
}
"""Accepted range of every physical field, ``"Owner.field"`` -> :class:`Range` (with unit).

Integers: ``EnvConfig.rows``, ``cols`` >= 1 (see ``MAX_UAVS``), ``EnvConfig.max_cycles`` in
``[1, MAX_CYCLES]``, ``StrikeConfig.uavs_per_strike`` >= 1, ``max_strikes`` None or >= 0.
"""
MAX_CYCLES = 10**7  # control steps of one episode


def ranged_real(owner: str, name: str, value: Any, key: str | None = None,
          optional: bool = False) -> float | None:
    """``check_real`` with the range of ``RANGES[key or 'Owner.name']``."""
    return check_real(owner, name, value, optional=optional,
                      **RANGES[key or f"{owner}.{name}"].bounds)


@dataclass(frozen=True)
class QuadrotorParams(PlainFields):
    """Quadrotor model of eq. 2 with the values of Table 1 (SI units; ranges: RANGES)."""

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

    @property
    def angular_drag(self) -> tuple[float, float, float]:
        """Rotational drag rates d Gamma_4..6 / I (1/s) of eq. 2."""
        return tuple(self.arm_length * gamma / inertia
                     for gamma, inertia in zip(self.drag[3:], self.inertia))

    def validate(self) -> QuadrotorParams:
        """Check every field against RANGES; return self so calls can be chained."""
        owner = "QuadrotorParams"
        for name in ("mass", "gravity", "arm_length", "disturbance_amplitude",
                     "disturbance_frequency"):
            ranged_real(owner, name, getattr(self, name))
        check_vector(owner, "inertia", self.inertia, 3, labels="roll, pitch, yaw",
                     **RANGES["QuadrotorParams.inertia"].bounds)
        check_vector(owner, "drag", self.drag, 6, labels="Gamma_1..Gamma_6",
                     **RANGES["QuadrotorParams.drag"].bounds)
        return self


@dataclass(frozen=True)
class AttitudeGains(PlainFields):
    """Sliding-mode attitude law of eq. 20-21 with Table 2 values and the eq. 32 boundary layer."""

    h: float = 30.0  # 1/s, sliding-surface slope
    k: float = 50.0  # 1/s, reaching gain
    robust: float = 0.2  # rad/s^2, D^u + eta_(4..6)
    sat_width: float = 0.3  # boundary-layer thickness Delta of eq. 32

    def validate(self) -> AttitudeGains:
        """Check every field against RANGES; return self."""
        for name in ("h", "k", "robust", "sat_width"):
            ranged_real("AttitudeGains", name, getattr(self, name))
        return self


def uav_number(value: Any) -> Any:
    """1-based number of ``'uav_<k>'``; numbers and anything else as given."""
    if isinstance(value, str) and value.startswith("uav_") and value[4:].isdigit():
        return int(value[4:])
    return value


def _normal_targets(value: Any) -> Any:
    """A target list with names as numbers; one name or number becomes a 1-tuple."""
    if isinstance(value, str) or is_integer(value):
        return (uav_number(value),)
    if isinstance(value, tuple):
        return tuple(uav_number(v) for v in value)
    return value


def _normal_schedule(value: Any) -> Any:
    """Schedule events as ``(t, (numbers...))``, sorted by time when every time is a number."""
    if not isinstance(value, tuple):
        return value
    events = tuple((e[0], _normal_targets(e[1])) if isinstance(e, tuple) and len(e) == 2
                   else e for e in value)
    if all(isinstance(e, tuple) and len(e) == 2 and is_number(e[0]) for e in events):
        events = tuple(sorted(events, key=lambda e: e[0]))
    return events


@dataclass(frozen=True)
class StrikeConfig(PlainFields):
    """Enemy strikes: an explicit schedule, a random Poisson process, or both.

    ``schedule`` is a sequence of ``(t_seconds, [agent names or 1-based UAV numbers])``; each
    event fires at the first control step whose time is >= ``t_seconds``. The random process
    fires at ``rate`` strikes per second (at most ``MAX_STRIKE_RATE``) after ``start_time``
    (at most ``max_strikes``), each destroying ``uavs_per_strike`` alive UAVs chosen by
    ``targeting``, one of :data:`TARGETING` (``random``, ``interior``, ``region`` with
    ``region`` slot names or 1-based numbers, ``cluster``, ``leading``).

    ``jamming`` is a sequence of :class:`JamEvent` (or dicts of its fields, or tuples
    ``(time, duration, (x, y), radius[, (vx, vy)])``): zones that cut every link with an
    end inside them while they are active.

    Names (``"uav_26"``) are stored as numbers and the schedule sorted by time.
    """

    schedule: tuple[tuple[float, tuple[int, ...]], ...] = ()
    rate: float = 0.0
    uavs_per_strike: int = 1
    targeting: str = "random"
    region: tuple[int, ...] = ()
    start_time: float = 0.0
    max_strikes: int | None = None
    jamming: tuple[JamEvent, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "schedule", _normal_schedule(self.schedule))
        if isinstance(self.jamming, tuple):
            object.__setattr__(self, "jamming", tuple(jam_event(e) for e in self.jamming))
        if isinstance(self.region, tuple):
            object.__setattr__(self, "region", _normal_targets(self.region))

    def validate(self, num_uavs: int | None = None) -> StrikeConfig:
        """Check every field (UAV numbers against ``num_uavs`` when given); return self."""
        owner = "StrikeConfig"
        ranged_real(owner, "rate", self.rate)
        ranged_real(owner, "start_time", self.start_time)
        check_int(owner, "uavs_per_strike", self.uavs_per_strike, low=1)
        check_int(owner, "max_strikes", self.max_strikes, low=0, optional=True)
        check_choice(owner, "targeting", self.targeting, TARGETING_MODES)
        events = check_sequence(owner, "schedule", self.schedule,
                                "a list of (t_seconds, [UAV names or numbers]) events")
        for i, event in enumerate(events):
            if not (isinstance(event, tuple) and len(event) == 2):
                fail(owner, f"schedule[{i}]", "a pair (t_seconds, [UAV names or numbers])",
                     event, FieldTypeError)
            ranged_real(owner, f"schedule[{i}].time", event[0], "StrikeConfig.schedule.time")
            check_uav_numbers(owner, f"schedule[{i}].uavs", event[1], num_uavs, min_length=1)
        jams = check_sequence(owner, "jamming", self.jamming, "a list of jamming zones "
                              "(JamEvent, a dict of its fields or (time, duration, (x, y), "
                              "radius[, (vx, vy)]))")
        for i, event in enumerate(jams):
            if not isinstance(event, JamEvent):
                fail(owner, f"jamming[{i}]", "a JamEvent, a dict with time, duration, "
                     "centre, radius[, velocity] or a tuple (time, duration, (x, y), "
                     "radius[, (vx, vy)])", event, FieldTypeError)
            event.validate(f"{owner}.jamming[{i}]")
        region = check_uav_numbers(owner, "region", self.region, num_uavs)
        if self.targeting == "region" and not region:
            fail(owner, "region", "a list of slot numbers when targeting='region'", self.region)
        if self.targeting != "region" and region:
            fail(owner, "region", f"empty unless targeting='region' (targeting is "
                 f"{self.targeting!r})", self.region)
        return self


def check_uav_numbers(owner: str, name: str, value: Any, num_uavs: int | None,
                min_length: int = 0) -> tuple[int, ...]:
    """A list of 1-based UAV numbers (names already converted), each in 1..num_uavs."""
    span = f"uav_1..uav_{num_uavs}" if num_uavs else "'uav_<k>' or k >= 1"
    rule = f"a list of UAV names or numbers ({span})"
    if min_length:
        rule = "a non-empty " + rule[2:]
    items = check_sequence(owner, name, value, rule, min_length=min_length)
    for n in items:
        if isinstance(n, str):
            fail(owner, name, rule, n)
        if not is_integer(n):
            fail(owner, name, rule, n, FieldTypeError)
        if n < 1 or (num_uavs is not None and n > num_uavs):
            fail(owner, name, rule, f"uav_{n}")
    return items


@dataclass(frozen=True)
class RewardWeights(PlainFields):
    """Weights of the named per-agent reward terms (see the README's reward table)."""

    coverage: float = 1.0  # + coverage fraction of the target shape (shared)
    holes: float = 1.0  # - holes / target slots (shared)
    formation: float = 0.1  # - own distance to own slot / spacing (UAVs in target slots)
    collision: float = 1.0  # - number of UAVs closer than safe_distance
    connectivity: float = 0.5  # - 1 when the communication graph is split (shared)
    effort: float = 0.01  # - |normalised action|^2
    repair: float = 1.0  # + a surplus UAV's progress towards its hole (reward.repair_potential)
    unfilled: float = 0.0  # - 1 per step while a UAV fills no target slot of its own
    rematch: float = 0.0  # + the repair potential left when a UAV's matched hole changes

    def validate(self) -> RewardWeights:
        """Check every weight is a finite number in RANGES['RewardWeights.*']; return self."""
        for f in dataclasses.fields(self):
            ranged_real("RewardWeights", f.name, getattr(self, f.name), "RewardWeights.*")
        return self



