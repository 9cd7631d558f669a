"""Every config input either works or gets a clear error naming Owner.field (config.py,
validation.py): numpy numbers, bools, wrong types, NaN/inf and the ranges' extremes."""

import dataclasses
import json
import math
import time
import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import swarm_env
from swarm_env.config import (
    MAX_STRIKE_RATE,
    MAX_UAVS,
    MAX_UAVS_NUMPY,
    RANGES,
    RK4_STABILITY,
    AttitudeGains,
    CommConfig,
    EnvConfig,
    QuadrotorParams,
    RewardWeights,
    StrikeConfig,
    make_config,
)
from swarm_env.validation import FieldTypeError

NUMPY_INTS = (np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint32)
NUMPY_FLOATS = (np.float16, np.float32, np.float64)

# (make_config argument, value) -> the field must come out as the Python number
INT_FIELDS = {"rows": 3, "cols": 4, "max_cycles": 50}
REAL_FIELDS = {"spacing": 12.0, "altitude": 80.0, "sim_dt": 0.02, "control_dt": 0.1,
               "scatter_xy": 2.0, "accel_limit_xy": 6.0, "accel_limit_z": 5.0,
               "torque_limit": 20.0, "max_speed": 7.0, "footprint": 9.0, "fill_radius": 0.25,
               "fill_altitude_tolerance": 1.5, "safe_distance": 0.5, "restored_coverage": 0.5,
               "comm_radius": 30.0, "obs_clip": 5.0}


def as_numpy(value, draw_type):
    """``value`` as a numpy scalar of a type that represents it exactly."""
    return draw_type(value)


@given(data=st.data())
@settings(max_examples=30, deadline=None)
def test_numpy_numbers_are_accepted_and_stored_as_python_numbers(data):
    kwargs, expected = {}, {}
    for name, value in INT_FIELDS.items():
        kwargs[name] = np.dtype(data.draw(st.sampled_from(NUMPY_INTS))).type(value)
        expected[name] = value
    for name, value in REAL_FIELDS.items():
        kind = data.draw(st.sampled_from(NUMPY_INTS + NUMPY_FLOATS if value.is_integer()
                                         else (np.float32, np.float64)))
        kwargs[name] = kind(value)
        expected[name] = float(kind(value))
    kwargs["formation_velocity"] = np.array([1.5, -2.0], dtype=data.draw(
        st.sampled_from(NUMPY_FLOATS)))
    kwargs["footprint_scales_with_altitude"] = np.bool_(data.draw(st.booleans()))
    kwargs["strikes"] = {"rate": np.float32(0.5), "uavs_per_strike": np.int64(2),
                         "max_strikes": np.int32(3),
                         "schedule": [(np.float64(1.0), [np.int64(2), "uav_3"])]}
    kwargs["quadrotor"] = {"mass": np.float32(1.5), "inertia": np.array([1.0, 1.0, 2.0])}
    kwargs["reward_weights"] = {"holes": np.int64(2)}
    cfg = make_config(**kwargs)
    for name, value in expected.items():
        got = getattr(cfg, name)
        assert type(got) in (int, float) and got == value, name
    assert cfg.formation_velocity == (1.5, -2.0)
    assert all(type(v) is float for v in cfg.formation_velocity)
    assert type(cfg.footprint_scales_with_altitude) is bool
    assert cfg.strikes.schedule == ((1.0, (2, 3)),)
    assert type(cfg.strikes.uavs_per_strike) is int and type(cfg.strikes.rate) is float
    assert cfg.quad.inertia == (1.0, 1.0, 2.0) and type(cfg.quad.mass) is float
    assert type(cfg.reward.holes) is int
    hash(cfg)  # hashable, and JSON-able with the same values
    assert json.loads(json.dumps(dataclasses.asdict(cfg)))["rows"] == 3


@pytest.mark.parametrize("kwargs", [
    {"rows": np.int64(3)}, {"max_cycles": np.int64(50)}, {"spacing": np.float64(12.0)},
    {"formation_velocity": np.array([3.0, 0.0])}, {"sim_dt": np.float32(0.025),
                                                  "control_dt": np.float32(0.1)},
])
def test_numpy_scalars_give_a_working_env(kwargs):
    env = swarm_env.parallel_env(**kwargs)
    obs, _ = env.reset(seed=0)
    obs, rewards, *_ = env.step({a: np.zeros(3) for a in env.agents})
    assert all(np.isfinite(o).all() for o in obs.values())
    assert env.config == make_config(**{k: v.tolist() for k, v in kwargs.items()})


TYPE, VALUE = FieldTypeError, ValueError


@pytest.mark.parametrize("kwargs, error, message", [
    ({"formation_velocity": 5}, TYPE, r"EnvConfig.formation_velocity must be 2 finite numbers"),
    ({"formation_velocity": ("a", 1)}, TYPE, r"EnvConfig.formation_velocity"),
    ({"formation_velocity": (1.0, 2.0, 3.0)}, VALUE, r"EnvConfig.formation_velocity"),
    ({"scatter_z": 5}, TYPE, r"EnvConfig.scatter_z must be 2 finite numbers"),
    ({"quadrotor": {"inertia": 5}}, TYPE, r"QuadrotorParams.inertia must be 3 finite numbers"),
    ({"quadrotor": {"drag": [0.1] * 5}}, VALUE, r"QuadrotorParams.drag must be 6 finite"),
    ({"reward_weights": 5}, TYPE, r"EnvConfig.reward \(the reward_weights argument\) must "
                                  r"be a RewardWeights"),
    ({"attitude_gains": "x"}, TYPE, r"EnvConfig.attitude \(the attitude_gains argument\)"),
    ({"quadrotor": [1, 2]}, TYPE, r"EnvConfig.quad \(the quadrotor argument\)"),
    ({"strikes": [("a", ["uav_1"])]}, TYPE, r"StrikeConfig.schedule\[0\].time must be a "
                                            r"finite number >= 0 s \(got 'a'\)"),
    ({"strikes": [(None, ["uav_1"])]}, TYPE, r"StrikeConfig.schedule\[0\].time .*\(got None\)"),
    ({"strikes": [(1.0, ["uav_1"]), (float("nan"), [2])]}, VALUE,
     r"StrikeConfig.schedule\[1\].time .*\(got nan\)"),
    ({"strikes": [5]}, TYPE, r"StrikeConfig.schedule\[0\] must be a pair"),
    ({"strikes": [(1.0, [])]}, VALUE, r"StrikeConfig.schedule\[0\].uavs must be a non-empty"),
    ({"strikes": [(1.0, ["drone_1"])]}, VALUE, r"StrikeConfig.schedule\[0\].uavs .*'drone_1'"),
    ({"strikes": [(1.0, [2.5])]}, TYPE, r"StrikeConfig.schedule\[0\].uavs .*2.5"),
    ({"strikes": {"schedule": 7}}, TYPE, r"StrikeConfig.schedule must be a list"),
    ({"strikes": {"region": [1, 99], "targeting": "region"}}, VALUE,
     r"StrikeConfig.region .*uav_99"),
    ({"strikes": "uav_26"}, TYPE, r"EnvConfig.strikes must be None, a StrikeConfig"),
    ({"footprint_scales_with_altitude": "no"}, TYPE,
     r"EnvConfig.footprint_scales_with_altitude must be True or False \(got 'no'\)"),
    ({"footprint_scales_with_altitude": 0.5}, TYPE,
     r"EnvConfig.footprint_scales_with_altitude must be True or False \(got 0.5\)"),
    ({"footprint_scales_with_altitude": 1}, TYPE, r"EnvConfig.footprint_scales_with_altitude"),
    ({"spacing": "10"}, TYPE, r"EnvConfig.spacing must be a finite number in \[0.5, 1000\] m "
                              r"\(got '10'\)"),
    ({"spacing": 10 + 0j}, TYPE, r"EnvConfig.spacing"),
    ({"spacing": None}, TYPE, r"EnvConfig.spacing"),
    ({"spacing": True}, TYPE, r"EnvConfig.spacing"),
    ({"spacing": -1}, VALUE, r"EnvConfig.spacing must be a finite number in \[0.5, 1000\] m "
                             r"\(got -1\)"),
    ({"max_speed": "fast"}, TYPE, r"EnvConfig.max_speed must be None or a finite number"),
    ({"initial": 3}, TYPE, r"EnvConfig.initial must be one of"),
    ({"backend": None}, TYPE, r"EnvConfig.backend must be one of"),
])
def test_bad_values_raise_naming_the_field_rule_and_value(kwargs, error, message):
    with pytest.raises(ValueError, match=message) as info:
        make_config(**kwargs)
    assert type(info.value) is error
    # a wrong type is a TypeError too; a wrong value of the right type is not
    assert isinstance(info.value, TypeError) == (error is TYPE)


BOOL_INTS = [
    (lambda v: make_config(rows=v), "EnvConfig.rows"),
    (lambda v: make_config(max_cycles=v), "EnvConfig.max_cycles"),
    (lambda v: make_config(strikes={"uavs_per_strike": v}), "StrikeConfig.uavs_per_strike"),
    (lambda v: make_config(strikes={"max_strikes": v}), "StrikeConfig.max_strikes"),
    (lambda v: make_config(strikes=[(1.0, [v])]), r"StrikeConfig.schedule\[0\].uavs"),
]


def _settings_cases():
    from swarm_env.control.nftsm import NFTSMGains
    from swarm_env.planning.collocation import CollocationSettings
    from swarm_env.planning.pso import PSOSettings
    from swarm_env.planning.rrt import RRTSettings
    from swarm_env.policies.ccc import CCCSettings
    from swarm_env.training.distribution import PhaseConfig
    from swarm_env.training.sb3.config import TrainConfig
    return [
        (lambda v: NFTSMGains(q=v).validate(), "NFTSMGains.q"),
        (lambda v: PSOSettings(particles=v).validate(), "PSOSettings.particles"),
        (lambda v: PSOSettings(seed=v).validate(), "PSOSettings.seed"),
        (lambda v: RRTSettings(max_nodes=v).validate(), "RRTSettings.max_nodes"),
        (lambda v: CollocationSettings(rounds=v).validate(), "CollocationSettings.rounds"),
        (lambda v: CCCSettings(max_local_repairs=v).validate(),
         "CCCSettings.max_local_repairs"),
        (lambda v: TrainConfig(n_steps=v).validate(), "TrainConfig.n_steps"),
        (lambda v: TrainConfig(curriculum=(PhaseConfig(1.0, uavs_per_strike=v),)).validate(),
         "PhaseConfig.uavs_per_strike"),
    ]


@pytest.mark.parametrize("case", range(len(BOOL_INTS) + 8))
@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_bools_are_never_integers(case, value):
    build, name = (BOOL_INTS + _settings_cases())[case]
    with pytest.raises(FieldTypeError, match=name + " must be"):
        build(value)


@pytest.mark.parametrize("case", range(len(BOOL_INTS) + 8))
def test_numpy_integers_are_integers_everywhere(case):
    build, _ = (BOOL_INTS + _settings_cases())[case]
    build(np.int64(3))  # accepted


def _build(key, value):
    """Set the field of RANGES key ``Owner.field`` to ``value`` through its public door."""
    owner, name = key.split(".", 1)
    if owner == "EnvConfig":
        if name == "footprint/spacing":
            return make_config(footprint=value * 10.0)
        if name == "scatter_z":
            return make_config(scatter_z=(value, value))
        return make_config(**{name: value})
    if owner == "QuadrotorParams":
        if name in ("inertia", "drag"):
            size = 3 if name == "inertia" else 6
            return make_config(quadrotor={name: (value,) * size})
        return make_config(quadrotor={name: value})
    if owner == "AttitudeGains":
        return make_config(attitude_gains={name: value})
    if owner == "RewardWeights":
        return make_config(reward_weights={"holes": value})
    if name == "schedule.time":
        return make_config(strikes=[(value, [1])])
    if owner == "CommConfig":
        return make_config(comm={name: value})
    if owner == "JamEvent":
        jam = {"time": 1.0, "duration": 1.0, "centre": (0.0, 0.0), "radius": 5.0}
        jam[name] = (value, value) if name in ("centre", "velocity") else value
        return make_config(strikes={"jamming": [jam]})
    return make_config(strikes={name: value})


def _just_outside(bound, side):
    step = max(abs(bound) * 1e-6, 1e-9)
    return bound - step if side == "low" else bound + step


FIELD_NAME = {"EnvConfig.footprint/spacing": "EnvConfig.footprint",
              "RewardWeights.*": "RewardWeights.holes",
              "StrikeConfig.schedule.time": r"StrikeConfig.schedule\[0\].time",
              **{f"JamEvent.{name}": rf"StrikeConfig.jamming\[0\].{name}"
                 for name in ("time", "duration", "centre", "radius", "velocity")}}


@pytest.mark.parametrize("key", sorted(RANGES))
def test_values_outside_the_documented_ranges_raise_naming_the_field(key):
    r = RANGES[key]
    name = FIELD_NAME.get(key, key)
    bad = [float("nan"), float("inf"), -float("inf")]
    if r.low is not None:
        bad.append(r.low if r.low_open else _just_outside(r.low, "low"))
    if r.high is not None:
        bad.append(r.high if r.high_open else _just_outside(r.high, "high"))
    for value in bad:
        with pytest.raises(ValueError, match=name) as info:
            _build(key, value)
        assert repr(value) in str(info.value) or "footprint" in key or "scatter_z" in key or \
            key.split(".")[0] in ("QuadrotorParams", "JamEvent")


def test_huge_python_ints_are_out_of_range_not_a_crash():
    with pytest.raises(ValueError, match="EnvConfig.spacing"):
        make_config(spacing=10**400)
    with pytest.raises(ValueError, match="EnvConfig.max_cycles"):
        make_config(max_cycles=10**400)


@pytest.mark.parametrize("kwargs, message", [
    ({"quadrotor": {"gravity": 0}}, "QuadrotorParams.gravity"),
    ({"quadrotor": {"drag": [0.1] * 5}}, r"QuadrotorParams.drag must be 6 finite numbers"),
    ({"quadrotor": {"gravity": 5.0}}, r"EnvConfig.accel_limit_z must be below gravity \(5"),
    ({"strikes": {"targeting": "random", "region": [1, 2]}},
     r"StrikeConfig.region must be empty unless targeting='region'"),
    ({"strikes": {"targeting": "region"}}, "StrikeConfig.region must be a list"),
    ({"rows": 1, "cols": 1}, r"EnvConfig.rows\*cols must be between 2 and"),
    ({"rows": 65, "cols": 64}, rf"between 2 and {MAX_UAVS} UAVs"),
    ({"rows": 17, "cols": 16, "backend": "numpy"}, rf"between 2 and {MAX_UAVS_NUMPY} UAVs"),
    ({"formation_velocity": (40.0, 40.0)}, r"EnvConfig.formation_velocity must be a speed"),
    ({"formation_velocity": (1e300, 0)}, "EnvConfig.formation_velocity"),
    ({"footprint": 1e-300}, r"EnvConfig.footprint must be in \[0.01, 100\] x spacing"),
    ({"footprint": 1e160}, "EnvConfig.footprint"),
    ({"accel_limit_xy": 1e160}, "EnvConfig.accel_limit_xy"),
    ({"torque_limit": 1e308, "action_mode": "thrust_torque"}, "EnvConfig.torque_limit"),
    ({"comm_radius": 5.0}, "EnvConfig.comm_radius must be in \\[spacing"),
    ({"scatter_z": (5.0, 1.0)}, "EnvConfig.scatter_z must be \\(low, high\\)"),
    ({"control_dt": 0.105}, "whole multiple of sim_dt"),
    ({"attitude_gains": {"k": 100.0}, "sim_dt": 0.05}, r"EnvConfig.sim_dt must be <= 0.025 "
                                                       r"s.*AttitudeGains.k = 100"),
    ({"quadrotor": {"mass": 0.01, "drag": (100,) * 6}, "sim_dt": 0.001, "control_dt": 0.1},
     r"EnvConfig.sim_dt .*drag\[0\] / mass = 10000"),
    ({"action_mode": "thrust_torque", "quadrotor": {"drag": (0, 0, 0, 100, 100, 100),
                                                   "inertia": (1e-3,) * 3}},
     r"EnvConfig.sim_dt .*inertia"),
])
def test_cross_field_rules_name_the_right_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_config(**kwargs)


def test_every_rule_between_fields_is_in_the_generated_docs():
    """Issue 25, defect 18: ``envelope_radius >= 2 x spacing`` was enforced but the docs
    said only "in [1, 1e+07] m". Every field a rule between fields names in its error has
    a FIELD_RULES text, which the config table of docs/env.md shows."""
    import ast
    import inspect
    import re
    from pathlib import Path

    from swarm_env.config import FIELD_RULES, EnvConfig

    named = set()
    for method in (EnvConfig.validate, EnvConfig._validate_relations):
        tree = ast.parse(inspect.getsource(method).strip().replace("\n    ", "\n"))
        for call in ast.walk(tree):
            if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "fail" \
                    and isinstance(call.args[1], ast.Constant):
                named.add(call.args[1].value.split("*")[0])
    assert {"envelope_radius", "fill_radius", "control_dt", "rows"} <= named
    assert named - set(FIELD_RULES) == set()
    text = Path(__file__).parents[1].joinpath("docs/env.md").read_text()
    table = text.split("<!-- generated: config -->")[1].split("<!-- end generated -->")[0]
    for name, rule in FIELD_RULES.items():
        row = re.search(rf"^\| `{name}` \|.*$", table, re.M)
        assert row and rule in row.group(0), f"docs/env.md does not show {name}: {rule}"
    with pytest.raises(ValueError, match="envelope_radius must be >= 2 x spacing"):
        make_config(spacing=10.0, envelope_radius=19.0)
    assert make_config(spacing=10.0, envelope_radius=20.0).envelope_radius == 20.0


def test_the_rk4_rule_accepts_the_paper_gains_at_the_largest_step():
    assert make_config(sim_dt=0.05, control_dt=0.1).sim_dt * AttitudeGains().k == RK4_STABILITY


def test_bad_values_leave_nothing_half_built():
    env = swarm_env.parallel_env(max_cycles=5)
    before = env.config
    with pytest.raises(ValueError):
        swarm_env.parallel_env(max_cycles=5, strikes={"rate": 1e9})
    assert env.config is before and env.config == make_config(max_cycles=5)


# ------------------------------------------------------------------ the ranges' extremes
def extreme(low, high, exclude_low=False, exclude_high=False):
    """A value in the range: often an end (or next to an open end), else anywhere."""
    ends = []
    ends.append(math.nextafter(low, math.inf) if exclude_low else low)
    ends.append(math.nextafter(high, -math.inf) if exclude_high else high)
    return st.one_of(st.sampled_from(ends),
                     st.floats(low, high, exclude_min=exclude_low, exclude_max=exclude_high))


def ranged(key):
    r = RANGES[key]
    return extreme(r.low, r.high, r.low_open, r.high_open)


@st.composite
def extreme_configs(draw):
    """make_config keyword arguments anywhere in RANGES, ends included, obeying the
    cross-field rules; small grids and a few substeps keep each example fast."""
    mode = draw(st.sampled_from(["acceleration", "thrust_torque"]))
    initial = draw(st.sampled_from(["formed", "paper", "scatter"]))
    rows, cols = (6, 6) if initial == "paper" else (draw(st.integers(1, 3)),
                                                    draw(st.integers(2, 3)))
    spacing = draw(ranged("EnvConfig.spacing"))
    gravity = draw(ranged("QuadrotorParams.gravity"))
    quad = {"mass": draw(ranged("QuadrotorParams.mass")), "gravity": gravity,
            "arm_length": draw(ranged("QuadrotorParams.arm_length")),
            "inertia": tuple(draw(ranged("QuadrotorParams.inertia")) for _ in range(3)),
            "drag": tuple(draw(ranged("QuadrotorParams.drag")) for _ in range(6)),
            "disturbance_amplitude": draw(ranged("QuadrotorParams.disturbance_amplitude")),
            "disturbance_frequency": draw(ranged("QuadrotorParams.disturbance_frequency"))}
    gains = {name: draw(ranged(f"AttitudeGains.{name}"))
             for name in ("h", "k", "robust", "sat_width")}
    # the RK4 rule: scale the fastest rates down to what the smallest sim_dt allows
    rate_cap = RK4_STABILITY / RANGES["EnvConfig.sim_dt"].low
    drag = list(quad["drag"])
    for i in range(3):
        drag[i] = min(drag[i], rate_cap * quad["mass"] * 0.999)
        scale = quad["arm_length"] / quad["inertia"][i]
        drag[i + 3] = min(drag[i + 3], rate_cap / scale * 0.999)
    quad["drag"] = tuple(drag)
    probe = EnvConfig(action_mode=mode, quad=QuadrotorParams(**quad),
                      attitude=AttitudeGains(**gains))
    rate, _ = probe.fastest_rate()
    longest = RANGES["EnvConfig.sim_dt"].high
    sim_dt = draw(extreme(RANGES["EnvConfig.sim_dt"].low,
                          longest if rate == 0 else min(longest, RK4_STABILITY / rate)))
    substeps = draw(st.integers(1, max(1, min(50, int(1.0 / sim_dt)))))
    speed = draw(extreme(0.0, 50.0)) * (1 - 1e-12)
    angle = draw(st.floats(0, 2 * math.pi))
    altitude = draw(ranged("EnvConfig.altitude"))
    ground = draw(st.none() | extreme(RANGES["EnvConfig.ground_level"].low,
                                      min(altitude, RANGES["EnvConfig.ground_level"].high),
                                      exclude_high=True))
    z = sorted(draw(ranged("EnvConfig.scatter_z")) for _ in range(2))
    if ground is not None:  # a scattered start must not begin below the ground
        z = [max(v, ground) for v in z]
    envelope = draw(st.none() | extreme(max(2 * spacing, RANGES["EnvConfig.envelope_radius"].low),
                                        RANGES["EnvConfig.envelope_radius"].high))
    footprint = draw(st.none() | extreme(0.01 * spacing, 100 * spacing))
    n = rows * cols
    targeting = draw(st.sampled_from(["random", "interior", "region", "cluster", "leading"]))
    strikes = {"rate": draw(ranged("StrikeConfig.rate")), "targeting": targeting,
               "uavs_per_strike": draw(st.integers(1, n + 1)),
               "start_time": draw(extreme(0.0, 0.2)),
               "max_strikes": draw(st.none() | st.integers(0, 3)),
               "schedule": [(0.0, [draw(st.integers(1, n))])]}
    if targeting == "region":
        strikes["region"] = [draw(st.integers(1, n))]
    strikes["jamming"] = [{"time": draw(extreme(0.0, 0.2)), "duration": draw(extreme(1e-9, 1e6)),
                           "centre": (draw(ranged("JamEvent.centre")), 0.0),
                           "radius": draw(ranged("JamEvent.radius")),
                           "velocity": (0.0, draw(ranged("JamEvent.velocity")))}] \
        if draw(st.booleans()) else []
    comm = {"packet_loss": draw(ranged("CommConfig.packet_loss")),
            "latency": draw(st.integers(0, 3)), "hold": draw(st.integers(0, 3)),
            "sensing_radius": draw(st.none() | ranged("CommConfig.sensing_radius")),
            "knowledge": draw(st.booleans())}
    return {
        "observation": draw(st.sampled_from(["global", "local"])), "comm": comm,
        "rows": rows, "cols": cols, "spacing": spacing, "action_mode": mode,
        "initial": initial, "backend": draw(st.sampled_from(["numpy", "numba"])),
        "altitude": altitude, "ground_level": ground, "envelope_radius": envelope,
        "formation_velocity": (speed * math.cos(angle), speed * math.sin(angle)),
        "sim_dt": sim_dt, "control_dt": min(substeps * sim_dt, 1.0),
        "max_cycles": draw(st.sampled_from([4, 10**7])),
        "scatter_xy": draw(ranged("EnvConfig.scatter_xy")), "scatter_z": tuple(z),
        "accel_limit_xy": draw(ranged("EnvConfig.accel_limit_xy")),
        "accel_limit_z": draw(extreme(0.0, gravity, True, True)),
        "torque_limit": draw(ranged("EnvConfig.torque_limit")),
        "max_speed": draw(st.none() | ranged("EnvConfig.max_speed")),
        "footprint": footprint,
        "footprint_scales_with_altitude": draw(st.booleans()),
        "fill_radius": draw(extreme(RANGES["EnvConfig.fill_radius"].low, 0.5 * spacing,
                                    exclude_high=True)),
        "fill_altitude_tolerance": draw(ranged("EnvConfig.fill_altitude_tolerance")),
        "safe_distance": draw(ranged("EnvConfig.safe_distance")),
        "restored_coverage": draw(ranged("EnvConfig.restored_coverage")),
        "comm_radius": draw(st.none() | extreme(spacing, RANGES["EnvConfig.comm_radius"].high)),
        "disturbance_phase": draw(st.sampled_from(["random", "zero"])),
        "obs_clip": draw(ranged("EnvConfig.obs_clip")),
        "strikes": strikes,
        "reward_weights": {name: draw(ranged("RewardWeights.*"))
                           for name in ("coverage", "holes", "formation", "collision",
                                        "connectivity", "effort", "repair")},
        "quadrotor": quad, "attitude_gains": gains,
    }


@given(kwargs=extreme_configs(), seed=st.integers(0, 2**16),
       scale=st.sampled_from([1.0, 1e9]))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_every_config_inside_the_ranges_steps_finite(kwargs, seed, scale):
    """Configs at the ranges' extremes, random actions: states, observations, rewards finite."""
    env = swarm_env.parallel_env(**kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    dim = env.action_space("uav_1").shape[0]
    for _ in range(3):
        if not env.agents:
            break
        assert all(np.isfinite(o).all() for o in obs.values())
        obs, rewards, *_ = env.step({a: scale * rng.uniform(-1, 1, dim) for a in env.agents})
        assert np.isfinite(env.unwrapped.engine.state).all()
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rewards.values())
        assert np.isfinite(env.state()).all()


# ------------------------------------------------------------------ memory at reset
@pytest.mark.parametrize("kwargs", [
    {"strikes": {"rate": MAX_STRIKE_RATE}, "max_cycles": 10**7, "control_dt": 1.0,
     "sim_dt": 0.05},
    {"rows": 64, "cols": MAX_UAVS // 64, "backend": "numba"},
    {"rows": 16, "cols": MAX_UAVS_NUMPY // 16, "backend": "numpy"},
])
def test_the_largest_accepted_configs_reset_in_a_few_hundred_mb(kwargs):
    env = swarm_env.parallel_env(**kwargs)
    tracemalloc.start()
    try:
        start = time.perf_counter()
        env.reset(seed=0)
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 300e6, peak
    assert elapsed < 20.0


def test_a_strike_rate_beyond_the_bound_names_strikeconfig_rate():
    with pytest.raises(ValueError, match=r"StrikeConfig.rate must be a finite number in "
                                         r"\[0, 100\] strikes/s \(got 1000000000.0\)"):
        swarm_env.parallel_env(strikes={"rate": 1e9})
    with pytest.raises(ValueError, match="StrikeConfig.rate"):
        StrikeConfig(rate=MAX_STRIKE_RATE * 1.01).validate()


def test_every_dataclass_field_has_a_rule():
    """No config field escapes validation: a value of a wrong type is rejected for each."""
    for cls, builder in ((EnvConfig, lambda k, v: make_config(**{k: v})),
                         (QuadrotorParams, lambda k, v: make_config(quadrotor={k: v})),
                         (AttitudeGains, lambda k, v: make_config(attitude_gains={k: v})),
                         (RewardWeights, lambda k, v: make_config(reward_weights={k: v})),
                         (StrikeConfig, lambda k, v: make_config(strikes={k: v})),
                         (CommConfig, lambda k, v: make_config(comm={k: v}))):
        for f in dataclasses.fields(cls):
            if cls is EnvConfig and f.name in ("reward", "quad", "attitude"):
                continue
            with pytest.raises((ValueError, TypeError), match=rf"\.{f.name}|{f.name} "):
                builder(f.name, object())


def test_every_field_is_documented():
    import dataclasses

    from swarm_env.config import COMM_FIELD_DOCS, FIELD_DOCS, JAM_FIELD_DOCS, CommConfig, JamEvent

    assert [f.name for f in dataclasses.fields(EnvConfig)] == list(FIELD_DOCS)
    assert [f.name for f in dataclasses.fields(CommConfig)] == list(COMM_FIELD_DOCS)
    assert [f.name for f in dataclasses.fields(JamEvent)] == list(JAM_FIELD_DOCS)
