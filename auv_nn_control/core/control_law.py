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
The control laws (paper eq. 15 and the comparison laws), each equation written once.

All three laws share the earth-fixed formulation of docs/design.md section 2::

    q_dot  = J(eta) nu,   q_ddot = J_dot(eta, nu) nu + J(eta) nu_dot      (measured)
    e = q - q_d (angles wrapped),   e_dot = q_dot - q_dot_d,   s = e_dot + Lambda e
    u_ff = M_RB (q_ddot_d - Lambda e_dot),   u_pd = -K_PD s

    pd:    u = u_ff + u_pd
    smc:   u = u_ff + u_pd - K_rb sat(s / Phi)            (paper's comparison law)
    lpnn:  u = u_ff + u_pd - W_hat^T phi(q, q_dot, q_ddot) (eq. 15), W_hat adapted (eq. 17)

``u`` is a generalised force in eta coordinates; the body wrench is ``tau = J^T u``, then the
actuation mask and the wrench limits apply.  With the mask B the force that acts in eta
coordinates is ``P u``, ``P = J^-T B J^T``; masked adaptation (design section 2.1) adapts on
``P^T s = J B J^-1 s`` (`adaptation_error`).

Each equation is written once, elementwise: the functions take the six components of a
vector either as Python floats (one vehicle: small numpy operations cost more than the
arithmetic) or as rows of shape (N,) (N runs with different gains), and the same lines run
for both (`StepCore`, the step of `auv_nn_control.core.controllers.Controller` and
`auv_nn_control.core.batch.BatchController`).  J, J_dot and J^T are written component-wise; the
results equal the matrix form (`auv_sim.kinematics.J`, ``J_dot``) to rounding.
"""

from dataclasses import dataclass
import math
from operator import add, mul, sub
from typing import NamedTuple, Optional

from auv_nn_control.core.basis import BasisBuffer
from auv_sim.kinematics import (
    Frame, frame, frame_rows, j_dot_times, j_inv_times, j_t_times, j_times)
import numpy as np

__all__ = ['Acted', 'ControlOutput', 'Gains', 'StepCore', 'actuate', 'adaptation_error',
           'desired_to_body', 'desired_to_earth', 'nn_term', 'sliding_term', 'track']


@dataclass
class ControlOutput:
    """
    One controller step, every part of the law (all shape (6,) unless noted).

    ``tau`` is the body wrench after mask and limits; ``tau_cmd`` before the limits.
    ``u_ff``, ``u_pd`` and ``u_nn`` are earth-fixed generalised forces (``u_nn`` holds the
    sliding-mode term for smc, zero for pd).  ``f_hat = W_hat^T phi`` for lpnn.
    """

    tau: np.ndarray
    tau_cmd: np.ndarray
    u_ff: np.ndarray
    u_pd: np.ndarray
    u_nn: np.ndarray
    e: np.ndarray
    s: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    saturated: bool
    adapted: bool
    weight_norms: np.ndarray


_PI = math.pi
_TWO_PI = 2.0 * math.pi


def _comp(a) -> list:
    """Return the components of a 6-vector (floats) or of rows ``(6, N)`` (a list of rows)."""
    a = a if type(a) is np.ndarray else np.asarray(a, dtype=float)
    return a.tolist() if a.ndim == 1 else list(a)


def _clip(x, lim):
    """Return ``x`` clipped to ``[-lim, lim]`` (a float or a row; NaN stays NaN)."""
    if type(x) is float:
        return lim if x > lim else (-lim if x < -lim else x)
    return np.clip(x, -lim, lim)


def _sat(x, b):
    """Return ``sat(x / b)``, ``sign(x)`` where ``b = 0`` (a float or a row)."""
    if type(x) is float:
        x = x / b if b > 0.0 else (1.0 if x > 0.0 else (-1.0 if x < 0.0 else x))
        return min(max(x, -1.0), 1.0)
    return np.clip(np.where(b > 0.0, x / np.where(b > 0.0, b, 1.0), np.sign(x)), -1.0, 1.0)


def _frame(phi, theta, psi) -> Frame:
    """
    Return the entries of J(eta) at one attitude (floats) or at N attitudes (rows).

    `auv_sim.kinematics.frame` or `auv_sim.kinematics.frame_rows`; a singular attitude raises
    `KinematicsError` (naming the run for rows).
    """
    if type(phi) is float:
        return frame(phi, theta, psi)
    return frame_rows(phi, theta, psi, what='run')


def _earth(f: Frame, nu: list, nu_dot: list) -> tuple:
    """Return ``(q_dot, q_ddot)`` = ``(J nu, J_dot nu + J nu_dot)`` as lists."""
    q_dot = list(j_times(f, nu))
    jd = j_dot_times(f, nu, nu)
    return q_dot, list(map(add, jd, j_times(f, nu_dot)))


def desired_to_body(eta_d: np.ndarray, eta_dot_d: np.ndarray, eta_ddot_d: np.ndarray):
    """
    Return (nu_d, nu_dot_d), the body-frame form of an earth-fixed desired motion.

    Shapes (6,) for one motion, or rows (6, N) for N.
    """
    eta = _comp(eta_d)
    f = _frame(eta[3], eta[4], eta[5])
    nu = j_inv_times(f, _comp(eta_dot_d))
    jd = j_dot_times(f, nu, nu)   # eta_ddot = J_dot nu + J nu_dot
    a = _comp(eta_ddot_d)
    nu_dot = j_inv_times(f, [a[i] - jd[i] for i in range(6)])
    return np.array(nu), np.array(nu_dot)


def desired_to_earth(eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray):
    """Return (q_dot_d, q_ddot_d) from the body-frame form (shapes (6,) or rows (6, N))."""
    eta = _comp(eta_d)
    q_dot, q_ddot = _earth(_frame(eta[3], eta[4], eta[5]), _comp(nu_d), _comp(nu_dot_d))
    return np.array(q_dot), np.array(q_ddot)


class Gains(NamedTuple):
    """
    The constants of a step, unpacked: per DOF a tuple of 6 floats, or 6 rows of N runs.

    ``dbp`` is None (no depth-by-pitch loop) or ``(kp, kd, pitch_max, on)``, ``on`` True or,
    for a batch mixing runs with and without the loop, a boolean row.  ``adapt_mask`` is None
    (adaptation on s) or the body mask B of `adaptation_error` (all ones for the runs of a
    batch that adapt on s).
    """

    lam: tuple
    m_rb: tuple
    neg_k_pd: tuple
    neg_k_rb: tuple
    boundary: tuple
    mask: tuple
    tau_max: tuple
    dt_max: float
    dbp: Optional[tuple]
    adapt_mask: Optional[tuple] = None


def track(g: Gains, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d=None) -> tuple:
    """
    Return the earth-fixed tracking terms of one step (floats or rows, see module docstring).

    The depth-by-pitch outer loop (``g.dbp``) replaces the desired pitch: an underactuated
    vehicle reaches depth by pitching while it moves forward; NED z points down, so a vehicle
    too deep (e_z > 0) pitches up.

    ``earth_d``, when not None, is the lists ``(q_dot_d, q_ddot_d)`` of
    `desired_to_earth` (eta_d, nu_d, nu_dot_d), converted by the caller (then ``nu_d`` and
    ``nu_dot_d`` are not read); the depth-by-pitch loop changes them.

    Returns
    -------
    tuple
        ``(f, e, s, u_ff, u_pd, q_dot, q_ddot)``: the frame of `_frame` at ``eta`` and lists
        of 6 components; ``u_ff = M_RB (q_ddot_d - Lambda e_dot)``, ``u_pd = -K_PD s``.

    """
    f = _frame(eta[3], eta[4], eta[5])
    q_dot, q_ddot = _earth(f, nu, nu_dot)
    q_dot_d, q_ddot_d = earth_d if earth_d is not None else _earth(
        _frame(eta_d[3], eta_d[4], eta_d[5]), nu_d, nu_dot_d)
    if g.dbp is not None:
        kp, kd, lim, on = g.dbp
        theta_d = _clip(kp * (eta[2] - eta_d[2]) + kd * (q_dot[2] - q_dot_d[2]), lim)
        if on is True:
            eta_d[4], q_dot_d[4], q_ddot_d[4] = theta_d, 0.0, 0.0
        else:
            eta_d[4] = np.where(on, theta_d, eta_d[4])
            q_dot_d[4] = np.where(on, 0.0, q_dot_d[4])
            q_ddot_d[4] = np.where(on, 0.0, q_ddot_d[4])
    lam = g.lam
    e = list(map(sub, eta, eta_d))
    for i in (3, 4, 5):
        e[i] = (e[i] + _PI) % _TWO_PI - _PI  # auv_sim.kinematics.wrap_angle
    e_dot = list(map(sub, q_dot, q_dot_d))
    s = list(map(add, e_dot, map(mul, lam, e)))
    u_ff = list(map(mul, g.m_rb, map(sub, q_ddot_d, map(mul, lam, e_dot))))
    u_pd = list(map(mul, g.neg_k_pd, s))
    return f, e, s, u_ff, u_pd, q_dot, q_ddot


def actuate(g: Gains, f: tuple, u: list) -> tuple:
    """
    Return ``(tau_cmd, tau, saturated)``: ``tau_cmd = mask * J^T u``, ``tau`` clipped.

    ``saturated`` is True (per run for rows) when a DOF exceeds its limit.
    """
    tau_cmd = list(map(mul, j_t_times(f, u), g.mask))
    saturated = False
    for a, lim in zip(tau_cmd, g.tau_max):
        saturated = saturated | (a > lim) | (a < -lim)
    tau = list(map(_clip, tau_cmd, g.tau_max))
    return tau_cmd, tau, saturated


def adaptation_error(g: Gains, f: Frame, s: list) -> list:
    """
    Return the error the weights adapt on: ``s``, or ``P^T s = J B J^-1 s`` when masked.

    s in body axes (``J^-1 s``), the actuated components kept (``B = g.adapt_mask``), mapped
    back to eta coordinates (J): the gradient of ``s^T P W~^T phi`` (docs/design.md section 2.1).
    """
    if g.adapt_mask is None:
        return s
    return j_times(f, list(map(mul, g.adapt_mask, j_inv_times(f, s))))


def sliding_term(g: Gains, s: list) -> list:
    """Return ``-K_rb sat(s / Phi)`` (Phi = 0 gives ``sign(s)``), floats or rows."""
    return [k * _sat(x, b) for k, b, x in zip(g.neg_k_rb, g.boundary, s)]


def nn_term(basis: BasisBuffer, W: np.ndarray, f: Frame, q_dot: list, q_ddot: list) -> np.ndarray:
    """
    Return ``-W_hat^T phi`` with ``phi`` filled by `auv_nn_control.core.basis.BasisBuffer`.

    Parameters
    ----------
    basis : BasisBuffer
        The basis buffer, phi (68,) or (N, 68), filled in place.
    W : ndarray, shape (68, 6) or (N, 68, 6)
        The weights.
    f : Frame
        The frame of q (`_frame`): its sines and cosines of roll and pitch are G.
    q_dot, q_ddot : list
        Earth-fixed velocity and acceleration: 6 floats, or 6 rows (N,).

    Returns
    -------
    ndarray, shape (6,) or rows (6, N)

    """
    phi = basis.fill_parts(q_dot, q_ddot, (f.sphi, f.sth, f.cphi, f.cth))
    if phi.ndim == 1:
        return -(phi @ W)
    return -(phi[:, None, :] @ W)[:, 0, :].T


class Acted(NamedTuple):
    """
    A step's output before adaptation (`StepCore._act`): the lists of `track`, `actuate`.

    ``tau_values`` is ``tau`` as the list of its components (floats, or rows for a batch).
    """

    tau: np.ndarray
    tau_cmd: list
    u_ff: list
    u_pd: list
    u_x: np.ndarray
    e: list
    s: list
    q_dot: list
    q_ddot: list
    saturated: object
    f: Frame
    dt: Optional[float]
    tau_values: list


class StepCore:
    """
    The step every controller runs, one vehicle or a batch alike.

    Used by `Controller` and `auv_nn_control.core.batch.BatchController`.

    A subclass provides ``_g`` (`Gains`), ``_idle`` (the ``adapted`` value of a step without
    adaptation), `extra_term` and `post_step`.  A step is `_act` (the wrench) then `_learn`
    (the adaptation and the whole output), with no other step between them: a caller may send
    the wrench before the adaptation.
    """

    def _step(self, dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d=None) -> ControlOutput:
        return self._learn(self._act(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d))

    def _act(self, dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d=None) -> Acted:
        g = self._g
        body_d = (_comp(nu_d), _comp(nu_dot_d), None) if earth_d is None else (
            None, None, [_comp(earth_d[0]), _comp(earth_d[1])])
        f, e, s, u_ff, u_pd, q_dot, q_ddot = track(
            g, _comp(eta), _comp(nu), _comp(nu_dot), _comp(eta_d), *body_d)
        u_x = self.extra_term(f, q_dot, q_ddot, s)
        ux = _comp(u_x)
        tau_cmd, tau, saturated = actuate(g, f, list(map(add, map(add, u_ff, u_pd), ux)))
        return Acted(np.array(tau), tau_cmd, u_ff, u_pd, u_x, e, s, q_dot, q_ddot, saturated,
                     f, dt, tau)

    def _learn(self, a: Acted) -> ControlOutput:
        g, dt = self._g, a.dt
        ok = dt is not None and (0.0 < dt) & (dt <= g.dt_max)
        s = np.array(a.s)
        if ok is True or (ok is not False and ok.any()):
            s_w = s if g.adapt_mask is None else np.array(adaptation_error(g, a.f, a.s))
            adapted = self.post_step(s_w, dt, a.saturated, ok)
        else:
            adapted = self._idle
        self.steps += 1
        # positional, in the order of the fields
        return ControlOutput(a.tau, np.array(a.tau_cmd), np.array(a.u_ff), np.array(a.u_pd),
                             a.u_x, np.array(a.e), s, np.array(a.q_dot), np.array(a.q_ddot),
                             a.saturated, adapted, self.weight_norms)
