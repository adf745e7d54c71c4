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
N vehicles with different parameters, stepped together: the batched plant.

`VehicleBatch` stacks the parameters of N `auv_sim.vehicle.Vehicle` objects along a leading
axis; `BatchDynamics` evaluates the model of `auv_sim.vehicle.dynamics` and its RK4 step for
all of them at once; `BatchPlant` is the batched `auv_sim.simulator.Plant` (actuator limits,
masks and a constant ocean current per vehicle).  Public arrays have the batch axis first
(``x`` is ``(N, 12)``); inside, the state is kept component-major, ``(12, N)``, so every
operation is a numpy call on contiguous rows of N values, with preallocated buffers.

The 6x6 products ``M nu`` are computed in cyclic-diagonal form: ``(K v)_i = sum_d
K[i, (i + d) % 6] v[(i + d) % 6]`` over the offsets ``d`` where some vehicle has a non-zero
entry, as a product of ``(6, N)`` rows with a view of the doubled vector ``[v; v]``.  Any
matrices give the right result (a dense one uses all six offsets); the shipped vehicles need
three.  Two algebraic regroupings are used where they save work without changing the model:
without a current ``C_RB(nu) nu + C_A(nu) nu = C_(M_RB + M_A)(nu) nu`` (the Coriolis vector
is linear in the mass matrix), and the Euler-rate row ``p + tan(theta) (sin(phi) q +
cos(phi) r)``.  Per vehicle the results equal the single-vehicle code to rounding
(``test/unit/test_batch.py`` checks 1e-12 relative).
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple, Union

from auv_sim.kinematics import KinematicsError
from auv_sim.vehicle import Vehicle
import numpy as np

__all__ = ['BatchDynamics', 'BatchError', 'BatchPlant', 'VehicleBatch']

_COS_THETA_MIN = 1e-6  # auv_sim.kinematics: |cos theta| below this is singular
ArrayLike = Union[float, Sequence[float], np.ndarray]


class BatchError(ValueError):
    """Invalid batch input: wrong shape, not finite, or a bad step."""


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class VehicleBatch:
    """
    The parameters of N vehicles stacked along a leading axis.

    Attributes
    ----------
    names : tuple of str
    M_RB, M_A, M_inv : ndarray, shape (N, 6, 6)
        Rigid-body and added mass matrices and the inverse of their sum.
    D_L : ndarray, shape (N, 6)
        Linear damping, positive.
    Q, L : ndarray, shape (N, 6, 6)
        Quadratic damping and lift derivatives (`auv_sim.vehicle.Vehicle`).
    W, B : ndarray, shape (N,)
        Weight and buoyancy, N.
    r_G, r_B : ndarray, shape (N, 3)
        Centres of gravity and buoyancy, m.
    actuation_mask, tau_max : ndarray, shape (N, 6)
        Actuated DOFs (1/0) and wrench limits (N, N m).

    """

    names: tuple
    M_RB: np.ndarray
    M_A: np.ndarray
    M_inv: np.ndarray
    D_L: np.ndarray
    Q: np.ndarray
    L: np.ndarray
    W: np.ndarray
    B: np.ndarray
    r_G: np.ndarray
    r_B: np.ndarray
    actuation_mask: np.ndarray
    tau_max: np.ndarray

    def __post_init__(self):
        n = len(self.names)
        if n < 1:
            raise BatchError('VehicleBatch: needs at least one vehicle')
        shapes = {'M_RB': (6, 6), 'M_A': (6, 6), 'M_inv': (6, 6), 'D_L': (6,), 'Q': (6, 6),
                  'L': (6, 6), 'W': (), 'B': (), 'r_G': (3,), 'r_B': (3,),
                  'actuation_mask': (6,), 'tau_max': (6,)}
        for name, shape in shapes.items():
            arr = _ro(getattr(self, name))
            if arr.shape != (n,) + shape:
                raise BatchError(f'VehicleBatch: {name} must have shape {(n,) + shape}, got '
                                 f'{arr.shape}')
            if not np.all(np.isfinite(arr)):
                raise BatchError(f'VehicleBatch: {name} must be finite')
            object.__setattr__(self, name, arr)
        object.__setattr__(self, 'names', tuple(str(s) for s in self.names))

    @classmethod
    def from_vehicles(cls, vehicles: Sequence[Vehicle]) -> 'VehicleBatch':
        """
        Stack the parameters of a sequence of vehicles.

        Parameters
        ----------
        vehicles : sequence of Vehicle
            One per batch member (the same object may appear several times).

        Returns
        -------
        VehicleBatch

        """
        vs = list(vehicles)
        if not vs:
            raise BatchError('VehicleBatch.from_vehicles: needs at least one vehicle')
        return cls(
            names=tuple(v.name for v in vs),
            **{f: np.array([getattr(v, f) for v in vs], dtype=float)
               for f in ('M_RB', 'M_A', 'M_inv', 'D_L', 'Q', 'L', 'W', 'B', 'r_G', 'r_B',
                         'actuation_mask', 'tau_max')})

    def __len__(self) -> int:
        """Return the number of vehicles N."""
        return len(self.names)


class _Cyclic:
    """
    A stack of 6x6 matrices, ``(N, 6, 6)``, as cyclic diagonals for ``K v`` over rows.

    Diagonal ``d`` holds ``K[i, (i + d) % 6]``; only the offsets and, within an offset, the
    runs of consecutive rows where some vehicle has a non-zero entry are multiplied.
    """

    def __init__(self, K: np.ndarray):
        i = np.arange(6)
        self.offsets, diags, self.runs = [], [], []
        for d in range(6):
            diag = np.ascontiguousarray(K[:, i, (i + d) % 6].T)  # (6, N)
            rows = [int(r) for r in np.flatnonzero(np.any(diag != 0.0, axis=1))]
            if not rows:
                continue
            start = prev = rows[0]
            for r in rows[1:] + [None]:
                if r is None or r != prev + 1:
                    self.runs.append((len(diags), d, start, prev + 1))
                    start = r
                prev = r
            self.offsets.append(d)
            diags.append(diag)
        self.diag = np.array(diags) if diags else np.zeros((0, 6, K.shape[0]))
        self.full_first = bool(self.runs) and self.runs[0][2:] == (0, 6)

    def apply(self, v2: np.ndarray, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
        """
        Write ``K v`` into ``out``.

        Parameters
        ----------
        v2 : ndarray, shape (12, N)
            The vector twice, ``[v; v]``.
        out, tmp : ndarray, shape (6, N)
            Result and scratch space.

        Returns
        -------
        ndarray
            ``out``.

        """
        runs, diag = self.runs, self.diag
        if self.full_first:
            j, d, _, _ = runs[0]
            np.multiply(diag[j], v2[d:d + 6], out=out)
            runs = runs[1:]
        else:
            out.fill(0.0)
        for j, d, a, b in runs:
            t = tmp[a:b]
            np.multiply(diag[j, a:b], v2[d + a:d + b], out=t)
            out[a:b] += t
        return out


def _rows(name: str, value, n: int, width: int, allow_none: bool = True):
    """Return an input as component-major rows ``(width, N)``, or None."""
    if value is None:
        if allow_none:
            return None
        raise BatchError(f'{name}: required')
    arr = np.asarray(value, dtype=float)
    if arr.shape == (width,):
        arr = np.broadcast_to(arr, (n, width))
    if arr.shape != (n, width):
        raise BatchError(f'{name}: must have shape ({n}, {width}) or ({width},), got '
                         f'{arr.shape}')
    return np.ascontiguousarray(arr.T)


class BatchDynamics:
    """
    The dynamics and RK4 step of a `VehicleBatch` (the model of `auv_sim.vehicle.dynamics`).

    Parameters
    ----------
    batch : VehicleBatch
        The N vehicles; their matrices are read once, here.
    singular : str
        At a singular attitude (``|cos theta| < 1e-6``) ``'raise'`` a `KinematicsError`
        like the single-vehicle model, or make that vehicle's derivative ``'nan'`` so the
        others go on (Monte Carlo batches).

    """

    def __init__(self, batch: VehicleBatch, singular: str = 'raise'):
        if singular not in ('raise', 'nan'):
            raise BatchError(f"singular: must be 'raise' or 'nan', got {singular!r}")
        self.singular = singular
        self.batch = batch
        n = self.n = len(batch)
        self._M = _Cyclic(batch.M_RB + batch.M_A)
        self._M_RB = _Cyclic(batch.M_RB)
        self._M_A = _Cyclic(batch.M_A)
        self._M_inv = _Cyclic(batch.M_inv)
        self._Q = _Cyclic(batch.Q)
        self._L = _Cyclic(batch.L)
        self._neg_D = np.ascontiguousarray(-batch.D_L.T)
        self._has_D = bool(np.any(batch.D_L != 0.0))
        self._rG = np.ascontiguousarray(batch.r_G.T)
        self._rB = np.ascontiguousarray(batch.r_B.T)
        self._G_nominal = None
        self._G_nominal = self.restoring_rows()
        z = np.zeros
        self._trig, self._R = z((6, n)), z((9, n))
        self._t = z((6, n))
        self._r3, self._AB, self._AA, self._C = z((3, n)), z((6, n)), z((6, n)), z((6, n))
        self._h, self._tmp6, self._g = z((6, n)), z((6, n)), z((6, n))
        self._s2, self._rhs2, self._nr2 = z((12, n)), z((12, n)), z((12, n))
        self._vc = z((3, n))
        self._xs = z((18, n))
        self._k = [z((12, n)) for _ in range(4)]
        self._acc, self._tmp12 = z((12, n)), z((12, n))

    # -- inputs ---------------------------------------------------------------------------

    def restoring_rows(self, W: Optional[ArrayLike] = None,
                       B: Optional[ArrayLike] = None) -> np.ndarray:
        """
        Return the restoring coefficients per vehicle, rows ``[W - B, x_G W - x_B B, ...]``.

        Parameters
        ----------
        W, B : float or ndarray, shape (N,), optional
            Weight and buoyancy overrides (N); the vehicles' values by default.

        Returns
        -------
        ndarray, shape (4, N)
            ``W - B``, ``x_G W - x_B B``, ``y_G W - y_B B``, ``z_G W - z_B B``.

        """
        if W is None and B is None and self._G_nominal is not None:
            return self._G_nominal
        Wv = self.batch.W if W is None else np.broadcast_to(np.asarray(W, dtype=float), (self.n,))
        Bv = self.batch.B if B is None else np.broadcast_to(np.asarray(B, dtype=float), (self.n,))
        return np.ascontiguousarray(np.vstack((Wv - Bv, self._rG * Wv - self._rB * Bv)))

    # -- the model -------------------------------------------------------------------------

    def _singular(self, x: np.ndarray, cth: np.ndarray) -> None:
        bad = np.abs(cth) < _COS_THETA_MIN
        if self.singular == 'nan':
            cth[bad] = np.nan  # propagates to every derivative of those vehicles
            return
        i = int(np.argmax(bad))
        raise KinematicsError(
            f'Euler kinematics are singular at theta = {x[4, i]:.6f} rad (|cos theta| < '
            f'{_COS_THETA_MIN:g}) for vehicle {i} ({self.batch.names[i]})')

    def _eval(self, x: np.ndarray, k: np.ndarray, F: np.ndarray, G: np.ndarray,
              vc: Optional[np.ndarray]) -> np.ndarray:
        """
        Write ``[eta_dot; nu_dot]`` into ``k`` (12, N) for the state ``x`` (18, N).

        ``x[12:18]`` must repeat ``x[6:12]`` (the doubled velocity of `_Cyclic`).
        """
        mul, add, sub = np.multiply, np.add, np.subtract
        trig, R, t = self._trig, self._R, self._t
        np.sin(x[3:6], out=trig[0:3])
        np.cos(x[3:6], out=trig[3:6])
        sphi, sth, spsi, cphi, cth, cpsi = trig
        if np.abs(cth, out=t[0]).min() < _COS_THETA_MIN:
            self._singular(x, cth)
        # R_zyx (auv_sim.kinematics), column-major: R[3 j + i] = R_ij
        ss, sc, t3 = t[1], t[2], t[3]
        mul(sth, sphi, out=ss)
        mul(sth, cphi, out=sc)
        mul(cpsi, cth, out=R[0])
        mul(spsi, cth, out=R[1])
        np.negative(sth, out=R[2])
        sub(mul(cpsi, ss, out=R[3]), mul(spsi, cphi, out=t3), out=R[3])
        add(mul(cpsi, cphi, out=R[4]), mul(spsi, ss, out=t3), out=R[4])
        mul(cth, sphi, out=R[5])
        add(mul(spsi, sphi, out=R[6]), mul(cpsi, sc, out=t3), out=R[6])
        sub(mul(spsi, sc, out=R[7]), mul(cpsi, sphi, out=t3), out=R[7])
        mul(cth, cphi, out=R[8])
        u, v, w, p, q, r = x[6:12]
        pos, r3 = k[0:3], self._r3
        mul(R[0:3], u, out=pos)
        pos += mul(R[3:6], v, out=r3)
        pos += mul(R[6:9], w, out=r3)
        # T_zyx nu: psi_dot = (s q + c r) / cos(theta), phi_dot = p + sin(theta) psi_dot
        t4 = t[4]
        add(mul(sphi, q, out=t4), mul(cphi, r, out=t3), out=t4)
        np.divide(t4, cth, out=k[5])
        add(p, mul(sth, k[5], out=k[3]), out=k[3])
        sub(mul(cphi, q, out=k[4]), mul(sphi, r, out=t3), out=k[4])
        # restoring forces g(eta) = Gm [R20, R21, R22] (auv_sim.vehicle.restoring)
        g = self._g
        wb, gx, gy, gz = G
        nR20, R21, R22 = sth, R[5], R[8]
        mul(wb, nR20, out=g[0])
        np.negative(mul(wb, R21, out=g[1]), out=g[1])
        np.negative(mul(wb, R22, out=g[2]), out=g[2])
        sub(mul(gz, R21, out=g[3]), mul(gy, R22, out=t3), out=g[3])
        add(mul(gz, nR20, out=g[4]), mul(gx, R22, out=t3), out=g[4])
        np.negative(add(mul(gx, R21, out=g[5]), mul(gy, nR20, out=t3), out=g[5]), out=g[5])
        # Coriolis and centripetal forces (auv_sim.vehicle.coriolis_times_nu)
        C, AB = self._C, self._AB
        nu2 = x[6:18]
        tmp6 = self._tmp6
        if vc is None:
            self._M.apply(nu2, AB, tmp6)
            self._coriolis(C, AB, x[6:12], t3)
            nr2 = nu2
        else:
            # v_cb = R^T v_c, nu_r = nu - [v_cb, 0], nu_c_dot = [-S(omega) v_cb, 0]
            vcb = self._vc
            c0, c1, c2 = vc
            for j in range(3):
                mul(R[3 * j], c0, out=vcb[j])
                vcb[j] += mul(R[3 * j + 1], c1, out=t3)
                vcb[j] += mul(R[3 * j + 2], c2, out=t3)
            nr2 = self._nr2
            nr2[:] = nu2
            nr2[0:3] -= vcb
            nr2[6:9] -= vcb
            self._M_RB.apply(nu2, AB, tmp6)
            self._coriolis(C, AB, x[6:12], t3)
            AA = self._AA
            self._M_A.apply(nr2, AA, tmp6)
            self._coriolis(tmp6, AA, nr2[0:6], t3)
            C += tmp6
            ncd = self._h  # nu_c_dot, doubled in s2 for the product with M_A
            s2 = self._s2
            sub(mul(r, vcb[1], out=s2[0]), mul(q, vcb[2], out=t3), out=s2[0])
            sub(mul(p, vcb[2], out=s2[1]), mul(r, vcb[0], out=t3), out=s2[1])
            sub(mul(q, vcb[0], out=s2[2]), mul(p, vcb[1], out=t3), out=s2[2])
            s2[3:6] = 0.0
            s2[6:12] = s2[0:6]
            self._M_A.apply(s2, ncd, tmp6)
            C -= ncd
        # hydrodynamic forces (auv_sim.vehicle.hydro_force) on nu_r
        s2, h = self._s2, self._h
        nr = nr2[0:6]
        mul(np.abs(nr, out=s2[0:6]), nr, out=s2[0:6])
        s2[6:12] = s2[0:6]
        self._Q.apply(s2, h, tmp6)
        self._L.apply(nr2, AB, tmp6)
        h += mul(AB, nr2[0], out=AB)
        if self._has_D:
            h += mul(self._neg_D, nr2[0:6], out=tmp6)
        rhs2 = self._rhs2
        rhs = rhs2[0:6]
        sub(F, C, out=rhs)
        rhs -= g
        rhs += h
        rhs2[6:12] = rhs
        self._M_inv.apply(rhs2, k[6:12], tmp6)
        return k

    @staticmethod
    def _coriolis(out: np.ndarray, ab: np.ndarray, nu: np.ndarray, t: np.ndarray) -> None:
        """Write C(nu) nu (Fossen eq. 3.46) into ``out`` given ``ab = M nu``."""
        mul, sub = np.multiply, np.subtract
        a0, a1, a2, b0, b1, b2 = ab
        u, v, w, p, q, r = nu
        sub(mul(q, a2, out=out[0]), mul(r, a1, out=t), out=out[0])
        sub(mul(r, a0, out=out[1]), mul(p, a2, out=t), out=out[1])
        sub(mul(p, a1, out=out[2]), mul(q, a0, out=t), out=out[2])
        o = out[3]
        sub(mul(v, a2, out=o), mul(w, a1, out=t), out=o)
        o += mul(q, b2, out=t)
        o -= mul(r, b1, out=t)
        o = out[4]
        sub(mul(w, a0, out=o), mul(u, a2, out=t), out=o)
        o += mul(r, b0, out=t)
        o -= mul(p, b2, out=t)
        o = out[5]
        sub(mul(u, a1, out=o), mul(v, a0, out=t), out=o)
        o += mul(p, b1, out=t)
        o -= mul(q, b0, out=t)

    def _inputs(self, tau, v_c, tau_dist, W, B) -> tuple:
        n = self.n
        F = _rows('tau', tau, n, 6, allow_none=False)
        td = _rows('tau_dist', tau_dist, n, 6)
        if td is not None:
            F = F + td
        vc = _rows('v_c', v_c, n, 3)
        return F, self.restoring_rows(W, B), vc

    def _load(self, x: np.ndarray) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n, 12):
            raise BatchError(f'x: must have shape ({self.n}, 12), got {arr.shape}')
        xs = np.empty((18, self.n))
        xs[0:12] = arr.T
        xs[12:18] = xs[6:12]
        return xs

    def derivative(self, x: np.ndarray, tau: np.ndarray, v_c: Optional[np.ndarray] = None,
                   tau_dist: Optional[np.ndarray] = None, W: Optional[ArrayLike] = None,
                   B: Optional[ArrayLike] = None) -> np.ndarray:
        """
        Return ``[eta_dot, nu_dot]`` of every vehicle.

        Parameters
        ----------
        x : ndarray, shape (N, 12)
            States ``[eta, nu]``.
        tau : ndarray, shape (N, 6) or (6,)
            Applied body wrenches, N and N m.
        v_c : ndarray, shape (N, 3) or (3,), optional
            NED ocean currents, m/s.
        tau_dist : ndarray, shape (N, 6) or (6,), optional
            Body disturbance wrenches.
        W, B : float or ndarray, shape (N,), optional
            Weight and buoyancy overrides, N.

        Returns
        -------
        ndarray, shape (N, 12)

        """
        F, G, vc = self._inputs(tau, v_c, tau_dist, W, B)
        k = np.empty((12, self.n))
        self._eval(self._load(x), k, F, G, vc)
        return k.T.copy()

    def step_rows(self, xs: np.ndarray, F: np.ndarray, G: np.ndarray, vc: Optional[np.ndarray],
                  h: float, substeps: int = 1) -> np.ndarray:
        """
        Advance component-major states in place by ``substeps`` RK4 steps of ``h``.

        This is the allocation-free core of `step` for loops that keep their state in the
        internal layout (`BatchPlant`, the batched closed loop).

        Parameters
        ----------
        xs : ndarray, shape (18, N)
            ``[eta; nu; nu]`` (rows 12:18 repeat rows 6:12); overwritten with the new state.
        F : ndarray, shape (6, N)
            Applied plus disturbance wrench, held.
        G : ndarray, shape (4, N)
            Restoring coefficients (`restoring_rows`).
        vc : ndarray, shape (3, N) or None
            NED ocean current.
        h : float
            Sub-step, s.
        substeps : int
            Number of sub-steps.

        Returns
        -------
        ndarray
            ``xs``.

        """
        k1, k2, k3, k4 = self._k
        st, acc, tmp = self._xs, self._acc, self._tmp12
        x12, x_in, st_in = xs[0:12], xs[3:12], st[3:12]
        h2, h6 = 0.5 * h, h / 6.0
        for _ in range(substeps):
            self._eval(xs, k1, F, G, vc)
            for k_in, k_out, c in ((k1, k2, h2), (k2, k3, h2), (k3, k4, h)):
                # the stage state; the positions (rows 0:3) are not an input of the model
                np.add(x_in, np.multiply(k_in[3:12], c, out=st_in), out=st_in)
                st[12:18] = st[6:12]
                self._eval(st, k_out, F, G, vc)
            # x + (h / 6) (k1 + 2 k2 + 2 k3 + k4), summed in rk4_step's order
            np.add(k1, np.multiply(k2, 2.0, out=acc), out=acc)
            acc += np.multiply(k3, 2.0, out=tmp)
            acc += k4
            acc *= h6
            x12 += acc
            xs[12:18] = xs[6:12]
        return xs

    def step(self, x: np.ndarray, tau: np.ndarray, dt: float, substeps: int = 1,
             v_c: Optional[np.ndarray] = None, tau_dist: Optional[np.ndarray] = None,
             W: Optional[ArrayLike] = None, B: Optional[ArrayLike] = None) -> np.ndarray:
        """
        Advance every vehicle by ``dt`` with RK4, inputs held (`auv_sim.integrators.rk4_step`).

        Parameters
        ----------
        x : ndarray, shape (N, 12)
            States at the start of the step; not modified.
        tau : ndarray, shape (N, 6) or (6,)
            Applied body wrenches, N and N m.
        dt : float
            Step, s (> 0).
        substeps : int
            RK4 sub-steps of ``dt / substeps``.
        v_c : ndarray, shape (N, 3) or (3,), optional
            NED ocean currents, m/s.
        tau_dist : ndarray, shape (N, 6) or (6,), optional
            Body disturbance wrenches.
        W, B : float or ndarray, shape (N,), optional
            Weight and buoyancy overrides, N.

        Returns
        -------
        ndarray, shape (N, 12)

        """
        if not dt > 0.0:
            raise BatchError(f'BatchDynamics.step: dt must be > 0, got {dt}')
        if substeps < 1:
            raise BatchError(f'BatchDynamics.step: substeps must be >= 1, got {substeps}')
        F, G, vc = self._inputs(tau, v_c, tau_dist, W, B)
        xs = self.step_rows(self._load(x), F, G, vc, dt / substeps, substeps)
        return xs[0:12].T.copy()


class BatchPlant:
    """
    N simulated vehicles (the batched `auv_sim.simulator.Plant`).

    Parameters
    ----------
    vehicles : VehicleBatch or sequence of Vehicle
    eta0, nu0 : ndarray, shape (N, 6) or (6,)
        Initial poses (m, rad) and body velocities (m/s, rad/s).
    v_c : ndarray, shape (N, 3) or (3,), optional
        NED ocean current per vehicle, m/s: constant, or changed step by step through the
        ``v_c_next`` argument of `step_rows` (a Gauss-Markov current).
    substeps : int
        RK4 sub-steps per step.
    singular : str
        ``'raise'`` or ``'nan'``, see `BatchDynamics`.
    effectiveness : ndarray, shape (N, 6) or (6,), optional
        Actuator effectiveness per DOF (1 = nominal), applied after the limits and the mask
        as in `auv_sim.simulator.Plant`.

    """

    def __init__(self, vehicles: Union[VehicleBatch, Sequence[Vehicle]],
                 eta0: ArrayLike = (0.0,) * 6, nu0: ArrayLike = (0.0,) * 6,
                 v_c: Optional[np.ndarray] = None, substeps: int = 1, singular: str = 'raise',
                 effectiveness: Optional[ArrayLike] = None):
        self.batch = (vehicles if isinstance(vehicles, VehicleBatch)
                      else VehicleBatch.from_vehicles(vehicles))
        self.n = n = len(self.batch)
        self.dynamics = BatchDynamics(self.batch, singular)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise BatchError(f'BatchPlant: substeps must be >= 1, got {substeps}')
        self._eta0 = self._finite('eta0', _rows('eta0', eta0, n, 6, allow_none=False))
        self._nu0 = self._finite('nu0', _rows('nu0', nu0, n, 6, allow_none=False))
        vc = _rows('v_c', v_c, n, 3)
        self._vc = None if vc is None or not np.any(vc != 0.0) else self._finite('v_c', vc)
        self._vc0 = self._vc
        eff = _rows('effectiveness', effectiveness, n, 6)
        self._eff = None if eff is None else self._finite('effectiveness', eff)
        self._tau_max = np.ascontiguousarray(self.batch.tau_max.T)
        self._mask = np.ascontiguousarray(self.batch.actuation_mask.T)
        self._G = self.dynamics.restoring_rows()
        self._F = np.zeros((6, n))
        self._xs = np.zeros((18, n))
        self._nu_dot = np.zeros((12, n))
        self.reset()

    @staticmethod
    def _finite(name: str, arr: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(arr)):
            raise BatchError(f'BatchPlant: {name} must be finite')
        return arr

    def reset(self) -> None:
        """Return every vehicle to its initial state at t = 0."""
        self.t = 0.0
        self._vc = self._vc0
        xs = self._xs
        xs[0:6] = self._eta0
        xs[6:12] = self._nu0
        xs[12:18] = self._nu0
        self._F.fill(0.0)
        self.dynamics._eval(xs, self._nu_dot, self._F, self._G, self._vc)

    @property
    def x(self) -> np.ndarray:
        """States ``[eta, nu]``, shape (N, 12) (a copy)."""
        return self._xs[0:12].T.copy()

    @property
    def nu_dot(self) -> np.ndarray:
        """Body accelerations at the present state under the applied wrench, (N, 6)."""
        return self._nu_dot[6:12].T.copy()

    @property
    def tau_applied(self) -> np.ndarray:
        """The wrenches the actuators delivered in the last step, (N, 6)."""
        return self._F.T.copy()

    def rows(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return views ``(eta, nu, nu_dot)``, each (6, N), of the internal state (no copy)."""
        return self._xs[0:6], self._xs[6:12], self._nu_dot[6:12]

    def step_rows(self, tau_cmd: np.ndarray, dt: float,
                  v_c_next: Optional[np.ndarray] = None) -> None:
        """
        Advance by ``dt`` under commanded wrenches given component-major, ``(6, N)``.

        The actuators clip to ``tau_max``, apply the mask and the effectiveness, as
        `auv_sim.simulator.Plant`.

        Parameters
        ----------
        tau_cmd : ndarray, shape (6, N)
            Commanded body wrenches, N and N m.
        dt : float
            Step, s.
        v_c_next : ndarray, shape (3, N), optional
            NED current at ``t + dt`` (component-major, m/s): the acceleration at the new
            state and the next step use it, as `auv_sim.simulator.Plant` does with a
            Gauss-Markov current advanced after the step.  Held when omitted.

        """
        F = self._F
        np.clip(tau_cmd, -self._tau_max, self._tau_max, out=F)
        F *= self._mask
        if self._eff is not None:
            F *= self._eff
        dyn = self.dynamics
        dyn.step_rows(self._xs, F, self._G, self._vc, dt / self.substeps, self.substeps)
        self.t += dt
        if v_c_next is not None:
            self._vc = np.ascontiguousarray(v_c_next, dtype=float)
        dyn._eval(self._xs, self._nu_dot, F, self._G, self._vc)

    def step(self, tau_cmd: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        """
        Advance every vehicle by ``dt`` under the commanded wrenches.

        Parameters
        ----------
        tau_cmd : ndarray, shape (N, 6)
            Commanded body wrenches, N and N m.
        dt : float
            Step, s.

        Returns
        -------
        x : ndarray, shape (N, 12)
            States at ``t + dt``.
        nu_dot : ndarray, shape (N, 6)
            Body accelerations at the new states under the applied wrenches.

        """
        tau = np.asarray(tau_cmd, dtype=float)
        if tau.shape != (self.n, 6):
            raise BatchError(f'BatchPlant.step: tau must have shape ({self.n}, 6), got '
                             f'{tau.shape}')
        if not np.all(np.isfinite(tau)):
            raise BatchError('BatchPlant.step: tau must be finite')
        if not (dt > 0.0 and np.isfinite(dt)):
            raise BatchError(f'BatchPlant.step: dt must be finite and > 0, got {dt}')
        self.step_rows(tau.T, dt)
        return self.x, self.nu_dot
