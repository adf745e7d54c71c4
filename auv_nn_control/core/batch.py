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
The controllers and adaptation laws of `auv_nn_control.core.controllers` for N runs at once.

Every gain is an array with the batch axis first (`BatchGains`, built from N
`auv_nn_control.core.controllers.ControllerConfig` objects or directly), so N runs with
different gains step together: a Monte Carlo batch or a gain sweep.  One batch runs one law
(``pd``, ``smc`` or ``lpnn``); split mixed batches by kind.  There is no second copy of the
equations here: `BatchController` runs `auv_nn_control.core.control_law.StepCore`, the step of the
single vehicle, on rows of N runs (component-major ``(6, N)``, the layout of
`auv_sim.batch.BatchPlant`), and `auv_nn_control.core.adaptation.adapt_weights` on ``(N, 68, 6)``
weights.  Depth-by-pitch runs per run (a batch may mix runs with and without it).
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from auv_nn_control.core.adaptation import adapt_weights, AdaptationLaw
from auv_nn_control.core.basis import basis_into, BasisBuffer, N_BASIS
from auv_nn_control.core.control_law import (
    ControlOutput, desired_to_body, desired_to_earth, Gains, nn_term, sliding_term, StepCore)
from auv_nn_control.core.controllers import CONTROLLER_KINDS, ControllerConfig, ControllerError
from auv_sim.arrays import freeze_rows
import numpy as np

__all__ = [
    'BatchControlOutput', 'BatchController', 'BatchGains', 'adapt_batch', 'basis_rows',
    'desired_to_body_rows', 'earth_rates_rows',
]

#: One step of N controllers: the fields of `ControlOutput`, arrays ``(N, 6)`` (``saturated``
#: and ``adapted`` ``(N,)`` booleans).
BatchControlOutput = ControlOutput


@dataclass(frozen=True)
class BatchGains:
    """
    Controller and adaptation parameters of N runs, stacked along a leading axis.

    Attributes
    ----------
    kind : str
        The law of the whole batch: ``'lpnn'``, ``'smc'`` or ``'pd'``.
    m_rb, lam, k_pd, k_rb, boundary, actuation_mask, tau_max : ndarray, shape (N, 6)
        As in `auv_nn_control.core.controllers.ControllerConfig`.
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
        Adaptation options (`auv_nn_control.core.adaptation.AdaptationConfig`).
    depth_kp, depth_kd, pitch_max : ndarray, shape (N,), optional
        The depth-by-pitch loop per run (off where both gains are 0; the default).
    mask_unactuated : ndarray of bool, shape (N,), optional
        Masked adaptation per run (design section 2.1; off by default).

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
    depth_kp: Optional[np.ndarray] = None
    depth_kd: Optional[np.ndarray] = None
    pitch_max: Optional[np.ndarray] = None
    mask_unactuated: Optional[np.ndarray] = None

    def __post_init__(self):
        if self.kind not in CONTROLLER_KINDS:
            raise ControllerError(f'kind: must be one of {CONTROLLER_KINDS}, got {self.kind!r}')
        n = np.asarray(self.lam).shape[0] if np.ndim(self.lam) == 2 else 0
        if n < 1:
            raise ControllerError('BatchGains: lam must have shape (N, 6) with N >= 1')
        for name, default in (('depth_kp', 0.0), ('depth_kd', 0.0), ('pitch_max', 0.35)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(n, default))
        if self.mask_unactuated is None:
            object.__setattr__(self, 'mask_unactuated', np.zeros(n, dtype=bool))
        shapes = {'m_rb': (6,), 'lam': (6,), 'k_pd': (6,), 'k_rb': (6,), 'boundary': (6,),
                  'actuation_mask': (6,), 'tau_max': (6,), 'dt_max': (), 'alpha': (),
                  'gamma': (N_BASIS,), 'w_max': (), 'dead_zone': (), 'depth_kp': (),
                  'depth_kd': (), 'pitch_max': ()}
        freeze_rows(self, shapes, n, ControllerError, 'BatchGains')
        for name in ('e_mod', 'freeze_on_saturation', 'euler', 'mask_unactuated'):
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

        def stack(name):
            return np.array([getattr(c, name) for c in cs], dtype=float)

        ad = [c.adaptation for c in cs]
        return cls(
            kind=cs[0].kind, **{f: stack(f) for f in (
                'm_rb', 'lam', 'k_pd', 'k_rb', 'boundary', 'actuation_mask', 'tau_max',
                'dt_max', 'depth_kp', 'depth_kd', 'pitch_max')},
            alpha=np.array([a.alpha for a in ad], dtype=float),
            e_mod=np.array([a.law == 'e_mod' for a in ad]),
            gamma=np.array([np.broadcast_to(np.asarray(a.gamma, dtype=float), (N_BASIS,))
                            for a in ad]),
            w_max=np.array([a.w_max for a in ad], dtype=float),
            dead_zone=np.array([a.dead_zone for a in ad], dtype=float),
            freeze_on_saturation=np.array([a.freeze_on_saturation for a in ad]),
            euler=np.array([a.method == 'euler' for a in ad]),
            mask_unactuated=np.array([a.mask_unactuated for a in ad]))

    def __len__(self) -> int:
        """Return the number of runs N."""
        return self.lam.shape[0]

    def law(self) -> AdaptationLaw:
        """Return the adaptation constants of the N runs."""
        methods = {'euler' if e else 'exact' for e in self.euler.tolist()}
        return AdaptationLaw(
            alpha=self.alpha, e_mod=self.e_mod, gamma=self.gamma, w_max=self.w_max,
            dead_zone=self.dead_zone, freeze=self.freeze_on_saturation, euler=self.euler,
            project=bool(np.any(np.isfinite(self.w_max))),
            method=methods.pop() if len(methods) == 1 else 'mixed')

    def unpacked(self) -> Gains:
        """Return the constants of a step as rows (6, N) (`controllers.Gains`)."""
        def rows(a):
            return np.ascontiguousarray(a.T)

        on = (self.depth_kp > 0.0) | (self.depth_kd > 0.0)
        dbp = None if not on.any() else (self.depth_kp, self.depth_kd, self.pitch_max,
                                         True if on.all() else on)
        masked = self.mask_unactuated & (self.kind == 'lpnn')
        adapt_mask = None if not masked.any() else rows(
            np.where(masked[:, None], self.actuation_mask, 1.0))
        return Gains(rows(self.lam), rows(self.m_rb), rows(-self.k_pd), rows(-self.k_rb),
                     rows(self.boundary), rows(self.actuation_mask), rows(self.tau_max),
                     dt_max=self.dt_max, dbp=dbp, adapt_mask=adapt_mask)


def earth_rates_rows(eta: np.ndarray, nu: np.ndarray,
                     nu_dot: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Return ``(q_dot, q_ddot) = (J nu, J_dot nu + J nu_dot)`` for rows (6, N) of N runs."""
    return desired_to_earth(eta, nu, nu_dot)


def desired_to_body_rows(eta_d: np.ndarray, eta_dot_d: np.ndarray,
                         eta_ddot_d: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Return ``(nu_d, nu_dot_d)`` of N earth-fixed desired motions, rows (6, N)."""
    return desired_to_body(eta_d, eta_dot_d, eta_ddot_d)


def basis_rows(q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray,
               out: Optional[np.ndarray] = None) -> np.ndarray:
    """Return the LPNN basis (N, 68) of N runs from rows (6, N) (`basis.basis_into`)."""
    out = np.empty((q.shape[1], N_BASIS)) if out is None else out
    return basis_into(out, q.T, q_dot.T, q_ddot.T)


def adapt_batch(W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt: np.ndarray,
                gains: 'BatchGains', saturated: np.ndarray,
                active: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Advance the weights (N, 68, 6) of N runs by one sample (`adapt_weights`)."""
    return adapt_weights(W, phi, s, dt, gains.law(), saturated, active)


class BatchController(StepCore):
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
        self._g = gains.unpacked()
        self._law = gains.law()

    def reset(self) -> None:
        """Clear the weights and step counter; the gains are kept."""
        self.steps = 0
        self.W = np.zeros((self.n, N_BASIS, 6))
        self.frozen = np.zeros(self.n, dtype=bool)
        self._phi = np.zeros((self.n, N_BASIS))
        self._basis = BasisBuffer(self._phi)

    @property
    def _idle(self) -> np.ndarray:
        return np.zeros(self.n, dtype=bool)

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

    def extra_term(self, f, q_dot, q_ddot, s) -> np.ndarray:
        """Return the law's additional term, rows (6, N) (components: lists of 6 rows)."""
        if self.kind == 'smc':
            return np.array(sliding_term(self._g, s))
        if self.kind == 'lpnn':
            return nn_term(self._basis, self.W, f, q_dot, q_ddot)
        return np.zeros_like(s)

    def post_step(self, s, dt, saturated, active=True) -> np.ndarray:
        """Advance the weights of the runs allowed to adapt; return who adapted."""
        if self.kind != 'lpnn':
            return self._idle
        self.W, adapted = adapt_weights(self.W, self._phi, s.T, dt, self._law, saturated,
                                        active & ~self.frozen)
        return adapted

    def update_rows(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray,
                    nu_dot: np.ndarray, eta_d: np.ndarray, nu_d: np.ndarray,
                    nu_dot_d: np.ndarray, earth_d: Optional[tuple] = None) -> ControlOutput:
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
        earth_d : tuple, optional
            ``desired_to_earth(eta_d, nu_d, nu_dot_d)``, same shapes, when the caller has it
            (`auv_nn_control.core.controllers.Controller.update`).

        Returns
        -------
        ControlOutput
            Rows ``(6, N)`` (``saturated``, ``adapted`` ``(N,)``, ``weight_norms`` (N, 6)).

        """
        return self._step(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d)

    def update(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray,
               eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray) -> BatchControlOutput:
        """
        Compute one step of every run (`auv_nn_control.core.controllers.Controller.update`).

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
        out = {k: (v if v.ndim == 1 or k == 'weight_norms' else v.T.copy())
               for k, v in vars(o).items()}
        return BatchControlOutput(**out)
