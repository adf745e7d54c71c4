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
The fast path of the single-vehicle plant: `auv_sim.vehicle.dynamics` over Python floats.

`auv_sim.vehicle.dynamics` (with `auv_sim.integrators.rk4_step`) stays the readable
reference.  A step of one vehicle is dominated by the overhead of many small numpy
operations, so this module evaluates the same model component-wise with Python floats and
``math``.  The vehicle's constant matrices (M_RB, M_A, M_inv, D_L, Q, L) are specialised
into the source of two functions, the derivative and a whole RK4 step, when a
`FastDynamics` is built: each matrix entry becomes a float literal and entries that are
exactly zero are left out.  This is exact (a product with an exact zero adds nothing) and
general: any matrix, dense or sparse, gives a correct function; sparse ones give a faster
one.  The generated source is kept in ``FastDynamics.source`` for inspection (the same
technique `dataclasses` uses for ``__init__``).

The results equal the reference to rounding (the terms are summed in the reference's order
but numpy's matrix products may round differently); ``test/unit/test_fast_dynamics.py``
checks 1e-12 relative with current, disturbance wrench and W/B overrides.
"""

import math
from typing import Mapping, Optional, Sequence, Tuple

from auv_sim import kinematics
from auv_sim.kinematics import T_zyx
from auv_sim.vehicle import Vehicle
import numpy as np

__all__ = ['FastDynamics']

_STATE = ('X', 'Y', 'Z', 'phi', 'th', 'psi', 'u', 'v', 'w', 'p', 'q', 'r')
_FORCE = ('F0', 'F1', 'F2', 'F3', 'F4', 'F5')
_RESTORING = ('gw', 'gx', 'gy', 'gz')
_CURRENT = ('c0', 'c1', 'c2')


def _lit(c: float) -> str:
    if not math.isfinite(c):
        raise ValueError(f'FastDynamics: model constant {c!r} is not finite')
    return repr(float(c))


def _dot(row: Sequence[float], names: Sequence[str]) -> str:
    """Return the source of ``row . names`` without the exactly-zero terms."""
    terms = []
    for c, n in zip(row, names):
        if c == 0.0:
            continue
        terms.append(n if c == 1.0 else f'{_lit(c)} * {n}')
    return ' + '.join(terms) if terms else '0.0'


def _coriolis(a: str, b: str, nu: Sequence[str]) -> list:
    """Return the source of C(nu) nu given the names of ``M nu`` (Fossen eq. 3.46)."""
    u, v, w, p, q, r = nu
    a1, a2, a3 = (f'{a}{i}' for i in range(3))
    b1, b2, b3 = (f'{b}{i}' for i in range(3))
    return [
        f'{q} * {a3} - {r} * {a2}',
        f'{r} * {a1} - {p} * {a3}',
        f'{p} * {a2} - {q} * {a1}',
        f'{v} * {a3} - {w} * {a2} + {q} * {b3} - {r} * {b2}',
        f'{w} * {a1} - {u} * {a3} + {r} * {b1} - {p} * {b3}',
        f'{u} * {a2} - {v} * {a1} + {p} * {b2} - {q} * {b1}',
    ]


def _derivative_source(vehicle: Vehicle, name: str, current: bool) -> str:
    """Return the source of the derivative function, with or without an ocean current."""
    M_RB, M_A, M_inv = (np.asarray(m, dtype=float).tolist()
                        for m in (vehicle.M_RB, vehicle.M_A, vehicle.M_inv))
    D_L = np.asarray(vehicle.D_L, dtype=float).tolist()
    Q, L = (np.asarray(m, dtype=float).tolist() for m in (vehicle.Q, vehicle.L))
    nu = _STATE[6:]
    nu_r = ('ur', 'vr', 'wr', 'p', 'q', 'r') if current else nu
    args = _STATE + _FORCE + _RESTORING + (_CURRENT if current else ())
    lim = _lit(kinematics._COS_THETA_MIN)
    s = [f'def {name}({", ".join(args)}):']
    s += [
        '    sphi = sin(phi)', '    cphi = cos(phi)', '    sth = sin(th)', '    cth = cos(th)',
        '    spsi = sin(psi)', '    cpsi = cos(psi)',
        f'    if -{lim} < cth < {lim}:', '        T_zyx(phi, th)',
        # R_zyx, term for term as in auv_sim.kinematics.
        '    R00 = cpsi * cth', '    R01 = -spsi * cphi + cpsi * sth * sphi',
        '    R02 = spsi * sphi + cpsi * cphi * sth', '    R10 = spsi * cth',
        '    R11 = cpsi * cphi + sphi * sth * spsi', '    R12 = -cpsi * sphi + sth * spsi * cphi',
        '    R20 = -sth', '    R21 = cth * sphi', '    R22 = cth * cphi',
        '    tth = sth / cth',
        # restoring forces g(eta), as in auv_sim.vehicle.restoring
        '    g0 = gw * sth', '    g1 = -gw * cth * sphi', '    g2 = -gw * cth * cphi',
        '    g3 = -gy * cth * cphi + gz * cth * sphi', '    g4 = gz * sth + gx * cth * cphi',
        '    g5 = -gx * cth * sphi - gy * sth',
    ]
    for i in range(3):
        s.append(f'    a{i} = {_dot(M_RB[i], nu)}')
        s.append(f'    b{i} = {_dot(M_RB[i + 3], nu)}')
    for i, c in enumerate(_coriolis('a', 'b', nu)):
        s.append(f'    h{i} = F{i} - ({c}) - g{i}')
    if current:
        s += [
            '    vc0 = R00 * c0 + R10 * c1 + R20 * c2',
            '    vc1 = R01 * c0 + R11 * c1 + R21 * c2',
            '    vc2 = R02 * c0 + R12 * c1 + R22 * c2',
            '    ur = u - vc0', '    vr = v - vc1', '    wr = w - vc2',
            '    n0 = r * vc1 - q * vc2', '    n1 = p * vc2 - r * vc0',
            '    n2 = q * vc0 - p * vc1',
        ]
        for i in range(6):
            expr = _dot(M_A[i][:3], ('n0', 'n1', 'n2'))
            if expr != '0.0':
                s.append(f'    h{i} = h{i} + ({expr})')
    for i in range(3):
        s.append(f'    aa{i} = {_dot(M_A[i], nu_r)}')
        s.append(f'    ba{i} = {_dot(M_A[i + 3], nu_r)}')
    used = [j for j in range(6) if any(Q[i][j] != 0.0 for i in range(6))]
    for j in used:
        n = nu_r[j]
        s.append(f'    s{j} = ({n} if {n} >= 0.0 else -{n}) * {n}')  # |n| n, no call
    sq = [f's{j}' if j in used else '0.0' for j in range(6)]
    for i, c in enumerate(_coriolis('aa', 'ba', nu_r)):
        terms = [f'({c})']
        hydro = []
        if D_L[i] != 0.0:
            hydro.append(f'{_lit(-D_L[i])} * {nu_r[i]}')
        if any(Q[i]):
            hydro.append(f'({_dot(Q[i], sq)})')
        if any(L[i]):
            hydro.append(f'{nu_r[0]} * ({_dot(L[i], nu_r)})')
        hyd = ' + '.join(hydro) if hydro else '0.0'
        s.append(f'    h{i} = h{i} - {terms[0]} + ({hyd})')
    hs = [f'h{i}' for i in range(6)]
    s += [
        '    return (R00 * u + R01 * v + R02 * w, R10 * u + R11 * v + R12 * w,',
        '            R20 * u + R21 * v + R22 * w,',
        '            p + (sphi * tth) * q + (cphi * tth) * r, cphi * q - sphi * r,',
        '            (sphi / cth) * q + (cphi / cth) * r,',
    ]
    rows = [_dot(M_inv[i], hs) for i in range(6)]
    s.append('            ' + ',\n            '.join(rows) + ')')
    return '\n'.join(s) + '\n'


def _rk4_source(name: str, f: str, current: bool) -> str:
    """Return the source of one RK4 step of ``n`` sub-steps of ``h``, held input."""
    x = ', '.join(_STATE)
    extra = list(_FORCE + _RESTORING + (_CURRENT if current else ()))
    s = [f'def {name}(x, F, G, C, h, n):', f'    {x} = x',
         f'    {", ".join(_FORCE)} = F', f'    {", ".join(_RESTORING)} = G']
    if current:
        s.append(f'    {", ".join(_CURRENT)} = C')
    s += ['    h2 = 0.5 * h', '    h6 = h / 6.0', '    for _ in range(n):']
    k = {j: [f'k{j}_{i}' for i in range(12)] for j in (1, 2, 3, 4)}
    tail = ', '.join(extra)
    s.append(f'        {", ".join(k[1])} = {f}({x}, {tail})')
    for j, hh in ((2, 'h2'), (3, 'h2'), (4, 'h')):
        stage = ', '.join(f'{xi} + {hh} * {k[j - 1][i]}' for i, xi in enumerate(_STATE))
        s.append(f'        {", ".join(k[j])} = {f}({stage}, {tail})')
    for i, xi in enumerate(_STATE):
        s.append(f'        {xi} = {xi} + h6 * ({k[1][i]} + 2.0 * {k[2][i]} + 2.0 * {k[3][i]} + '
                 f'{k[4][i]})')
    s.append(f'    return ({x})')
    return '\n'.join(s) + '\n'


class FastDynamics:
    """
    The dynamics and RK4 step of one vehicle, specialised to its constant matrices.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle; its matrices are read once, here.

    Attributes
    ----------
    vehicle : Vehicle
    source : str
        The generated source of the derivative and step functions.

    """

    def __init__(self, vehicle: Vehicle):
        self.vehicle = vehicle
        self.source = '\n\n'.join((
            _derivative_source(vehicle, '_f', False),
            _derivative_source(vehicle, '_f_current', True),
            _rk4_source('_step', '_f', False),
            _rk4_source('_step_current', '_f_current', True),
        ))
        namespace = {'sin': math.sin, 'cos': math.cos, 'T_zyx': T_zyx}
        exec(compile(self.source, f'<FastDynamics {vehicle.name}>', 'exec'), namespace)
        self._f, self._fc = namespace['_f'], namespace['_f_current']
        self._step, self._stepc = namespace['_step'], namespace['_step_current']
        self._W, self._B = float(vehicle.W), float(vehicle.B)
        self._rG = tuple(float(c) for c in vehicle.r_G)
        self._rB = tuple(float(c) for c in vehicle.r_B)
        self._g_nominal = None
        self._g_nominal = self.restoring_coefficients()

    def restoring_coefficients(self, W: Optional[float] = None,
                               B: Optional[float] = None) -> Tuple[float, float, float, float]:
        """
        Return ``(W - B, x_G W - x_B B, y_G W - y_B B, z_G W - z_B B)`` for the step.

        Parameters
        ----------
        W, B : float, optional
            Weight and buoyancy overrides (N); the vehicle's values by default.

        Returns
        -------
        tuple of 4 floats

        """
        if W is None and B is None and self._g_nominal is not None:
            return self._g_nominal
        W = self._W if W is None else float(W)
        B = self._B if B is None else float(B)
        (xg, yg, zg), (xb, yb, zb) = self._rG, self._rB
        return (W - B, xg * W - xb * B, yg * W - yb * B, zg * W - zb * B)

    @staticmethod
    def _forcing(tau: Sequence[float], tau_dist: Optional[Sequence[float]]) -> tuple:
        if tau_dist is None:
            return tuple(tau)
        return tuple(a + b for a, b in zip(tau, tau_dist))

    def derivative(self, x: Sequence[float], tau: Sequence[float],
                   v_c: Optional[Sequence[float]] = None,
                   tau_dist: Optional[Sequence[float]] = None,
                   W: Optional[float] = None, B: Optional[float] = None) -> tuple:
        """
        Return ``[eta_dot, nu_dot]`` at ``x`` (the model of `auv_sim.vehicle.dynamics`).

        Parameters
        ----------
        x : sequence of 12 floats
            ``[eta, nu]``.
        tau : sequence of 6 floats
            Applied body wrench, N and N m.
        v_c : sequence of 3 floats, optional
            NED ocean current, m/s.
        tau_dist : sequence of 6 floats, optional
            Body disturbance wrench, N and N m.
        W, B : float, optional
            Weight and buoyancy overrides, N.

        Returns
        -------
        tuple of 12 floats

        """
        args = (*x, *self._forcing(tau, tau_dist), *self.restoring_coefficients(W, B))
        if v_c is None:
            return self._f(*args)
        return self._fc(*args, *v_c)

    def step(self, x: Sequence[float], tau: Sequence[float], dt: float, substeps: int = 1,
             v_c: Optional[Sequence[float]] = None, tau_dist: Optional[Sequence[float]] = None,
             W: Optional[float] = None, B: Optional[float] = None) -> tuple:
        """
        Advance ``x`` by ``dt`` with RK4, the inputs held (`auv_sim.integrators.rk4_step`).

        Parameters
        ----------
        x : sequence of 12 floats
            ``[eta, nu]`` at the start of the step.
        tau : sequence of 6 floats
            Applied body wrench, N and N m.
        dt : float
            Step, s (> 0).
        substeps : int
            RK4 sub-steps of ``dt / substeps`` each.
        v_c : sequence of 3 floats, optional
            NED ocean current, m/s.
        tau_dist : sequence of 6 floats, optional
            Body disturbance wrench, N and N m.
        W, B : float, optional
            Weight and buoyancy overrides, N.

        Returns
        -------
        tuple of 12 floats
            The state at ``t + dt``.

        """
        if not dt > 0.0:
            raise ValueError(f'FastDynamics.step: dt must be > 0, got {dt}')
        if substeps < 1:
            raise ValueError(f'FastDynamics.step: substeps must be >= 1, got {substeps}')
        F = self._forcing(tau, tau_dist)
        G = self.restoring_coefficients(W, B)
        h = dt / substeps
        if v_c is None:
            return self._step(tuple(x), F, G, None, h, substeps)
        return self._stepc(tuple(x), F, G, tuple(v_c), h, substeps)

    def dynamics(self, t: float, x: np.ndarray, u: np.ndarray, params: Mapping) -> np.ndarray:
        """
        Return the state derivative with the signature of `auv_sim.vehicle.dynamics`.

        Parameters
        ----------
        t : float
            Time, s (unused).
        x : ndarray, shape (12,)
            ``[eta, nu]``.
        u : ndarray, shape (6,)
            Applied body wrench, N and N m.
        params : mapping
            Optional ``v_c``, ``tau_dist``, ``W`` and ``B`` as for `auv_sim.vehicle.dynamics`;
            ``vehicle`` is ignored (this object's vehicle is used).

        Returns
        -------
        ndarray, shape (12,)

        """
        v_c, td = params.get('v_c'), params.get('tau_dist')
        return np.array(self.derivative(
            np.asarray(x, dtype=float).tolist(), np.asarray(u, dtype=float).tolist(),
            None if v_c is None else np.asarray(v_c, dtype=float).tolist(),
            None if td is None else np.asarray(td, dtype=float).tolist(),
            params.get('W'), params.get('B')))
