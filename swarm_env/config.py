"""Validated, frozen configuration of the swarm environment.

Defaults are the paper's Tables 1 and 2 (quadrotor and controller parameters) and its
Section IV scenario (6 x 6 grid, 10 m spacing, 100 m altitude, formation velocity (4, 4) m/s).
Every dataclass has ``validate()``, which applies the rules of :mod:`swarm_env.validation`:
a bad value raises ``ValueError`` naming ``Owner.field``, the rule and the value (a value of
the wrong type raises ``FieldTypeError``, which is a ``TypeError`` and a ``ValueError``).
Numpy numbers are accepted wherever Python numbers are, and stored as Python numbers.

Every physical field has a sane range, :data:`RANGES`, chosen so that every accepted config
steps with finite states, observations and rewards (``tests/test_bad_input.py`` draws
configs at the ranges' extremes). Cross-field rules on top: ``rows * cols`` UAVs in
``[2, MAX_UAVS]`` (``MAX_UAVS_NUMPY`` on the numpy backend), ``control_dt`` a whole multiple
of ``sim_dt``, ``accel_limit_z < gravity``, ``fill_radius < spacing / 2``, ``footprint`` in
``[0.01, 100] x spacing``, ``comm_radius >= spacing`` and the RK4 rule: ``sim_dt`` times the
fastest rate of the model is at most ``RK4_STABILITY`` (see :meth:`EnvConfig.fastest_rate`).

:func:`make_config` builds an :class:`EnvConfig` from the flat keyword arguments accepted by
``swarm_env.parallel_env(...)`` and rejects unknown names with ``TypeError``.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib.util
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from swarm_env.validation import (
    FieldTypeError,
    PlainFields,
    Range,
    article,
    check_bool,
    check_choice,
    check_instance,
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
TARGETING_MODES = ("random", "interior", "region", "cluster", "leading")
BACKENDS = ("auto", "numba", "numpy")
DISTURBANCE_PHASES = ("random", "zero")

MAX_UAVS = 4096
"""Most UAVs (rows * cols) of one swarm: the compiled backend keeps N x N link tables
(about 230 MB at reset for 4096 UAVs)."""
MAX_UAVS_NUMPY = 256
"""Most UAVs on the numpy backend, whose cut-vertex search holds N^3 booleans (about 180 MB
at 256 UAVs, 5 GB at 1024)."""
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
}
"""Accepted range of every physical field, ``"Owner.field"`` -> :class:`Range` (with unit).

Integers: ``EnvConfig.rows``, ``cols`` >= 1 (see ``MAX_UAVS``), ``EnvConfig.max_cycles`` in
``[1, MAX_CYCLES]``, ``StrikeConfig.uavs_per_strike`` >= 1, ``max_strikes`` None or >= 0.
"""
MAX_CYCLES = 10**7  # control steps of one episode


def _real(owner: str, name: str, value: Any, key: str | None = None,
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
            _real(owner, name, getattr(self, name))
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
            _real("AttitudeGains", name, getattr(self, name))
        return self


def _uav_number(value: Any) -> Any:
    """1-based number of ``'uav_<k>'``; numbers and anything else as given."""
    if isinstance(value, str) and value.startswith("uav_") and value[4:].isdigit():
        return int(value[4:])
    return value


def _normal_targets(value: Any) -> Any:
    """A target list with names as numbers; one name or number becomes a 1-tuple."""
    if isinstance(value, str) or is_integer(value):
        return (_uav_number(value),)
    if isinstance(value, tuple):
        return tuple(_uav_number(v) for v in value)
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
    ``targeting``:

    - ``random``: uniformly among alive UAVs;
    - ``interior``: among alive UAVs whose slot is not on the grid border;
    - ``region``: among alive UAVs whose slot is in ``region`` (slot names or 1-based
      numbers; given only with this targeting);
    - ``cluster``: one random alive UAV plus its nearest alive UAVs (adjacent slots);
    - ``leading``: among alive UAVs on the leading edge (slots farthest along the heading).

    Names (``"uav_26"``) are stored as numbers and the schedule sorted by time.
    """

    schedule: tuple[tuple[float, tuple[int, ...]], ...] = ()
    rate: float = 0.0
    uavs_per_strike: int = 1
    targeting: str = "random"
    region: tuple[int, ...] = ()
    start_time: float = 0.0
    max_strikes: int | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "schedule", _normal_schedule(self.schedule))
        if isinstance(self.region, tuple):
            object.__setattr__(self, "region", _normal_targets(self.region))

    def validate(self, num_uavs: int | None = None) -> StrikeConfig:
        """Check every field (UAV numbers against ``num_uavs`` when given); return self."""
        owner = "StrikeConfig"
        _real(owner, "rate", self.rate)
        _real(owner, "start_time", self.start_time)
        check_int(owner, "uavs_per_strike", self.uavs_per_strike, low=1)
        check_int(owner, "max_strikes", self.max_strikes, low=0, optional=True)
        check_choice(owner, "targeting", self.targeting, TARGETING_MODES)
        events = check_sequence(owner, "schedule", self.schedule,
                                "a list of (t_seconds, [UAV names or numbers]) events")
        for i, event in enumerate(events):
            if not (isinstance(event, tuple) and len(event) == 2):
                fail(owner, f"schedule[{i}]", "a pair (t_seconds, [UAV names or numbers])",
                     event, FieldTypeError)
            _real(owner, f"schedule[{i}].time", event[0], "StrikeConfig.schedule.time")
            _check_uavs(owner, f"schedule[{i}].uavs", event[1], num_uavs, min_length=1)
        region = _check_uavs(owner, "region", self.region, num_uavs)
        if self.targeting == "region" and not region:
            fail(owner, "region", "a list of slot numbers when targeting='region'", self.region)
        if self.targeting != "region" and region:
            fail(owner, "region", f"empty unless targeting='region' (targeting is "
                 f"{self.targeting!r})", self.region)
        return self


def _check_uavs(owner: str, name: str, value: Any, num_uavs: int | None,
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

    def validate(self) -> RewardWeights:
        """Check every weight is a finite number in RANGES['RewardWeights.*']; return self."""
        for f in dataclasses.fields(self):
            _real("RewardWeights", f.name, getattr(self, f.name), "RewardWeights.*")
        return self


@dataclass(frozen=True)
class EnvConfig(PlainFields):
    """Everything that defines an episode of the swarm environment.

    Lengths in metres, times in seconds, angles in radians; accepted ranges in
    :data:`RANGES` and the module docstring. The grid has ``cols`` slots along x and
    ``rows`` along y; UAV ``k`` (1-based) owns slot ``k`` at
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

    def fastest_rate(self) -> tuple[float, str]:
        """Fastest decay rate (1/s) the RK4 step integrates, and the field it comes from.

        Translational drag Gamma_1..3 / m always; in 'acceleration' mode the attitude loop
        (eigenvalues -h and -k of eq. 21, which cancels the rotational drag); in
        'thrust_torque' mode the rotational drag d Gamma_4..6 / I.
        """
        rates = {f"QuadrotorParams.drag[{i}] / mass": r
                 for i, r in enumerate(self.quad.linear_drag)}
        if self.action_mode == "acceleration":
            rates.update({"AttitudeGains.h": self.attitude.h, "AttitudeGains.k": self.attitude.k})
        else:
            rates.update({f"arm_length * QuadrotorParams.drag[{i + 3}] / inertia[{i}]": r
                          for i, r in enumerate(self.quad.angular_drag)})
        name = max(rates, key=rates.get)
        return rates[name], name

    def max_uavs(self) -> int:
        """Most UAVs this config's backend accepts (MAX_UAVS or MAX_UAVS_NUMPY)."""
        numpy_backend = self.backend == "numpy" or (
            self.backend == "auto" and importlib.util.find_spec("numba") is None)
        return MAX_UAVS_NUMPY if numpy_backend else MAX_UAVS

    def validate(self) -> EnvConfig:
        """Check every field and the nested configs; return self (rules: module docstring)."""
        owner = "EnvConfig"
        check_instance(owner, "strikes", self.strikes, StrikeConfig)
        check_instance(owner, "reward", self.reward, RewardWeights)
        check_instance(owner, "quad", self.quad, QuadrotorParams)
        check_instance(owner, "attitude", self.attitude, AttitudeGains)
        self.quad.validate()
        self.attitude.validate()
        self.reward.validate()
        check_choice(owner, "backend", self.backend, BACKENDS)
        check_int(owner, "rows", self.rows, low=1)
        check_int(owner, "cols", self.cols, low=1)
        check_int(owner, "max_cycles", self.max_cycles, low=1, high=MAX_CYCLES)
        most = self.max_uavs()
        if not 2 <= self.num_uavs <= most:
            fail(owner, "rows*cols", f"between 2 and {most} UAVs on the "
                 f"{'numpy' if most == MAX_UAVS_NUMPY else 'numba'} backend", self.num_uavs)
        for name in ("spacing", "altitude", "sim_dt", "control_dt", "scatter_xy",
                     "accel_limit_xy", "accel_limit_z", "torque_limit",
                     "fill_altitude_tolerance", "safe_distance", "restored_coverage",
                     "obs_clip"):
            _real(owner, name, getattr(self, name))
        _real(owner, "max_speed", self.max_speed, optional=True)
        check_bool(owner, "footprint_scales_with_altitude", self.footprint_scales_with_altitude)
        for name, choices in (("initial", INITIAL_CONDITIONS), ("action_mode", ACTION_MODES),
                              ("disturbance_phase", DISTURBANCE_PHASES)):
            check_choice(owner, name, getattr(self, name), choices)
        self._validate_relations(owner)
        self.strikes.validate(self.num_uavs)
        return self

    def _validate_relations(self, owner: str) -> None:
        """The rules between fields (module docstring); the fields themselves are checked."""
        vx, vy = check_vector(owner, "formation_velocity", self.formation_velocity, 2,
                              labels="vx, vy")
        if math.hypot(vx, vy) > MAX_FORMATION_SPEED:
            fail(owner, "formation_velocity", f"a speed |v| <= {MAX_FORMATION_SPEED:g} m/s",
                 self.formation_velocity)
        low, high = check_vector(owner, "scatter_z", self.scatter_z, 2, labels="low, high",
                                 **RANGES["EnvConfig.scatter_z"].bounds)
        if low > high:
            fail(owner, "scatter_z", "(low, high) with low <= high", self.scatter_z)
        ratio = self.control_dt / self.sim_dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            fail(owner, "control_dt", "a whole multiple of sim_dt", self.control_dt)
        if self.accel_limit_z >= self.quad.gravity:
            fail(owner, "accel_limit_z", f"below gravity ({self.quad.gravity:g} m/s^2: thrust "
                 "must stay positive)", self.accel_limit_z)
        _real(owner, "fill_radius", self.fill_radius)
        if self.fill_radius >= 0.5 * self.spacing:
            fail(owner, "fill_radius", f"below half the spacing ({0.5 * self.spacing:g} m)",
                 self.fill_radius)
        if self.footprint is not None:
            scale = RANGES["EnvConfig.footprint/spacing"]
            low, high = scale.low * self.spacing, scale.high * self.spacing
            rule = f"in [{scale.low:g}, {scale.high:g}] x spacing = [{low:g}, {high:g}] m"
            if check_real(owner, "footprint", self.footprint) < low or self.footprint > high:
                fail(owner, "footprint", rule, self.footprint)
        if self.comm_radius is not None:
            high = RANGES["EnvConfig.comm_radius"].high
            if check_real(owner, "comm_radius", self.comm_radius, high=high) < self.spacing:
                fail(owner, "comm_radius", f"in [spacing, {high:g}] m: below the spacing "
                     f"({self.spacing:g} m) grid neighbours never link", self.comm_radius)
        if self.initial == "paper" and (self.rows, self.cols) != (6, 6):
            fail(owner, "initial", "'paper' (eq. 31) only with the 6 x 6 grid", self.initial)
        rate, source = self.fastest_rate()
        if self.sim_dt * rate > RK4_STABILITY * (1 + 1e-9):
            fail(owner, "sim_dt", f"<= {RK4_STABILITY / rate:.3g} s, {RK4_STABILITY:g} / the "
                 f"fastest rate of the model ({source} = {rate:g} 1/s), for a stable RK4 "
                 "step", self.sim_dt)


def agent_number(name: str | int, num_uavs: int) -> int:
    """1-based UAV number of an agent name (``"uav_26"``) or number; ValueError if unknown."""
    number = _uav_number(name)
    if not is_integer(number):
        raise ValueError(f"unknown agent {name!r}: expected 'uav_<k>' or an integer k")
    if not 1 <= number <= num_uavs:
        raise ValueError(f"unknown agent {name!r}: UAV numbers run from 1 to {num_uavs}")
    return int(number)


def _strike_config(value: Any) -> StrikeConfig:
    """A StrikeConfig from None, a StrikeConfig, a mapping of its fields, or a schedule."""
    if value is None:
        return StrikeConfig()
    if isinstance(value, StrikeConfig):
        return value
    if isinstance(value, Mapping):
        return _construct(StrikeConfig, value, "strikes")
    if isinstance(value, (list, tuple)):
        return StrikeConfig(schedule=value)
    fail("EnvConfig", "strikes", "None, a StrikeConfig, a dict of StrikeConfig fields, or a "
         "schedule [(t_seconds, ['uav_26', ...]), ...]", value, FieldTypeError)


def _nested(cls: type, value: Any, argument: str, target: str) -> Any:
    """``value`` if it is a ``cls``, else a ``cls`` built from a mapping of its fields."""
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        return _construct(cls, value, argument)
    fail("EnvConfig", f"{target} (the {argument} argument)",
         f"{article(cls.__name__)} or a dict of its fields", value, FieldTypeError)


def _construct(cls: type, kwargs: Mapping[str, Any], what: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(str(k) for k in set(kwargs) - names)
    if unknown:
        raise TypeError(_unknown_message(unknown, names, what))
    return cls(**kwargs)


def _unknown_message(unknown: Sequence[str], valid: set[str], what: str) -> str:
    hints = []
    for name in unknown:
        close = difflib.get_close_matches(name, sorted(valid), n=1)
        hints.append(f"{name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    return f"unknown {what} argument(s): {', '.join(hints)}; valid: {', '.join(sorted(valid))}"


_NESTED = {
    "reward_weights": ("reward", RewardWeights),
    "quadrotor": ("quad", QuadrotorParams),
    "attitude_gains": ("attitude", AttitudeGains),
}


def make_config(**kwargs: Any) -> EnvConfig:
    """Build and validate an EnvConfig from ``parallel_env`` keyword arguments.

    Accepts every EnvConfig field plus ``strikes`` (None, a StrikeConfig, a dict of its
    fields or a schedule list), ``reward_weights``, ``quadrotor`` and ``attitude_gains``
    (dataclass or dict). Raises TypeError for unknown names and ValueError (FieldTypeError
    for a wrong type) for bad values.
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
            values[target] = _nested(cls, value, name, target)
        elif name == "strikes":
            values[name] = _strike_config(value)
        else:
            values[name] = value
    return EnvConfig(**values).validate()
