"""Physics facts of the quadrotor model (eq. 1-2) and the attitude loop (eq. 19-21)."""

import numpy as np
import pytest
from conftest import make_engine, zero_actions
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_env.config import AttitudeGains, QuadrotorParams
from swarm_env.sim import dynamics, physics

ANGLES = st.floats(-np.pi, np.pi, allow_nan=False)


@given(ANGLES, ANGLES, ANGLES)
@settings(max_examples=200, deadline=None)
def test_rotation_matrix_is_orthonormal(phi, theta, psi):
    r = dynamics.rotation_matrix(np.array([phi, theta, psi]))
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@given(ANGLES, ANGLES, ANGLES)
@settings(max_examples=100, deadline=None)
def test_thrust_acts_along_body_z(phi, theta, psi):
    """The translational part of eq. 2 is U1 times the third column of eq. 1."""
    p = dynamics.pack_params(QuadrotorParams(drag=(0,) * 6), AttitudeGains())
    s = (0, 0, 0, 0, 0, 0, phi, theta, psi, 0, 0, 0)
    rates = dynamics._rates(s, (3.0, 0, 0, 0), (0,) * 6, p)
    r = dynamics.rotation_matrix(np.array([phi, theta, psi]))
    np.testing.assert_allclose(rates[3:6], 3.0 * r[:, 2] - [0, 0, 9.8], atol=1e-12)


def _integrate(state, cmd, mode, seconds, dt=0.01, amplitude=0.0, phases=None, **quad):
    params = dynamics.pack_params(QuadrotorParams(**quad), AttitudeGains())
    m = state.shape[0]
    phases = np.zeros((m, 6)) if phases is None else phases
    energy = np.zeros(m)
    steps = int(round(seconds / dt))
    physics.integrate(state, cmd, np.ones(m, bool), np.zeros(m), np.cos(phases),
                      np.sin(phases), mode, steps, dt, amplitude, 1.0, params, energy, "numpy")
    return state


def test_free_fall_matches_the_drag_solution():
    """With no thrust, z'' = -g - c z': z(t) = z0 - g/c (t - (1 - e^(-ct))/c)."""
    state = np.zeros((1, 12))
    state[0, 2] = 100.0
    _integrate(state, np.zeros((1, 4)), dynamics.MODE_DIRECT, 3.0)
    c = 0.01 / 2.0
    t = 3.0
    expected = 100.0 - 9.8 / c * (t - (1 - np.exp(-c * t)) / c)
    assert state[0, 2] == pytest.approx(expected, abs=1e-9)
    assert state[0, 5] == pytest.approx(-9.8 / c * (1 - np.exp(-c * t)), abs=1e-9)
    assert 100.0 - state[0, 2] == pytest.approx(0.5 * 9.8 * t * t, rel=0.01)


def test_drag_decays_horizontal_velocity_exponentially():
    """Level hover thrust: v' = -(Gamma/m) v, so v(t) = v0 exp(-Gamma t / m)."""
    state = np.zeros((1, 12))
    state[0, 3:5] = (4.0, -3.0)
    cmd = np.array([[9.8, 0.0, 0.0, 0.0]])
    _integrate(state, cmd, dynamics.MODE_DIRECT, 10.0)
    np.testing.assert_allclose(state[0, 3:5], np.array([4.0, -3.0]) * np.exp(-0.005 * 10.0),
                               rtol=1e-9)
    assert state[0, 5] == pytest.approx(0.0, abs=1e-12)


def test_zero_action_from_formed_holds_altitude_for_20_s():
    """Hover under the 0.1 sin(t + phase) disturbances: z follows z'' = -c z' + d_z(t).

    The altitude error of the open-loop hover is the double integral of the disturbance,
    bounded by A (t + 2) = 2.2 m at 20 s; the simulated z matches that analytic response
    to 5 mm for every UAV (the attitude loop keeps the thrust vertical).
    """
    engine = make_engine(seed=7, max_cycles=200)
    phase = np.arctan2(engine.phase_sin[0, :, 2], engine.phase_cos[0, :, 2])
    times, zs = [], []
    for _ in range(200):
        engine.step(zero_actions(engine))
        times.append(engine.time[0])
        zs.append(engine.state[0, :, 2].copy())
    t, z = np.array(times)[:, None], np.array(zs)
    c, a = 0.005, 0.1
    # Particular + homogeneous solution of z'' + c z' = a sin(t + phase), z(0)=100, z'(0)=0.
    k = a / (1 + c * c)
    part = -k * (np.sin(t + phase) + c * np.cos(t + phase))
    part0 = -k * (np.sin(phase) + c * np.cos(phase))
    dpart0 = -k * (np.cos(phase) - c * np.sin(phase))
    expected = 100.0 + part - part0 - dpart0 * (1 - np.exp(-c * t)) / c
    worst = np.abs(z - 100.0).max()
    assert worst <= 0.1 * (20.0 + 2.0)
    np.testing.assert_allclose(z, expected, atol=5e-3)
    assert np.abs(engine.state[0, :, 6:9]).max() < 1e-3


def test_attitude_loop_settles_a_roll_step():
    """A 0.3 rad step in desired roll settles within 2% in 0.2 s (measured 0.16 s), no overshoot."""
    state = np.zeros((1, 12))
    state[0, 2] = 100.0
    cmd = np.array([[9.8, 0.3, 0.0, 0.0]])
    rolls = []
    for _ in range(60):  # 0.3 s in 5 ms slices
        _integrate(state, cmd, dynamics.MODE_ATTITUDE, 0.005, dt=0.005)
        rolls.append(state[0, 6])
    rolls = np.array(rolls)
    outside = np.flatnonzero(np.abs(rolls - 0.3) > 0.02 * 0.3)
    settling_time = (outside[-1] + 2) * 0.005
    assert settling_time <= 0.2
    assert rolls.max() <= 0.3 * 1.001


def test_desired_attitude_realises_the_commanded_acceleration(rng):
    """Eq. 19: U1 times the body z axis at (phi_d, theta_d, 0) equals a + g e_z."""
    accel = rng.uniform(-5, 5, (50, 3))
    thrust, roll, pitch = dynamics.desired_attitude(accel, 9.8)
    angles = np.stack([roll, pitch, np.zeros_like(roll)], axis=-1)
    body_z = dynamics.rotation_matrix(angles)[..., :, 2]
    np.testing.assert_allclose(thrust[:, None] * body_z, accel + [0, 0, 9.8], atol=1e-9)


def _trajectory(sim_dt, seed=3, **kwargs):
    engine = make_engine(seed=seed, sim_dt=sim_dt, max_cycles=100, **kwargs)
    actions = np.random.default_rng(0).uniform(-1, 1, (100, 1, 36, 3))
    out = []
    for a in actions:
        engine.step(a)
        out.append(engine.state[0].copy())
    return np.array(out)


def test_halving_sim_dt_changes_a_10_s_trajectory_by_under_2_cm():
    """Random acceleration jumps every 0.1 s for 10 s: sim_dt 0.01 vs 0.005 s.

    Measured: 1.2 cm in position, 2e-5 rad in attitude (RK4 is ~4th order here; sim_dt
    0.02 s gives 37 cm, which is why 0.01 s is the default). The attitude bound is for the
    integrator alone (speed limit off); with the limit on, its velocity feedback at the
    control period amplifies the same differences to 3e-4 rad, position still 1.2 cm.
    """
    coarse, fine = _trajectory(0.01, max_speed=None), _trajectory(0.005, max_speed=None)
    assert np.abs(coarse[..., :3] - fine[..., :3]).max() < 0.02
    assert np.abs(coarse[..., 6:9] - fine[..., 6:9]).max() < 1e-4
    coarse, fine = _trajectory(0.01), _trajectory(0.005)
    assert np.abs(coarse[..., :3] - fine[..., :3]).max() < 0.02
    assert np.abs(coarse[..., 6:9] - fine[..., 6:9]).max() < 1e-3


@pytest.mark.skipif(not physics.numba_available(), reason="numba not installed")
@pytest.mark.parametrize("mode", ["acceleration", "thrust_torque"])
def test_numba_backend_matches_numpy(mode):
    runs = []
    for backend in ("numpy", "numba"):
        engine = make_engine(seed=5, backend=backend, action_mode=mode,
                             strikes={"rate": 1.0, "start_time": 0.5})
        actions = np.random.default_rng(1).uniform(-1, 1, (30, 1, 36, engine.act_dim))
        for a in actions:
            engine.step(a)
        runs.append((engine.state.copy(), engine.energy.copy(), engine.alive.copy()))
    np.testing.assert_allclose(runs[0][0], runs[1][0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(runs[0][1], runs[1][1], rtol=1e-12)
    np.testing.assert_array_equal(runs[0][2], runs[1][2])


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_speed_limit_caps_horizontal_speed_at_max_speed(backend):
    """Full acceleration along the heading for 8 s: speed saturates at max_speed (8 m/s).

    The attitude loop's lag lets the speed overshoot by 3% (8.25 m/s) before settling.
    """
    if backend == "numba" and not physics.numba_available():
        pytest.skip("numba not installed")
    capped = make_engine(backend=backend, quadrotor={"disturbance_amplitude": 0.0})
    free = make_engine(backend=backend, max_speed=None,
                       quadrotor={"disturbance_amplitude": 0.0})
    push = np.zeros((1, 36, 3))
    push[..., :2] = 1.0 / np.sqrt(2.0)  # 8 m/s^2 along the (4, 4) m/s heading
    speeds = []
    for _ in range(80):
        capped.step(push)
        free.step(push)
        speeds.append(np.hypot(*capped.state[0, 0, 3:5]))
    assert max(speeds) <= 8.0 * 1.05
    assert speeds[-1] == pytest.approx(8.0, abs=0.05)
    assert np.hypot(*free.state[0, 0, 3:5]) > 50.0
    # turning at the limit is allowed: a sideways push changes the heading, not the speed
    side = np.zeros((1, 36, 3))
    side[..., 0], side[..., 1] = 1.0 / np.sqrt(2.0), -1.0 / np.sqrt(2.0)
    for _ in range(20):
        capped.step(side)
    v = capped.state[0, 0, 3:5]
    assert np.hypot(*v) <= 8.0 * 1.05 and v[0] > v[1]
