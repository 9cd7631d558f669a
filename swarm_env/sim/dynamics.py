"""Quadrotor rigid-body model of the paper's eq. 1-2 and its attitude inner loop (eq. 19-21).

Angle convention. The paper names yaw phi, pitch theta and roll psi but writes the usual
Z-Y-X rotation matrix (eq. 1). This code uses **roll phi, pitch theta, yaw psi (Z-Y-X)**:
the paper's (yaw phi, pitch theta, roll psi) are our (psi, theta, phi). Rates are the Euler
angle rates, as in eq. 2.

State of one UAV, 12 numbers in this order (world frame, SI units)::

    x, y, z, vx, vy, vz, phi, theta, psi, phi_rate, theta_rate, psi_rate

Inputs ``U = (U1, U_phi, U_theta, U_psi)`` are the paper's: ``U1`` is thrust per unit mass
(m/s^2) along the body z axis, the others are angular accelerations (rad/s^2).

Eq. 2 with drag ``Gamma_1..6`` and disturbances ``d(t) = A sin(w t + phase)``::

    v'     = U1 R[:, 2] - Gamma_(1..3) v / m - g e_z + d_(x,y,z)
    omega' = U_(phi,theta,psi) - d_arm Gamma_(4..6) omega / I + d_(phi,theta,psi)

The functions named ``_...`` below are written in scalar style on tuples, so the same source
runs vectorised on numpy arrays (one array per state component) and compiled by numba on
scalars (see :mod:`swarm_env.sim.physics`).
"""

from __future__ import annotations

import numpy as np

from swarm_env.config import AttitudeGains, QuadrotorParams

# Layout of the packed parameter vector shared by both backends.
P_GRAVITY = 0
P_LIN_DRAG = 1  # 3 entries: Gamma_(1..3) / m
P_ANG_DRAG = 4  # 3 entries: d_arm Gamma_(4..6) / I
P_H = 7
P_K = 8
P_ROBUST = 9
P_SAT_WIDTH = 10
NUM_PARAMS = 11

MODE_ATTITUDE = 0  # command = (U1, phi_d, theta_d, psi_d): the eq. 21 loop makes the torques
MODE_DIRECT = 1  # command = (U1, U_phi, U_theta, U_psi) held constant


def pack_params(quad: QuadrotorParams, gains: AttitudeGains) -> np.ndarray:
    """Pack the model and attitude-loop constants into the float64 vector the kernels use."""
    p = np.zeros(NUM_PARAMS)
    p[P_GRAVITY] = quad.gravity
    p[P_LIN_DRAG:P_LIN_DRAG + 3] = quad.linear_drag
    p[P_ANG_DRAG:P_ANG_DRAG + 3] = quad.arm_length * np.asarray(quad.drag[3:]) / np.asarray(
        quad.inertia)
    p[P_H], p[P_K] = gains.h, gains.k
    p[P_ROBUST], p[P_SAT_WIDTH] = gains.robust, gains.sat_width
    return p


def rotation_matrix(angles: np.ndarray) -> np.ndarray:
    """Body-to-world rotation R = Rz(psi) Ry(theta) Rx(phi) of eq. 1; (..., 3) -> (..., 3, 3)."""
    angles = np.asarray(angles, dtype=float)
    c, s = np.cos(angles), np.sin(angles)
    cphi, ctheta, cpsi = c[..., 0], c[..., 1], c[..., 2]
    sphi, stheta, spsi = s[..., 0], s[..., 1], s[..., 2]
    rows = [
        [cpsi * ctheta, cpsi * stheta * sphi - spsi * cphi, cpsi * stheta * cphi + spsi * sphi],
        [spsi * ctheta, spsi * stheta * sphi + cpsi * cphi, spsi * stheta * cphi - cpsi * sphi],
        [-stheta, ctheta * sphi, ctheta * cphi],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def desired_attitude(accel: np.ndarray, gravity: float, yaw: float = 0.0):
    """Thrust (m/s^2) and desired roll, pitch (rad) realising a world acceleration (eq. 19).

    ``accel`` is the desired acceleration of thrust plus gravity, shape (..., 3); drag and
    disturbances act on top of it. Returns ``(U1, phi_d, theta_d)``, each shape (...).
    The asin argument is clamped to [-1, 1] as the paper prescribes.
    """
    return _desired_attitude(accel[..., 0], accel[..., 1], accel[..., 2] + gravity,
                             np.sin(yaw), np.cos(yaw))


def _desired_attitude(ax, ay, az, sin_yaw, cos_yaw):
    """Eq. 19 on the components of a + g e_z (scalar style, see the module docstring)."""
    thrust = np.sqrt(ax * ax + ay * ay + az * az)
    safe = np.maximum(thrust, 1e-9)
    roll = np.arcsin(np.minimum(np.maximum((ax * sin_yaw - ay * cos_yaw) / safe, -1.0), 1.0))
    pitch = np.arctan((ax * cos_yaw + ay * sin_yaw) / az)
    return thrust, roll, pitch


def _govern_speed(ax, ay, vx, vy, max_speed, dt):
    """Horizontal acceleration (m/s^2) trimmed so the speed stays <= max_speed (m/s).

    The flight controller's speed limit (the paper's v_max): the component of the
    commanded acceleration along the current horizontal velocity is capped at
    ``(max_speed - |v|) / dt``, which brakes an overspeed within one control period ``dt``;
    turning and slowing down are untouched. Scalar style, like ``_desired_attitude``.
    """
    speed = np.sqrt(vx * vx + vy * vy)
    safe = np.maximum(speed, 1e-9)
    ux, uy = vx / safe, vy / safe
    excess = np.maximum(ax * ux + ay * uy - (max_speed - speed) / dt, 0.0)
    return ax - excess * ux, ay - excess * uy


def _sat(x):
    """Boundary-layer sign function of eq. 32 applied to x = H / Delta."""
    return np.minimum(np.maximum(x, -1.0), 1.0)


def _attitude_law(angle, rate, angle_d, ang_drag, p):
    """Sliding-mode attitude law of eq. 20-21 for one axis (rad/s^2).

    The desired attitude is held over a control period, so its rates are zero:
    ``H = h e + e'``, ``U = -h e' + d Gamma omega / I - k H - (D + eta) sat(H / Delta)``.
    """
    surface = p[P_H] * (angle - angle_d) + rate
    return (-p[P_H] * rate + ang_drag * rate - p[P_K] * surface
            - p[P_ROBUST] * _sat(surface / p[P_SAT_WIDTH]))


def _inputs(s, cmd, mode, p):
    """Inputs (U1, U_phi, U_theta, U_psi) applied at state s under command cmd."""
    if mode == MODE_ATTITUDE:
        return (
            cmd[0],
            _attitude_law(s[6], s[9], cmd[1], p[P_ANG_DRAG], p),
            _attitude_law(s[7], s[10], cmd[2], p[P_ANG_DRAG + 1], p),
            _attitude_law(s[8], s[11], cmd[3], p[P_ANG_DRAG + 2], p),
        )
    return cmd


def _rates(s, u, d, p):
    """Time derivative of the 12-state under inputs u and disturbances d (eq. 2)."""
    cphi, sphi = np.cos(s[6]), np.sin(s[6])
    ctheta, stheta = np.cos(s[7]), np.sin(s[7])
    cpsi, spsi = np.cos(s[8]), np.sin(s[8])
    return (
        s[3], s[4], s[5],
        u[0] * (cphi * stheta * cpsi + sphi * spsi) - p[P_LIN_DRAG] * s[3] + d[0],
        u[0] * (cphi * stheta * spsi - sphi * cpsi) - p[P_LIN_DRAG + 1] * s[4] + d[1],
        u[0] * (cphi * ctheta) - p[P_LIN_DRAG + 2] * s[5] - p[P_GRAVITY] + d[2],
        s[9], s[10], s[11],
        u[1] - p[P_ANG_DRAG] * s[9] + d[3],
        u[2] - p[P_ANG_DRAG + 1] * s[10] + d[4],
        u[3] - p[P_ANG_DRAG + 2] * s[11] + d[5],
    )


def _axpy(s, k, h):
    """s + h k for 12-tuples."""
    return (
        s[0] + h * k[0], s[1] + h * k[1], s[2] + h * k[2], s[3] + h * k[3],
        s[4] + h * k[4], s[5] + h * k[5], s[6] + h * k[6], s[7] + h * k[7],
        s[8] + h * k[8], s[9] + h * k[9], s[10] + h * k[10], s[11] + h * k[11],
    )


def _rk4_combine(s, k1, k2, k3, k4, dt):
    """Classic RK4 update s + dt/6 (k1 + 2 k2 + 2 k3 + k4) for 12-tuples."""
    w = dt / 6.0
    return (
        s[0] + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
        s[1] + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]),
        s[2] + w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2]),
        s[3] + w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3]),
        s[4] + w * (k1[4] + 2 * k2[4] + 2 * k3[4] + k4[4]),
        s[5] + w * (k1[5] + 2 * k2[5] + 2 * k3[5] + k4[5]),
        s[6] + w * (k1[6] + 2 * k2[6] + 2 * k3[6] + k4[6]),
        s[7] + w * (k1[7] + 2 * k2[7] + 2 * k3[7] + k4[7]),
        s[8] + w * (k1[8] + 2 * k2[8] + 2 * k3[8] + k4[8]),
        s[9] + w * (k1[9] + 2 * k2[9] + 2 * k3[9] + k4[9]),
        s[10] + w * (k1[10] + 2 * k2[10] + 2 * k3[10] + k4[10]),
        s[11] + w * (k1[11] + 2 * k2[11] + 2 * k3[11] + k4[11]),
    )


def _disturbance(amp, sin_wt, cos_wt, pc, ps):
    """A sin(w t + phase) on the six channels from sin/cos of w t and of the phases."""
    return (
        amp * (sin_wt * pc[0] + cos_wt * ps[0]),
        amp * (sin_wt * pc[1] + cos_wt * ps[1]),
        amp * (sin_wt * pc[2] + cos_wt * ps[2]),
        amp * (sin_wt * pc[3] + cos_wt * ps[3]),
        amp * (sin_wt * pc[4] + cos_wt * ps[4]),
        amp * (sin_wt * pc[5] + cos_wt * ps[5]),
    )


def _energy(u):
    """|U|^2 of an input tuple."""
    return u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + u[3] * u[3]


def _rk4_substep(s, cmd, mode, t, dt, amp, omega, pc, ps, p):
    """One RK4 physics step of length dt from time t; returns (new state, integral of |U|^2).

    The attitude loop is evaluated at every RK4 stage (a continuous inner loop); in
    MODE_DIRECT the inputs are held. Disturbances are evaluated at the stage times.
    """
    d0 = _disturbance(amp, np.sin(omega * t), np.cos(omega * t), pc, ps)
    th = t + 0.5 * dt
    dh = _disturbance(amp, np.sin(omega * th), np.cos(omega * th), pc, ps)
    d1 = _disturbance(amp, np.sin(omega * (t + dt)), np.cos(omega * (t + dt)), pc, ps)
    u1 = _inputs(s, cmd, mode, p)
    k1 = _rates(s, u1, d0, p)
    s2 = _axpy(s, k1, 0.5 * dt)
    u2 = _inputs(s2, cmd, mode, p)
    k2 = _rates(s2, u2, dh, p)
    s3 = _axpy(s, k2, 0.5 * dt)
    u3 = _inputs(s3, cmd, mode, p)
    k3 = _rates(s3, u3, dh, p)
    s4 = _axpy(s, k3, dt)
    u4 = _inputs(s4, cmd, mode, p)
    k4 = _rates(s4, u4, d1, p)
    energy = dt / 6.0 * (_energy(u1) + 2.0 * _energy(u2) + 2.0 * _energy(u3) + _energy(u4))
    return _rk4_combine(s, k1, k2, k3, k4, dt), energy

