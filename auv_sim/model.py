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
The plant's equations of motion, each written once, on named components.

The model is that of `auv_sim.vehicle` (Fossen 2021, ch. 10):

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta)
        = tau + tau_dist,   nu_r = nu - [R^T v_c, 0, 0, 0].

Every function here works on the components of one vehicle, floats, and returns tuples.  The
same source runs as plain Python (`Coefficients` holds a vehicle's matrices as 36 row-major
floats each) and compiled by numba (`auv_sim.fast`: there the coefficients are `Model`, views
of one packed row of `packed`, and a batch loops over its vehicles, one packed row each), so
the single vehicle (`auv_sim.simulator.Plant`) and the batch (`auv_sim.batch.BatchPlant`)
run the same code.  A singular attitude (``|cos theta| < COS_THETA_MIN``) makes the
derivative NaN; the callers raise the `KinematicsError` (`step_error`).

`auv_sim.vehicle.dynamics` is the independent matrix-form reference the tests compare this
module against; the plant never runs it.
"""

import math
from typing import NamedTuple, Optional, Sequence

from auv_sim.integrators import rk4
from auv_sim.kinematics import frame_of, j_times, KinematicsError, singular, singular_error
import numpy as np

__all__ = ['Coefficients', 'Model', 'PACKED', 'coriolis', 'damping', 'derivative', 'mat6',
           'model_of', 'packed', 'restoring', 'restoring_coefficients', 'step_error']


def mat6(K: Sequence, x: Sequence) -> tuple:
    """Return ``K x`` for a 6x6 ``K`` given as 36 row-major entries."""
    (k00, k01, k02, k03, k04, k05, k10, k11, k12, k13, k14, k15, k20, k21, k22, k23, k24, k25,
     k30, k31, k32, k33, k34, k35, k40, k41, k42, k43, k44, k45, k50, k51, k52, k53, k54,
     k55) = K
    x0, x1, x2, x3, x4, x5 = x
    return (k00 * x0 + k01 * x1 + k02 * x2 + k03 * x3 + k04 * x4 + k05 * x5,
            k10 * x0 + k11 * x1 + k12 * x2 + k13 * x3 + k14 * x4 + k15 * x5,
            k20 * x0 + k21 * x1 + k22 * x2 + k23 * x3 + k24 * x4 + k25 * x5,
            k30 * x0 + k31 * x1 + k32 * x2 + k33 * x3 + k34 * x4 + k35 * x5,
            k40 * x0 + k41 * x1 + k42 * x2 + k43 * x3 + k44 * x4 + k45 * x5,
            k50 * x0 + k51 * x1 + k52 * x2 + k53 * x3 + k54 * x4 + k55 * x5)


def coriolis(a: Sequence, nu: Sequence) -> tuple:
    """
    Return ``C(nu) nu`` for the Coriolis matrix of a symmetric mass matrix M (N, N m).

    ``C(nu) = [[0, -S(a1)], [-S(a1), -S(a2)]]`` with ``[a1; a2] = M nu`` (Fossen 2021,
    eq. 3.46), so ``nu^T C(nu) nu = 0``.  Used for the rigid body (M_RB) and the added
    mass (M_A, on the relative velocity); ``a = M nu``, ``nu`` in m/s and rad/s.
    """
    a1, a2, a3, b1, b2, b3 = a
    u, v, w, p, q, r = nu
    return (q * a3 - r * a2, r * a1 - p * a3, p * a2 - q * a1,
            v * a3 - w * a2 + q * b3 - r * b2, w * a1 - u * a3 + r * b1 - p * b3,
            u * a2 - v * a1 + p * b2 - q * b1)


def restoring(g: Sequence, f) -> tuple:
    """
    Return the restoring forces g(eta) (Fossen 2021, eq. 4.6), N and N m.

    ``g`` is `restoring_coefficients`, ``(W - B, x_G W - x_B B, y_G W - y_B B,
    z_G W - z_B B)``, times the last row of R in the Frame ``f``, ``(-sin theta, cos theta
    sin phi, cos theta cos phi)``.
    """
    gw, gx, gy, gz = g
    sth, cs, cc = f.sth, f.R21, f.R22
    return (gw * sth, -(gw * cs), -(gw * cc), gz * cs - gy * cc, gz * sth + gx * cc,
            -(gx * cs + gy * sth))


def damping(c: 'Coefficients', nu_r: Sequence) -> tuple:
    """Return ``F_h = -D_L nu_r + Q (|nu_r| nu_r) + u_r (L nu_r)``, nu_r relative to the water."""
    u, v, w, p, q, r = nu_r
    q0, q1, q2, q3, q4, q5 = mat6(c.Q, (abs(u) * u, abs(v) * v, abs(w) * w, abs(p) * p,
                                        abs(q) * q, abs(r) * r))
    l0, l1, l2, l3, l4, l5 = mat6(c.L, nu_r)
    d0, d1, d2, d3, d4, d5 = c.neg_D_L
    return (d0 * u + q0 + u * l0, d1 * v + q1 + u * l1, d2 * w + q2 + u * l2,
            d3 * p + q3 + u * l3, d4 * q + q4 + u * l4, d5 * r + q5 + u * l5)


class Model(NamedTuple):
    """
    The constant coefficients `derivative` reads, by name: one vehicle's.

    ``M`` (= M_RB + M_A), ``M_RB``, ``M_A``, ``M_inv``, ``Q``, ``L`` hold 36 row-major
    entries each (`auv_sim.vehicle.Vehicle`), ``neg_D_L`` 6 (minus the linear damping).
    `Coefficients` has the same fields as tuples of floats; `model_of` makes one of views
    into a packed row.
    """

    M: Sequence
    M_RB: Sequence
    M_A: Sequence
    M_inv: Sequence
    Q: Sequence
    L: Sequence
    neg_D_L: Sequence


#: Entries of one vehicle's packed row (`packed`): the six matrices of `Model`, then neg_D_L.
PACKED = 6 * 36 + 6


def packed(vehicle) -> np.ndarray:
    """
    Return the `Model` of a Vehicle, (222,), or of a VehicleBatch, (N, 222), packed in rows.

    The rows are C-contiguous: M, M_RB, M_A, M_inv, Q, L (36 entries each), neg_D_L (6).
    """
    M_RB, M_A = (np.asarray(K, dtype=float) for K in (vehicle.M_RB, vehicle.M_A))
    lead = M_RB.shape[:-2]
    mats = [K.reshape(lead + (36,)) for K in (M_RB + M_A, M_RB, M_A)]
    mats += [np.asarray(K, dtype=float).reshape(lead + (36,))
             for K in (vehicle.M_inv, vehicle.Q, vehicle.L)]
    mats.append(-np.asarray(vehicle.D_L, dtype=float).reshape(lead + (6,)))
    return np.ascontiguousarray(np.concatenate(mats, axis=-1))


def model_of(K) -> Model:
    """Return the `Model` of one packed row ``K`` (`packed`): views, no copy."""
    return Model(K[0:36], K[36:72], K[72:108], K[108:144], K[144:180], K[180:216],
                 K[216:222])


def restoring_coefficients(W, B, r_G, r_B) -> tuple:
    """
    Return ``(W - B, x_G W - x_B B, y_G W - y_B B, z_G W - z_B B)`` for `restoring`.

    ``W``, ``B`` (N): floats, or rows (N,) with ``r_G``, ``r_B`` of shape (N, 3) (m).
    """
    (xg, yg, zg), (xb, yb, zb) = (np.asarray(a, dtype=float).T for a in (r_G, r_B))
    return (W - B, xg * W - xb * B, yg * W - yb * B, zg * W - zb * B)


class Coefficients:
    """
    The constant coefficients of one Vehicle, as floats (the fields of `Model`).

    ``packed`` is the same as one row for `auv_sim.fast`; ``g_nominal`` the restoring
    coefficients at the vehicle's W and B.
    """

    def __init__(self, vehicle):
        self.name = vehicle.name
        self.packed = packed(vehicle)
        row = self.packed.tolist()
        for name, value in zip(Model._fields, model_of(row)):
            setattr(self, name, tuple(value))
        self._W, self._B = vehicle.W, vehicle.B
        self._rG, self._rB = vehicle.r_G, vehicle.r_B
        self.g_nominal = self.restoring_coefficients()

    def restoring_coefficients(self, W=None, B=None) -> tuple:
        """Return `restoring_coefficients` as floats; ``W``, ``B`` (N) override the vehicle's."""
        W = self._W if W is None else W
        B = self._B if B is None else B
        return tuple(float(g) for g in restoring_coefficients(W, B, self._rG, self._rB))


def derivative(t: float, x: Sequence, c: Model, tau: Sequence, g: Sequence,
               v_c: Optional[Sequence] = None) -> tuple:
    """
    Return the 12 components of ``[eta_dot, nu_dot]`` at ``x = [eta, nu]``, the RK4 right side.

    ``t`` is unused (the model is autonomous; the signature is that of
    `auv_sim.integrators.rk4`); ``c`` the coefficients (`Coefficients` or `Model`); ``tau``
    is the body wrench, applied plus disturbance (N, N m), ``g`` the restoring coefficients
    (`restoring_coefficients`), ``v_c`` the NED ocean current (m/s) or None.  At a singular
    attitude every component is NaN.
    """
    _, _, _, phi, th, psi, u, v, w, p, q, r = x
    sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    if singular(cth):
        cth = math.nan  # propagates to every component
    f = frame_of(sphi, cphi, sth, cth, math.sin(psi), math.cos(psi))
    nu = (u, v, w, p, q, r)
    if v_c is None:
        # C_RB(nu) nu + C_A(nu) nu = C_(M_RB + M_A)(nu) nu: the Coriolis vector is linear in M
        nu_r = nu
        k0, k1, k2, k3, k4, k5 = coriolis(mat6(c.M, nu), nu)
    else:
        R00, R01, R02, R10, R11, R12, R20, R21, R22 = f[:9]
        c0, c1, c2 = v_c
        vb0, vb1, vb2 = (R00 * c0 + R10 * c1 + R20 * c2, R01 * c0 + R11 * c1 + R21 * c2,
                         R02 * c0 + R12 * c1 + R22 * c2)  # the current in the body, R^T v_c
        nu_r = (u - vb0, v - vb1, w - vb2, p, q, r)
        nu_c_dot = (r * vb1 - q * vb2, p * vb2 - r * vb0, q * vb0 - p * vb1, 0.0, 0.0, 0.0)
        b0, b1, b2, b3, b4, b5 = coriolis(mat6(c.M_RB, nu), nu)
        a0, a1, a2, a3, a4, a5 = coriolis(mat6(c.M_A, nu_r), nu_r)
        e0, e1, e2, e3, e4, e5 = mat6(c.M_A, nu_c_dot)
        k0, k1, k2, k3, k4, k5 = (b0 + a0 - e0, b1 + a1 - e1, b2 + a2 - e2, b3 + a3 - e3,
                                  b4 + a4 - e4, b5 + a5 - e5)
    t0, t1, t2, t3, t4, t5 = tau
    g0, g1, g2, g3, g4, g5 = restoring(g, f)
    h0, h1, h2, h3, h4, h5 = damping(c, nu_r)
    return j_times(f, nu) + mat6(c.M_inv, (t0 - k0 - g0 + h0, t1 - k1 - g1 + h1,
                                           t2 - k2 - g2 + h2, t3 - k3 - g3 + h3,
                                           t4 - k4 - g4 + h4, t5 - k5 - g5 + h5))


def step_error(x, K, tau, g, v_c, h: float, substeps: int,
               where: str = '') -> Optional[KinematicsError]:
    """
    Return the `KinematicsError` one vehicle's RK4 step meets, or None if it meets none.

    The step (``substeps`` of ``h``; ``substeps = 0``: the derivative at ``x`` alone) runs
    again as plain Python (``x`` (12,), ``K`` (222,) its `packed` row, ``tau`` (6,), ``g``
    (4,), ``v_c`` (3,) or None), checking the attitude of every stage; ``where`` ends the
    message (which vehicle).  The model itself only gives NaN there (`derivative`).
    """
    def checked(t, xs, *args):
        if singular(math.cos(xs[4])):
            raise singular_error(xs[4], where)
        return derivative(t, xs, *args)

    args = (model_of(np.asarray(K, dtype=float).tolist()), list(tau), list(g),
            None if v_c is None else list(v_c))
    try:
        if substeps:
            rk4(checked, 0.0, list(x), h, substeps, *args)
        else:
            checked(0.0, list(x), *args)
    except KinematicsError as err:
        return err
    return None
