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
The controllers and adaptation laws of `auv_nn_control.controllers` for N runs at once.

Every gain is an array with the batch axis first (`BatchGains`, built from N
`auv_nn_control.controllers.ControllerConfig` objects or directly), so N runs with
different gains step together: a Monte Carlo batch or a gain sweep.  One batch runs one law
(``pd``, ``smc`` or ``lpnn``); split mixed batches by kind.  Per run the results equal
`auv_nn_control.controllers.Controller.update` to rounding (``test/unit/test_batch.py``).

Public arrays are ``(N, 6)``; the kinematics work on component-major rows ``(6, N)``
(`BatchController.update_rows`), which is also the layout of `auv_sim.batch.BatchPlant`.
Like every controller module this one knows nothing of the plant: of ``auv_sim`` it
imports only the frame math.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from auv_nn_control.basis import N_BASIS
from auv_nn_control.controllers import CONTROLLER_KINDS, ControllerConfig, ControllerError
from auv_sim.kinematics import _COS_THETA_MIN, KinematicsError
import numpy as np

__all__ = [
    'BatchControlOutput', 'BatchController', 'BatchGains', 'adapt_batch', 'basis_rows',
    'desired_to_body_rows', 'earth_rates_rows',
]


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class BatchGains:
    """
    Controller and adaptation parameters of N runs, stacked along a leading axis.

    Attributes
    ----------
    kind : str
        The law of the whole batch: ``'lpnn'``, ``'smc'`` or ``'pd'``.
    m_rb, lam, k_pd, k_rb, boundary, actuation_mask, tau_max : ndarray, shape (N, 6)
        As in `auv_nn_control.controllers.ControllerConfig`.
    dt_max : ndarray, shape (N,)
        Longest step used for adaptation, s.
    alpha : ndarray, shape (N,)
        Leakage gain.
    e_mod : ndarray of bool, shape (N,)
        True for e-modification, False for sigma-modification.
    gamma : ndarray, shape (N, 68)
        Diagonal of Gamma.
    w_max : ndarray, shape (N,)
        Frobenius bound on W_hat (``inf`` = off).
    dead_zone : ndarray, shape (N,)
        ||s|| below which adaptation stops.
    freeze_on_saturation, euler : ndarray of bool, shape (N,)
        Adaptation options (`auv_nn_control.adaptation.AdaptationConfig`).

    """

    kind: str
    m_rb: np.ndarray
    lam: np.ndarray
    k_pd: np.ndarray
    k_rb: np.ndarray
    boundary: np.ndarray
    actuation_mask: np.ndarray
    tau_max: np.ndarray
    dt_max: np.ndarray
    alpha: np.ndarray
    e_mod: np.ndarray
    gamma: np.ndarray
    w_max: np.ndarray
    dead_zone: np.ndarray
    freeze_on_saturation: np.ndarray
    euler: np.ndarray

    def __post_init__(self):
        if self.kind not in CONTROLLER_KINDS:
            raise ControllerError(f'kind: must be one of {CONTROLLER_KINDS}, got {self.kind!r}')
        n = np.asarray(self.lam).shape[0] if np.ndim(self.lam) == 2 else 0
        if n < 1:
            raise ControllerError('BatchGains: lam must have shape (N, 6) with N >= 1')
        shapes = {'m_rb': (6,), 'lam': (6,), 'k_pd': (6,), 'k_rb': (6,), 'boundary': (6,),
                  'actuation_mask': (6,), 'tau_max': (6,), 'dt_max': (), 'alpha': (),
                  'gamma': (N_BASIS,), 'w_max': (), 'dead_zone': ()}
        for name, shape in shapes.items():
            arr = _ro(getattr(self, name))
            if arr.shape != (n,) + shape:
                raise ControllerError(f'BatchGains: {name} must have shape {(n,) + shape}, got '
                                      f'{arr.shape}')
            object.__setattr__(self, name, arr)
        for name in ('e_mod', 'freeze_on_saturation', 'euler'):
            arr = np.array(getattr(self, name), dtype=bool)
            if arr.shape != (n,):
                raise ControllerError(f'BatchGains: {name} must have shape ({n},)')
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.lam <= 0.0) or np.any(self.m_rb <= 0.0):
            raise ControllerError('BatchGains: lam and m_rb must be > 0')

    @classmethod
    def from_configs(cls, configs: Sequence[ControllerConfig]) -> 'BatchGains':
        """
        Stack N validated controller configs of one kind.

        Parameters
        ----------
        configs : sequence of ControllerConfig
            One per run.

        Returns
        -------
        BatchGains

        """
        cs = list(configs)
        if not cs:
            raise ControllerError('BatchGains.from_configs: needs at least one config')
        kinds = {c.kind for c in cs}
        if len(kinds) != 1:
            raise ControllerError(f'kind: one batch runs one law, got {sorted(kinds)}')
        if any(c.depth_by_pitch for c in cs):
            raise ControllerError('depth_kp, depth_kd: the batched core has no depth-by-pitch '
                                  'loop; run such configs with the single-vehicle code')

        def stack(name):
            return np.array([getattr(c, name) for c in cs], dtype=float)

        ad = [c.adaptation for c in cs]
        return cls(
            kind=cs[0].kind, **{f: stack(f) for f in (
                'm_rb', 'lam', 'k_pd', 'k_rb', 'boundary', 'actuation_mask', 'tau_max',
                'dt_max')},
            alpha=np.array([a.alpha for a in ad], dtype=float),
            e_mod=np.array([a.law == 'e_mod' for a in ad]),
            gamma=np.array([np.broadcast_to(np.asarray(a.gamma, dtype=float), (N_BASIS,))
                            for a in ad]),
            w_max=np.array([a.w_max for a in ad], dtype=float),
            dead_zone=np.array([a.dead_zone for a in ad], dtype=float),
            freeze_on_saturation=np.array([a.freeze_on_saturation for a in ad]),
            euler=np.array([a.method == 'euler' for a in ad]))

    def __len__(self) -> int:
        """Return the number of runs N."""
        return self.lam.shape[0]


# -- batched frame math on rows (6, N) -------------------------------------------------------

def _frame_rows(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> tuple:
    """Return the entries of J(eta) for rows of attitudes (as `controllers._frame`)."""
    sphi, cphi = np.sin(phi), np.cos(phi)
    sth, cth = np.sin(theta), np.cos(theta)
    spsi, cpsi = np.sin(psi), np.cos(psi)
    bad = np.abs(cth) < _COS_THETA_MIN
    if np.any(bad):
        i = int(np.argmax(bad))
        raise KinematicsError(
            f'Euler kinematics are singular at theta = {float(np.ravel(theta)[i]):.6f} rad '
            f'(|cos theta| < {_COS_THETA_MIN:g}) in run {i}')
    tth = sth / cth
    return (cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth,
            spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi,
            -sth, cth * sphi, cth * cphi,
            sphi * tth, cphi * tth, sphi / cth, cphi / cth,
            sphi, cphi, sth, cth)


def _j_rows(f: tuple, a: np.ndarray) -> np.ndarray:
    R00, R01, R02, R10, R11, R12, R20, R21, R22, T01, T02, T21, T22, sphi, cphi, _, _ = f
    x, y, z, p, q, r = a
    return np.array([R00 * x + R01 * y + R02 * z, R10 * x + R11 * y + R12 * z,
                     R20 * x + R21 * y + R22 * z, p + T01 * q + T02 * r, cphi * q - sphi * r,
                     T21 * q + T22 * r])


def _j_t_rows(f: tuple, a: np.ndarray) -> np.ndarray:
    R00, R01, R02, R10, R11, R12, R20, R21, R22, T01, T02, T21, T22, sphi, cphi, _, _ = f
    x, y, z, p, q, r = a
    return np.array([R00 * x + R10 * y + R20 * z, R01 * x + R11 * y + R21 * z,
                     R02 * x + R12 * y + R22 * z, p, T01 * p + cphi * q + T21 * r,
                     T02 * p - sphi * q + T22 * r])


def _j_inv_rows(f: tuple, a: np.ndarray) -> np.ndarray:
    R00, R01, R02, R10, R11, R12, R20, R21, R22, _, _, _, _, sphi, cphi, sth, cth = f
    x, y, z, p, q, r = a
    return np.array([R00 * x + R10 * y + R20 * z, R01 * x + R11 * y + R21 * z,
                     R02 * x + R12 * y + R22 * z, p - sth * r, cphi * q + cth * sphi * r,
                     -sphi * q + cth * cphi * r])


def _j_dot_nu_rows(f: tuple, nu: np.ndarray) -> np.ndarray:
    R00, R01, R02, R10, R11, R12, R20, R21, R22, T01, T02, T21, T22, sphi, cphi, sth, cth = f
    u, v, w, p, q, r = nu
    phd = p + T01 * q + T02 * r
    thd = cphi * q - sphi * r
    cx, cy, cz = q * w - r * v, r * u - p * w, p * v - q * u
    c2 = cth * cth
    return np.array([
        R00 * cx + R01 * cy + R02 * cz, R10 * cx + R11 * cy + R12 * cz,
        R20 * cx + R21 * cy + R22 * cz,
        (T02 * phd + sphi / c2 * thd) * q + (-T01 * phd + cphi / c2 * thd) * r,
        (-sphi * phd) * q + (-cphi * phd) * r,
        (T22 * phd + sphi * sth / c2 * thd) * q + (-T21 * phd + cphi * sth / c2 * thd) * r,
    ])


def earth_rates_rows(eta: np.ndarray, nu: np.ndarray,
                     nu_dot: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return ``(q_dot, q_ddot) = (J nu, J_dot nu + J nu_dot)`` for rows of N poses.

    Parameters
    ----------
    eta, nu, nu_dot : ndarray, shape (6, N)
        Poses (m, rad), body velocities and body accelerations, one column per run.

    Returns
    -------
    q_dot, q_ddot : ndarray, shape (6, N)

    """
    f = _frame_rows(eta[3], eta[4], eta[5])
    return _j_rows(f, nu), _j_dot_nu_rows(f, nu) + _j_rows(f, nu_dot)


def desired_to_body_rows(eta_d: np.ndarray, eta_dot_d: np.ndarray,
                         eta_ddot_d: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return ``(nu_d, nu_dot_d)``, the body form of N earth-fixed desired motions.

    Parameters
    ----------
    eta_d, eta_dot_d, eta_ddot_d : ndarray, shape (6, N)
        Desired poses, earth-fixed velocities and accelerations.

    Returns
    -------
    nu_d, nu_dot_d : ndarray, shape (6, N)

    """
    f = _frame_rows(eta_d[3], eta_d[4], eta_d[5])
    nu = _j_inv_rows(f, eta_dot_d)
    return nu, _j_inv_rows(f, eta_ddot_d - _j_dot_nu_rows(f, nu))


def basis_rows(q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray,
               out: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Return the LPNN basis of N runs (layout of `auv_nn_control.basis`).

    Parameters
    ----------
    q, q_dot, q_ddot : ndarray, shape (6, N)
        Earth-fixed poses, velocities and accelerations.
    out : ndarray, shape (N, 68), optional
        Filled in place when given.

    Returns
    -------
    ndarray, shape (N, 68)

    """
    n = q.shape[1]
    phi = np.empty((n, N_BASIS)) if out is None else out
    phi[:, 0:6] = q_ddot.T
    phi[:, 6:12] = q_dot.T
    qd = q_dot.T
    np.multiply(qd[:, :, None], qd[:, None, :], out=phi[:, 12:48].reshape(n, 6, 6))
    G = phi[:, 48:52]
    G[:, 0] = np.sin(q[3])
    G[:, 1] = np.sin(q[4])
    G[:, 2] = np.cos(q[3])
    G[:, 3] = np.cos(q[4])
    np.multiply(G[:, :, None], G[:, None, :], out=phi[:, 52:68].reshape(n, 4, 4))
    return phi


def adapt_batch(W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt: np.ndarray,
                gains: BatchGains, saturated: np.ndarray,
                active: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Advance the weights of N runs by one sample (`auv_nn_control.adaptation.adapt`).

    Parameters
    ----------
    W : ndarray, shape (N, 68, 6)
        Present weights; not modified.
    phi : ndarray, shape (N, 68)
        Basis at this sample.
    s : ndarray, shape (N, 6)
        Combined errors.
    dt : ndarray, shape (N,)
        Elapsed time per run, s (only runs with ``active`` are used).
    gains : BatchGains
        The laws and options.
    saturated : ndarray of bool, shape (N,)
        Actuator saturation at this sample.
    active : ndarray of bool, shape (N,)
        Runs allowed to adapt (a valid dt and not frozen).

    Returns
    -------
    W_new : ndarray, shape (N, 68, 6)
    adapted : ndarray of bool, shape (N,)

    """
    s_norm = np.sqrt(np.einsum('ni,ni->n', s, s))
    adapted = (active & ~(s_norm < gains.dead_zone)
               & ~(saturated & gains.freeze_on_saturation))
    if not np.any(adapted):
        return W, adapted
    rho = np.where(gains.e_mod, gains.alpha * s_norm, gains.alpha)
    dt = np.where(adapted, dt, 0.0)
    g = gains.gamma
    decay = np.exp(-g * (rho * dt)[:, None])
    with np.errstate(divide='ignore', invalid='ignore'):
        coef = np.where((rho > 0.0)[:, None], (1.0 - decay) / rho[:, None], dt[:, None] * g)
    drive = phi[:, :, None] * s[:, None, :]
    W_new = decay[:, :, None] * W + coef[:, :, None] * drive
    if np.any(gains.euler):
        e = np.flatnonzero(gains.euler)
        W_new[e] = W[e] + (dt[e, None] * g[e])[:, :, None] * (
            drive[e] - rho[e, None, None] * W[e])
    if np.any(np.isfinite(gains.w_max)):
        n = np.sqrt(np.einsum('nij,nij->n', W_new, W_new))
        scale = np.where(n > gains.w_max, gains.w_max / np.where(n > 0.0, n, 1.0), 1.0)
        W_new *= scale[:, None, None]
    return np.where(adapted[:, None, None], W_new, W), adapted


@dataclass
class BatchControlOutput:
    """
    One step of N controllers: the fields of `auv_nn_control.controllers.ControlOutput`.

    Arrays are ``(N, 6)`` (``saturated`` and ``adapted`` are ``(N,)`` booleans).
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
    saturated: np.ndarray
    adapted: np.ndarray
    weight_norms: np.ndarray


class BatchController:
    """
    N controllers of one law with different gains, stepped together.

    Parameters
    ----------
    gains : BatchGains
        The stacked parameters; `configure` replaces them (state is kept).

    """

    def __init__(self, gains: BatchGains):
        self.configure(gains)
        self.reset()

    @property
    def kind(self) -> str:
        """The law of the batch."""
        return self.gains.kind

    @property
    def n(self) -> int:
        """The number of runs N."""
        return len(self.gains)

    def configure(self, gains: BatchGains) -> None:
        """Replace the gains (same N and kind if already built); takes effect at the next step."""
        if hasattr(self, 'gains') and (gains.kind != self.gains.kind or len(gains) != self.n):
            raise ControllerError('BatchController.configure: kind and N must not change')
        self.gains = gains
        self._rows = {name: np.ascontiguousarray(getattr(gains, name).T) for name in (
            'm_rb', 'lam', 'k_pd', 'k_rb', 'boundary', 'actuation_mask', 'tau_max')}

    def reset(self) -> None:
        """Clear the weights and step counter; the gains are kept."""
        self.steps = 0
        self.W = np.zeros((self.n, N_BASIS, 6))
        self.frozen = np.zeros(self.n, dtype=bool)
        self._phi = np.zeros((self.n, N_BASIS))

    def set_weights(self, W: np.ndarray) -> None:
        """Load weights, shape (N, 68, 6) or (68, 6) for every run."""
        W = np.array(np.broadcast_to(np.asarray(W, dtype=float), (self.n, N_BASIS, 6)))
        if not np.all(np.isfinite(W)):
            raise ControllerError('weights: must be finite')
        self.W = W

    @property
    def weight_norms(self) -> np.ndarray:
        """Return ||W_hat[:, :, i]|| per run and DOF, shape (N, 6)."""
        return np.sqrt(np.einsum('nij,nij->nj', self.W, self.W))

    def update_rows(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray,
                    nu_dot: np.ndarray, eta_d: np.ndarray, nu_d: np.ndarray,
                    nu_dot_d: np.ndarray) -> dict:
        """
        Compute one step of every run, component-major.

        Parameters
        ----------
        dt : float or None
            Time since the previous step, s, the same for every run; None skips adaptation.
        eta, nu, nu_dot : ndarray, shape (6, N)
            Measured poses, body velocities and body accelerations.
        eta_d, nu_d, nu_dot_d : ndarray, shape (6, N) or (6, 1)
            Desired motion (broadcast over the runs when one column).

        Returns
        -------
        dict
            The fields of `BatchControlOutput` as rows ``(6, N)`` (``saturated``,
            ``adapted`` as ``(N,)``).

        """
        r = self._rows
        lam = r['lam']
        f = _frame_rows(eta[3], eta[4], eta[5])
        q_dot = _j_rows(f, nu)
        q_ddot = _j_dot_nu_rows(f, nu) + _j_rows(f, nu_dot)
        q_dot_d, q_ddot_d = earth_rates_rows(eta_d, nu_d, nu_dot_d)
        e = eta - eta_d
        e[3:6] = (e[3:6] + np.pi) % (2.0 * np.pi) - np.pi
        e_dot = q_dot - q_dot_d
        s = e_dot + lam * e
        u_ff = r['m_rb'] * (q_ddot_d - lam * e_dot)
        u_pd = -r['k_pd'] * s
        kind = self.gains.kind
        if kind == 'smc':
            b = r['boundary']
            with np.errstate(divide='ignore', invalid='ignore'):
                ratio = np.where(b > 0.0, s / np.where(b > 0.0, b, 1.0), np.sign(s))
            u_x = -r['k_rb'] * np.clip(ratio, -1.0, 1.0)
        elif kind == 'lpnn':
            phi = basis_rows(eta, q_dot, q_ddot, self._phi)
            u_x = -np.einsum('nk,nkj->jn', phi, self.W)
        else:
            u_x = np.zeros_like(s)
        tau_cmd = _j_t_rows(f, u_ff + u_pd + u_x) * r['actuation_mask']
        tmax = r['tau_max']
        tau = np.clip(tau_cmd, -tmax, tmax)
        saturated = np.any(np.abs(tau_cmd) > tmax, axis=0)
        n = self.n
        adapted = np.zeros(n, dtype=bool)
        if kind == 'lpnn' and dt is not None:
            active = (0.0 < dt) & (dt <= self.gains.dt_max) & ~self.frozen
            if np.any(active):
                self.W, adapted = adapt_batch(self.W, self._phi, s.T, np.full(n, float(dt)),
                                              self.gains, saturated, active)
        self.steps += 1
        return {'tau': tau, 'tau_cmd': tau_cmd, 'u_ff': u_ff, 'u_pd': u_pd, 'u_nn': u_x,
                'e': e, 's': s, 'q_dot': q_dot, 'q_ddot': q_ddot, 'saturated': saturated,
                'adapted': adapted}

    def update(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray,
               eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray) -> BatchControlOutput:
        """
        Compute one step of every run (`auv_nn_control.controllers.Controller.update`).

        Parameters
        ----------
        dt : float or None
            Time since the previous step, s; None (first step) skips adaptation.
        eta, nu, nu_dot : ndarray, shape (N, 6)
            Measured poses, body velocities and body accelerations.
        eta_d, nu_d, nu_dot_d : ndarray, shape (N, 6) or (6,)
            Desired motion.

        Returns
        -------
        BatchControlOutput

        """
        n = self.n

        def rows(name, a):
            arr = np.asarray(a, dtype=float)
            if arr.shape == (6,):
                return np.repeat(arr[:, None], n, axis=1)
            if arr.shape != (n, 6):
                raise ControllerError(f'{name}: must have shape ({n}, 6) or (6,), got '
                                      f'{arr.shape}')
            return np.ascontiguousarray(arr.T)

        o = self.update_rows(dt, rows('eta', eta), rows('nu', nu), rows('nu_dot', nu_dot),
                             rows('eta_d', eta_d), rows('nu_d', nu_d),
                             rows('nu_dot_d', nu_dot_d))
        out = {k: (v if v.ndim == 1 else v.T.copy()) for k, v in o.items()}
        return BatchControlOutput(weight_norms=self.weight_norms, **out)
