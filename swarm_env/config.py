"""Validated, frozen configuration of the swarm environment.

Defaults are the paper's Tables 1 and 2 (quadrotor and controller parameters) and its
Section IV scenario (6 x 6 grid, 10 m spacing, 100 m altitude, formation velocity (4, 4) m/s).
Every dataclass has ``validate()``, which applies the rules of :mod:`swarm_env.validation`:
a bad value raises ``ValueError`` naming ``Owner.field``, the rule and the value (a value of
the wrong type raises ``FieldTypeError``, which is a ``TypeError`` and a ``ValueError``).
Numpy numbers are accepted wherever Python numbers are, and stored as Python numbers.

Every physical field has a sane range, :data:`RANGES`, chosen so that every accepted config
steps with finite states, observations and rewards (``tests/test_bad_input.py`` draws
configs at the ranges' extremes). The rules between fields on top are :data:`FIELD_RULES`
(one text per field, in the docs' config table; a test holds them to ``validate()``):
``rows * cols`` UAVs in ``[2, MAX_UAVS]``, ``envelope_radius >= 2 x spacing``, the RK4 rule
on ``sim_dt`` (:meth:`EnvConfig.fastest_rate`) and the others. ``device`` and ``dtype``
only with ``backend="torch"``, which has the perfect links only
(``comm_config.perfect_link_violations``). Knowledge tables (``comm.knowledge``,
``observation="local"``) for at most ``MAX_KNOWLEDGE_UAVS``.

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

from swarm_env.comm_config import (  # noqa: F401 - gathered here for users
    COMM_FIELD_DOCS,
    JAM_FIELD_DOCS,
    MAX_HOLD,
    MAX_KNOWLEDGE_UAVS,
    MAX_LATENCY,
    CommConfig,
    JamEvent,
    perfect_link_violations,
)
from swarm_env.config_docs import FIELD_DOCS, FIELD_RULES  # noqa: F401 - gathered here
from swarm_env.parameters import (  # noqa: F401 - gathered here for users
    ACTION_MODES,
    BACKENDS,
    DISTURBANCE_PHASES,
    INITIAL_CONDITIONS,
    MAX_CYCLES,
    MAX_FORMATION_SPEED,
    MAX_STRIKE_RATE,
    MAX_UAVS,
    MAX_UAVS_NUMPY,
    OBSERVATIONS,
    RANGES,
    RK4_STABILITY,
    TARGETING,
    TARGETING_MODES,
    TORCH_DTYPES,
    AttitudeGains,
    QuadrotorParams,
    RewardWeights,
    StrikeConfig,
    check_uav_numbers,
    ranged_real,
    uav_number,
)
from swarm_env.validation import (
    FieldTypeError,
    PlainFields,
    article,
    check_bool,
    check_choice,
    check_instance,
    check_int,
    check_real,
    check_vector,
    fail,
    is_integer,
)


@dataclass(frozen=True)
class EnvConfig(PlainFields):
    """Everything that defines an episode of the swarm environment.

    Lengths in metres, times in seconds, angles in radians; accepted ranges in
    :data:`RANGES` and the module docstring. The grid has ``cols`` slots along x and
    ``rows`` along y; UAV ``k`` (1-based) owns slot ``k`` at
    ``x = spacing * ((k - 1) % cols)``, ``y = spacing * ((k - 1) // cols)``.

    The flight envelope: a UAV below ``ground_level`` (z < ground_level, m) has crashed,
    and one farther than ``envelope_radius`` (m, 3-D) from its slot in the formation has
    left the envelope; either way it dies like a struck UAV (the cause is in the infos and
    the episode metrics). None switches that check off. Eq. 31 starts some UAVs on the
    ground (z = 0), which is not below it.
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
    ground_level: float | None = 0.0
    envelope_radius: float | None = 300.0
    disturbance_phase: str = "random"
    obs_clip: float = 10.0
    observation: str = "global"
    backend: str = "auto"
    device: str | None = None
    dtype: str | None = None
    strikes: StrikeConfig = field(default_factory=StrikeConfig)
    comm: CommConfig = field(default_factory=CommConfig)
    reward: RewardWeights = field(default_factory=RewardWeights)
    quad: QuadrotorParams = field(default_factory=QuadrotorParams)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)

    @property
    def num_uavs(self) -> int:
        """Number of UAVs (= grid slots)."""
        return self.rows * self.cols

    @property
    def act_dim(self) -> int:
        """Components of one UAV's env action: 3 accelerations, or thrust and 3 torques."""
        return 3 if self.action_mode == "acceleration" else 4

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

    @property
    def tracks_knowledge(self) -> bool:
        """Whether the knowledge tables are kept (``comm.knowledge``, or observing local)."""
        return self.comm.knowledge or self.observation == "local"

    @property
    def torch_device(self) -> str:
        """The torch backend's device: ``device``, or ``"cpu"`` when it is None."""
        return "cpu" if self.device is None else self.device

    @property
    def torch_dtype(self) -> str:
        """The torch backend's float type: ``dtype``, or ``"float64"`` when it is None."""
        return "float64" if self.dtype is None else self.dtype

    def max_uavs(self) -> int:
        """Most UAVs this config's backend accepts (MAX_UAVS or MAX_UAVS_NUMPY)."""
        dense = self.backend in ("numpy", "torch") or (
            self.backend == "auto" and importlib.util.find_spec("numba") is None)
        return MAX_UAVS_NUMPY if dense else MAX_UAVS

    def validate(self) -> EnvConfig:
        """Check every field and the nested configs; return self (rules: module docstring)."""
        owner = "EnvConfig"
        check_instance(owner, "strikes", self.strikes, StrikeConfig)
        check_instance(owner, "reward", self.reward, RewardWeights)
        check_instance(owner, "quad", self.quad, QuadrotorParams)
        check_instance(owner, "attitude", self.attitude, AttitudeGains)
        check_instance(owner, "comm", self.comm, CommConfig)
        self.comm.validate()
        check_choice(owner, "observation", self.observation, tuple(OBSERVATIONS))
        self.quad.validate()
        self.attitude.validate()
        self.reward.validate()
        check_choice(owner, "backend", self.backend, BACKENDS)
        self._validate_torch(owner)
        check_int(owner, "rows", self.rows, low=1)
        check_int(owner, "cols", self.cols, low=1)
        check_int(owner, "max_cycles", self.max_cycles, low=1, high=MAX_CYCLES)
        most = self.max_uavs()
        if not 2 <= self.num_uavs <= most:
            name = "numba" if most == MAX_UAVS else (
                self.backend if self.backend != "auto" else "numpy")
            fail(owner, "rows*cols", f"between 2 and {most} UAVs on the {name} backend",
                 self.num_uavs)
        if self.tracks_knowledge and self.num_uavs > MAX_KNOWLEDGE_UAVS:
            fail(owner, "rows*cols", f"at most {MAX_KNOWLEDGE_UAVS} UAVs with comm.knowledge "
                 "or observation='local' (tables of every slot)", self.num_uavs)
        for name in ("spacing", "altitude", "sim_dt", "control_dt", "scatter_xy",
                     "accel_limit_xy", "accel_limit_z", "torque_limit",
                     "fill_altitude_tolerance", "safe_distance", "restored_coverage",
                     "obs_clip"):
            ranged_real(owner, name, getattr(self, name))
        ranged_real(owner, "max_speed", self.max_speed, optional=True)
        ranged_real(owner, "ground_level", self.ground_level, optional=True)
        ranged_real(owner, "envelope_radius", self.envelope_radius, optional=True)
        check_bool(owner, "footprint_scales_with_altitude", self.footprint_scales_with_altitude)
        for name, choices in (("initial", INITIAL_CONDITIONS), ("action_mode", ACTION_MODES),
                              ("disturbance_phase", DISTURBANCE_PHASES)):
            check_choice(owner, name, getattr(self, name), choices)
        self._validate_relations(owner)
        self.strikes.validate(self.num_uavs)
        return self

    def _validate_torch(self, owner: str) -> None:
        """``device`` and ``dtype``: None but with the torch backend, where torch must be
        installed, the device must exist (torch is imported only then), the links perfect."""
        if self.backend != "torch":
            for name in ("device", "dtype"):
                if getattr(self, name) is not None:
                    fail(owner, name, f"None unless backend='torch' (backend is "
                         f"{self.backend!r})", getattr(self, name))
            return
        for name, default, value in perfect_link_violations(self.comm, self.observation):
            fail(owner, name, f"{default!r} on the torch backend (use 'numba' or 'numpy' "
                 "for it)", value)
        if self.dtype is not None:
            check_choice(owner, "dtype", self.dtype, TORCH_DTYPES)
        rule = "'cpu', 'cuda' or 'cuda:<index>'"
        if self.device is not None and not isinstance(self.device, str):
            fail(owner, "device", rule, self.device, FieldTypeError)
        kind, _, index = self.torch_device.partition(":")
        if kind not in ("cpu", "cuda") or (kind == "cpu" and index) or (
                index and not index.isdigit()) or self.torch_device == "cuda:":
            fail(owner, "device", rule, self.device)
        if importlib.util.find_spec("torch") is None:
            fail(owner, "backend", "installed to be used: backend='torch' needs torch "
                 "(pip install torch; docs/backends.md has the CUDA install line)",
                 self.backend)
        if kind == "cuda":
            import torch  # only here: the torch backend on a GPU was asked for
            count = torch.cuda.device_count() if torch.cuda.is_available() else 0
            if int(index or 0) >= count:
                fail(owner, "device", f"a CUDA device that exists ({count} visible to torch "
                     f"{torch.__version__}{'' if torch.version.cuda else ', a CPU-only build'})",
                     self.device)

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
        ranged_real(owner, "fill_radius", self.fill_radius)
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
        if self.ground_level is not None:
            if self.altitude <= self.ground_level:
                fail(owner, "altitude", f"above ground_level ({self.ground_level:g} m)",
                     self.altitude)
            if self.initial == "scatter" and min(self.scatter_z) < self.ground_level:
                fail(owner, "scatter_z", f"at or above ground_level ({self.ground_level:g} m): "
                     "a UAV below the ground has crashed", self.scatter_z)
        if self.envelope_radius is not None and self.envelope_radius < 2 * self.spacing:
            fail(owner, "envelope_radius", f">= 2 x spacing ({2 * self.spacing:g} m) or None",
                 self.envelope_radius)
        if self.initial == "paper" and (self.rows, self.cols) != (6, 6):
            fail(owner, "initial", "'paper' (eq. 31) only with the 6 x 6 grid", self.initial)
        rate, source = self.fastest_rate()
        if self.sim_dt * rate > RK4_STABILITY * (1 + 1e-9):
            fail(owner, "sim_dt", f"<= {RK4_STABILITY / rate:.3g} s, {RK4_STABILITY:g} / the "
                 f"fastest rate of the model ({source} = {rate:g} 1/s), for a stable RK4 "
                 "step", self.sim_dt)





def agent_number(name: str | int, num_uavs: int) -> int:
    """1-based UAV number of an agent name (``"uav_26"``) or number; ValueError if unknown."""
    number = uav_number(name)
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
    "comm": ("comm", CommConfig),
    "reward_weights": ("reward", RewardWeights),
    "quadrotor": ("quad", QuadrotorParams),
    "attitude_gains": ("attitude", AttitudeGains),
}


def make_config(**kwargs: Any) -> EnvConfig:
    """Build and validate an EnvConfig from ``parallel_env`` keyword arguments.

    Accepts every EnvConfig field plus ``strikes`` (None, a StrikeConfig, a dict of its
    fields or a schedule list), ``comm``, ``reward_weights``, ``quadrotor`` and
    ``attitude_gains`` (dataclass or dict). Raises TypeError for unknown names and
    ValueError (FieldTypeError for a wrong type) for bad values.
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
