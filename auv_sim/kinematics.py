# Copyright 2026 The auv_nn_control Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Frame math for a 6-DOF marine craft (Fossen, SNAME notation): each transform written once.

Positions and Euler angles are ``eta = [x, y, z, phi, theta, psi]`` in the
world NED frame; body velocities are ``nu = [u, v, w, p, q, r]`` in the body
FRD frame.  Euler angles follow the ZYX (yaw-pitch-roll) convention and are
singular at ``theta = +-90 deg``.  Quaternions are ordered ``[x, y, z, w]``
as in ``geometry_msgs/Quaternion``.

The transforms are written elementwise, on named components: `frame_of` gives the entries
of J(eta) and `j_times`, `j_t_times`, `j_inv_times` and `j_dot_times` apply J, J^T, J^-1
and J_dot.  A component is a Python float (one vehicle: no numpy overhead on 6-vectors) or
a numpy row of shape (N,) (N vehicles at once), so the plant, the controller, the single
and the batched paths all run these same functions.  The matrix functions (`R_zyx`,
`T_zyx`, `J`, `J_dot`, `eta_rates`, `eta_dot_to_nu`) are built from them.

Pure numpy; the plant and the controller share this module.  The functions the plant's model
calls (`rotation`, `frame_of`, `j_times`, `singular`) are also compiled by numba in
`auv_sim.fast`, from this same source.
"""

import math
from typing import NamedTuple, Sequence

import numpy as np

__all__ = [
    'DOF_NAMES', 'WRENCH_NAMES', 'J', 'J_dot', 'R_zyx', 'T_zyx', 'euler_to_quat', 'quat_to_euler',
    'quat_angles',
    'skew', 'wrap_angle',
    'eta_dot_to_nu', 'eta_rates', 'KinematicsError', 'COS_THETA_MIN', 'Frame', 'frame',
    'frame_of', 'frame_rows', 'rotation', 'j_times', 'j_t_times', 'j_inv_times', 'j_dot_times',
    'gravity_body', 'specific_force', 'linear_acceleration_from_imu', 'singular',
    'singular_error',
]

#: The six degrees of freedom in SNAME order: eta = [x y z phi theta psi], and the wrench
#: components tau = [X Y Z K M N]; the one table of their names.
DOF_NAMES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
WRENCH_NAMES = ('X', 'Y', 'Z', 'K', 'M', 'N')

#: Below this |cos theta| the Euler-angle kinematics are treated as singular.
COS_THETA_MIN = 1e-6


class KinematicsError(ValueError):
    """Raised when a kinematic transform is evaluated at a singular attitude."""


class Frame(NamedTuple('Frame', [(name, float) for name in (
        'R00', 'R01', 'R02', 'R10', 'R11', 'R12', 'R20', 'R21', 'R22', 'T01', 'T02', 'T21',
        'T22', 'sphi', 'cphi', 'sth', 'cth')])):
    """
    The entries of J(eta) = blockdiag(R, T) at one attitude, or at rows of attitudes.

    ``R00 .. R22`` are the rotation matrix (body to NED, row-major), ``T01, T02, T21, T22``
    the entries of T that are not 0, 1, cos(phi) or -sin(phi); the sines and cosines of
    roll and pitch follow.  Each entry is a float or an ndarray of shape (N,).
    """

    __slots__ = ()


_new = tuple.__new__  # builds a Frame without NamedTuple's argument handling (hot path)


def rotation(sphi, cphi, sth, cth, spsi, cpsi) -> tuple:
    """Return ``R00, R01, ..., R22``, row-major, of the ZYX R with ``p_ned_dot = R v_body``."""
    ss, sc = sth * sphi, sth * cphi
    return (cpsi * cth, cpsi * ss - spsi * cphi, spsi * sphi + cpsi * sc,
            spsi * cth, cpsi * cphi + spsi * ss, spsi * sc - cpsi * sphi,
            -sth, cth * sphi, cth * cphi)


def frame_of(sphi, cphi, sth, cth, spsi, cpsi) -> Frame:
    """Return J(eta) from the angles' sines and cosines; the caller checks the singularity."""
    tth = sth / cth
    return _new(Frame, (*rotation(sphi, cphi, sth, cth, spsi, cpsi),
                        sphi * tth, cphi * tth, sphi / cth, cphi / cth, sphi, cphi, sth, cth))


def singular(cth: float) -> bool:
    """Return whether ``cth`` = cos(theta) is too close to 0 for the Euler kinematics."""
    return -COS_THETA_MIN < cth < COS_THETA_MIN


def singular_error(theta, where: str = '') -> KinematicsError:
    """Return the error of a singular attitude at pitch ``theta``; ``where`` names the run."""
    return KinematicsError(
        f'Euler kinematics are singular at theta = {float(theta):.6f} rad (|cos theta| < '
        f'{COS_THETA_MIN:g}){where}')


def frame(phi: float, theta: float, psi: float) -> Frame:
    """Return J(eta) at one attitude (rad) as floats; KinematicsError near theta = +-pi/2."""
    cth = math.cos(theta)
    if singular(cth):
        raise singular_error(theta)
    return frame_of(math.sin(phi), math.cos(phi), math.sin(theta), cth, math.sin(psi),
                    math.cos(psi))


def frame_rows(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray,
               what: str = 'run') -> Frame:
    """Return J(eta) for rows of attitudes (ndarrays (N,)); raise naming the first singular."""
    cth = np.cos(theta)
    bad = np.abs(cth) < COS_THETA_MIN
    if bad.any():
        i = int(np.argmax(bad))
        raise singular_error(np.ravel(theta)[i], f' in {what} {i}')
    return frame_of(np.sin(phi), np.cos(phi), np.sin(theta), cth, np.sin(psi), np.cos(psi))


def j_times(f: Frame, a: Sequence) -> tuple:
    """Return ``J(eta) a`` (``eta_dot`` for ``a = nu``) for the frame ``f``."""
    R00, R01, R02, R10, R11, R12, R20, R21, R22, T01, T02, T21, T22, sphi, cphi, _, _ = f
    x, y, z, p, q, r = a
    return (R00 * x + R01 * y + R02 * z, R10 * x + R11 * y + R12 * z,
            R20 * x + R21 * y + R22 * z, p + T01 * q + T02 * r, cphi * q - sphi * r,
            T21 * q + T22 * r)


def j_t_times(f: Frame, a: Sequence) -> list:
    """Return ``J(eta)^T a`` (the body wrench of an earth-fixed force ``a``)."""
    R00, R01, R02, R10, R11, R12, R20, R21, R22, T01, T02, T21, T22, sphi, cphi, _, _ = f
    x, y, z, p, q, r = a
    return [R00 * x + R10 * y + R20 * z, R01 * x + R11 * y + R21 * z,
            R02 * x + R12 * y + R22 * z, p, T01 * p + cphi * q + T21 * r,
            T02 * p - sphi * q + T22 * r]


def j_inv_times(f: Frame, a: Sequence) -> list:
    """Return ``J(eta)^-1 a``: R^T and the analytic inverse of T."""
    R00, R01, R02, R10, R11, R12, R20, R21, R22, _, _, _, _, sphi, cphi, sth, cth = f
    x, y, z, p, q, r = a
    return [R00 * x + R10 * y + R20 * z, R01 * x + R11 * y + R21 * z,
            R02 * x + R12 * y + R22 * z, p - sth * r, cphi * q + cth * sphi * r,
            -sphi * q + cth * cphi * r]


def j_dot_times(f: Frame, nu: Sequence, a: Sequence) -> list:
    """
    Return ``J_dot(eta, nu) a``, the time derivative of J along ``eta_dot = J nu``, times a.

    ``J_dot = blockdiag(R S(omega), dT/dphi phi_dot + dT/dtheta theta_dot)``;
    ``eta_ddot = J_dot nu + J nu_dot``.
    """
    R00, R01, R02, R10, R11, R12, R20, R21, R22, T01, T02, T21, T22, sphi, cphi, sth, cth = f
    p, q, r = nu[3], nu[4], nu[5]
    x, y, z, _, aq, ar = a
    phd = p + T01 * q + T02 * r
    thd = cphi * q - sphi * r
    cx, cy, cz = q * z - r * y, r * x - p * z, p * y - q * x
    c2 = cth * cth
    return [
        R00 * cx + R01 * cy + R02 * cz, R10 * cx + R11 * cy + R12 * cz,
        R20 * cx + R21 * cy + R22 * cz,
        (T02 * phd + sphi / c2 * thd) * aq + (-T01 * phd + cphi / c2 * thd) * ar,
        (-sphi * phd) * aq + (-cphi * phd) * ar,
        (T22 * phd + sphi * sth / c2 * thd) * aq + (-T21 * phd + cphi * sth / c2 * thd) * ar,
    ]


# -- matrix forms, built from the elementwise functions --------------------------------------


def wrap_angle(angle):
    """Wrap angles (rad, float or ndarray) to the interval [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def skew(a: np.ndarray) -> np.ndarray:
    """Return the skew-symmetric 3x3 matrix S(a) with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def R_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Return the 3x3 body-to-NED rotation for ZYX Euler angles (rad): p_ned_dot = R v_body."""
    return np.array(rotation(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                             math.sin(psi), math.cos(psi))).reshape(3, 3)


def _t_entries(f: Frame) -> tuple:
    """Return the rows of T for the frame ``f``."""
    return ((1.0, f.T01, f.T02), (0.0, f.cphi, -f.sphi), (0.0, f.T21, f.T22))


def T_zyx(phi: float, theta: float) -> np.ndarray:
    """Return the 3x3 T: ``[phi_dot, theta_dot, psi_dot] = T [p, q, r]``, singular at +-pi/2."""
    return np.array(_t_entries(frame(phi, theta, 0.0)))


def J(eta: np.ndarray) -> np.ndarray:
    """Return the 6x6 blockdiag(R, T) with ``eta_dot = J nu``."""
    f = frame(float(eta[3]), float(eta[4]), float(eta[5]))
    out = np.zeros((6, 6))
    out[:3, :3] = np.reshape(f[:9], (3, 3))
    out[3:, 3:] = _t_entries(f)
    return out


def J_dot(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Return the 6x6 time derivative of J along eta_dot = J nu: eta_ddot = J_dot nu + J nu_dot."""
    f = frame(float(eta[3]), float(eta[4]), float(eta[5]))
    nu = np.asarray(nu, dtype=float).tolist()
    return np.array([j_dot_times(f, nu, e) for e in np.eye(6).tolist()]).T


def eta_rates(eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray):
    """Return ``eta_dot = J nu`` and ``eta_ddot = J_dot nu + J nu_dot``, each (6,)."""
    f = frame(float(eta[3]), float(eta[4]), float(eta[5]))
    nu = np.asarray(nu, dtype=float).tolist()
    jd = j_dot_times(f, nu, nu)
    acc = j_times(f, np.asarray(nu_dot, dtype=float).tolist())
    return np.array(j_times(f, nu)), np.array([a + b for a, b in zip(jd, acc)])


def eta_dot_to_nu(eta: np.ndarray, eta_dot: np.ndarray, eta_ddot: np.ndarray):
    """Return ``nu`` and ``nu_dot`` (each (6,)) from earth-fixed rates: `eta_rates` inverted."""
    f = frame(float(eta[3]), float(eta[4]), float(eta[5]))
    nu = j_inv_times(f, np.asarray(eta_dot, dtype=float).tolist())
    jd = j_dot_times(f, nu, nu)
    a = np.asarray(eta_ddot, dtype=float).tolist()
    return np.array(nu), np.array(j_inv_times(f, [a[i] - jd[i] for i in range(6)]))


def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """Convert ZYX Euler angles (rad) to a unit quaternion ``[x, y, z, w]`` with ``w >= 0``."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    q = np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                  cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])
    return -q if q[3] < 0.0 else q


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """
    Convert a quaternion ``[x, y, z, w]`` to ZYX Euler angles ``[phi, theta, psi]`` (rad).

    The quaternion is normalised first (a zero or non-finite one raises); theta is in
    [-pi/2, pi/2].
    """
    x, y, z, w = (float(c) for c in q)
    return np.array(quat_angles(x, y, z, w, q))


def quat_angles(x: float, y: float, z: float, w: float, q=None) -> tuple:
    """Return `quat_to_euler` of the floats ``x, y, z, w`` as a tuple; ``q`` names them."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-12:
        raise KinematicsError(f'quaternion {list(q if q is not None else (x, y, z, w))} is '
                              'zero or not finite')
    x, y, z, w = x / n, y / n, z / n, w / n
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def gravity_body(phi, theta):
    """
    Return the body-frame gravity direction ``R^T e_z = [-sth, cth sphi, cth cphi]`` (..., 3).

    ``phi``, ``theta`` (rad): floats or arrays of one shape; components on the last axis.
    """
    ct = np.cos(theta)
    return np.stack([-np.sin(theta), ct * np.sin(phi), ct * np.cos(phi)], axis=-1)


def specific_force(eta, nu, nu_dot, g: float = 9.81):
    """
    Return what an accelerometer at the body origin measures, in the body frame.

    ``f = v_dot + omega x v - g R^T e_z``: the body-frame inertial acceleration of the origin
    minus gravity (NED, down positive). At rest and level, ``f = [0, 0, -g]``. The controller's
    IMU source inverts this equation (`linear_acceleration_from_imu`).  ``eta, nu, nu_dot``
    are (..., 6), leading axes a batch; ``g`` and the result (..., 3) are in m/s^2.
    """
    eta, nu, nu_dot = np.asarray(eta), np.asarray(nu), np.asarray(nu_dot)
    return (nu_dot[..., :3] + np.cross(nu[..., 3:], nu[..., :3])
            - g * gravity_body(eta[..., 3], eta[..., 4]))


def linear_acceleration_from_imu(eta, nu, f, g: float = 9.81):
    """
    Invert `specific_force`: ``v_dot = f + g R^T e_z - omega x v`` (m/s^2, shape (..., 3)).

    ``eta, nu`` (..., 6) are the measured pose (its attitude removes gravity) and body
    velocity; ``f`` (..., 3) the measured specific force, m/s^2.
    """
    eta, nu, f = np.asarray(eta), np.asarray(nu), np.asarray(f)
    return (f + g * gravity_body(eta[..., 3], eta[..., 4])
            - np.cross(nu[..., 3:], nu[..., :3]))
