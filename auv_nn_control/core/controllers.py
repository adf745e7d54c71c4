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
Configuration and single-vehicle classes of the ``lpnn`` (eq. 15), ``smc`` and ``pd`` laws.

The laws are in `auv_nn_control.core.control_law`.  ``M_RB = diag(m, m, m, I_xx, I_yy, I_zz)``
(docs/design.md deviation 1) comes from the controller's configuration, never from the plant.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Optional

from auv_nn_control.core.adaptation import adapt_weights, AdaptationConfig
from auv_nn_control.core.basis import BasisBuffer, N_BASIS
from auv_nn_control.core.control_law import (
    Acted, ControlOutput, desired_to_body, desired_to_earth, Gains, nn_term, sliding_term,
    StepCore)
from auv_nn_control.core.supervisor import WATCHDOG_TIMEOUT
import numpy as np

__all__ = [
    'CONTROLLER_KINDS', 'ControlOutput', 'ControllerConfig', 'ControllerError', 'Controller',
    'PDController', 'SMCController', 'LPNNController', 'make_controller', 'desired_to_body',
    'desired_to_earth', 'WATCHDOG_TIMEOUT', 'PHI_NORM_MIN', 'default_w_max',
]

CONTROLLER_KINDS = ('lpnn', 'smc', 'pd')


class ControllerError(ValueError):
    """Invalid controller configuration or input; the message names the field."""


def _vec6(name: str, value) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (6,):
        raise ControllerError(f'{name}: must have 6 entries (one per DOF), got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ControllerError(f'{name}: must be finite, got {arr.tolist()}')
    if np.any(arr < 0.0):
        raise ControllerError(f'{name}: entries must be >= 0, got {arr.tolist()}')
    arr.setflags(write=False)
    return arr


def _six(*v):
    return field(default_factory=lambda: np.array(v))


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and options of the three laws (paper scenario values as defaults); vectors (6,)."""

    kind: str = 'lpnn'                                   # 'lpnn', 'smc' or 'pd'
    m_rb: np.ndarray = _six(30.48, 30.48, 30.48, 0.177, 3.45, 3.45)  # kg, kg m^2
    lam: np.ndarray = _six(0.5, 0.5, 0.5, 1.0, 1.0, 1.0)             # Lambda, 1/s, > 0
    k_pd: np.ndarray = _six(200.0, 0.0, 0.0, 0.0, 300.0, 300.0)      # N s/m, N m s/rad
    k_rb: np.ndarray = _six(600.0, 0.0, 0.0, 0.0, 50.0, 50.0)        # smc switching gain, N, N m
    boundary: np.ndarray = _six(0.01, 0.0, 0.0, 0.0, 0.005, 0.005)   # Phi; 0: pure sign(s)
    actuation_mask: np.ndarray = _six(1.0, 0.0, 0.0, 0.0, 1.0, 1.0)  # 1: the vehicle can push
    tau_max: np.ndarray = _six(1000.0, 0.0, 0.0, 0.0, 500.0, 500.0)  # wrench limits, N, N m
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    dt_max: float = 0.5                                  # s; a longer step is not adapted on
    depth_kp: float = 0.0                                # depth-by-pitch loop gains, >= 0
    depth_kd: float = 0.0
    pitch_max: float = 0.35                              # rad, its pitch command limit

    def __post_init__(self):
        if self.kind not in CONTROLLER_KINDS:
            raise ControllerError(f'kind: must be one of {CONTROLLER_KINDS}, got {self.kind!r}')
        for name in ('m_rb', 'lam', 'k_pd', 'k_rb', 'boundary', 'actuation_mask', 'tau_max'):
            object.__setattr__(self, name, _vec6(name, getattr(self, name)))
        if np.any(self.m_rb <= 0.0):
            raise ControllerError(f'm_rb: entries must be > 0, got {self.m_rb.tolist()}')
        if np.any(self.lam <= 0.0):
            raise ControllerError(
                f'lam: Lambda must be positive definite (> 0), got {self.lam.tolist()}')
        if not np.all((self.actuation_mask == 0.0) | (self.actuation_mask == 1.0)):
            raise ControllerError(
                f'actuation_mask: entries must be 0 or 1, got {self.actuation_mask.tolist()}')
        if not isinstance(self.adaptation, AdaptationConfig):
            raise ControllerError('adaptation: must be an AdaptationConfig')
        if not (self.dt_max > 0.0 and math.isfinite(self.dt_max)):
            raise ControllerError(f'dt_max: must be finite and > 0, got {self.dt_max}')
        for name in ('depth_kp', 'depth_kd'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ControllerError(f'{name}: must be finite and >= 0, got {v}')
        if not (0.0 < self.pitch_max < 1.5):
            raise ControllerError(f'pitch_max: must be in (0, 1.5) rad, got {self.pitch_max}')

    @property
    def depth_by_pitch(self) -> bool:
        """Return True when the depth-by-pitch outer loop is on (a depth gain is > 0)."""
        return self.depth_kp > 0.0 or self.depth_kd > 0.0

    def with_changes(self, **changes) -> 'ControllerConfig':
        """Return a validated copy with fields changed."""
        return replace(self, **changes)


class Controller(StepCore):
    """Base class (the pd law); setting ``config`` unpacks the gains for the next step."""

    kind = 'pd'
    _idle = False

    def __init__(self, config: ControllerConfig):
        self.config = config
        self._basis = BasisBuffer(np.zeros(N_BASIS))
        self._phi = self._basis.phi
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @config.setter
    def config(self, config: ControllerConfig) -> None:
        self._config = config
        self._derive(config)

    def _derive(self, c: ControllerConfig) -> None:
        self._g = Gains(*(tuple(v.tolist()) for v in (
            c.lam, c.m_rb, -c.k_pd, -c.k_rb, c.boundary, c.actuation_mask, c.tau_max)),
            dt_max=float(c.dt_max),
            dbp=(c.depth_kp, c.depth_kd, c.pitch_max, True) if c.depth_by_pitch else None,
            adapt_mask=(tuple(c.actuation_mask.tolist()) if c.kind == 'lpnn'
                        and c.adaptation.mask_unactuated else None))

    def configure(self, config: ControllerConfig) -> None:
        """Replace the gains; state (weights) is kept.  Takes effect at the next step."""
        if config.kind != self.kind:
            raise ControllerError(
                f'kind: a {self.kind} controller cannot take a {config.kind} config; build a '
                'new one with make_controller')
        self.config = config

    def reset(self) -> None:
        """Clear the state (weights, step counter); the configuration is kept."""
        self.steps = 0

    def extra_term(self, f, q_dot, q_ddot, s) -> np.ndarray:
        """
        Return the law's additional earth-fixed term (zero for pd).

        ``f`` is the frame of q (`auv_nn_control.core.control_law._frame`); ``q_dot``,
        ``q_ddot`` and ``s`` are lists of their 6 components.
        """
        return np.zeros(6)

    def post_step(self, s, dt, saturated, active=True) -> bool:
        """Update internal state after the output is computed; return True if adapted."""
        return False

    @property
    def weight_norms(self) -> np.ndarray:
        """Return ||W_hat[:, i]|| per DOF (zeros for laws without weights)."""
        return np.zeros(6)

    def update(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray,
               eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray,
               earth_d: Optional[tuple] = None) -> ControlOutput:
        """
        Compute one step from measured (one sample old) and desired pose, body velocity, accel.

        ``dt`` (s) is the time since the previous step; None (first step) or a value outside
        (0, dt_max] computes the output but skips adaptation.  ``earth_d``, optional, is
        ``desired_to_earth(eta_d, nu_d, nu_dot_d)`` when the caller has it already (a loop
        that converts many steps at once); the step uses it instead of converting again.
        """
        return self._step(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d)

    def act(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray,
            eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray,
            earth_d: Optional[tuple] = None) -> Acted:
        """
        Return the first half of `update`: the wrench (``.tau``), nothing adapted yet.

        `finish` must follow before the next step; ``finish(act(...))`` is ``update(...)``.
        """
        return self._act(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d)

    def finish(self, acted: Acted) -> ControlOutput:
        """Adapt on the step of `act` and return its output: the second half of `update`."""
        return self._learn(acted)


class PDController(Controller):
    """Linear feedback with feed-forward: ``u = u_ff - K_PD s``."""

    kind = 'pd'


class SMCController(Controller):
    """The paper's comparison law: ``u = u_ff - K_PD s - K_rb sat(s / Phi)``."""

    kind = 'smc'

    def extra_term(self, f, q_dot, q_ddot, s) -> np.ndarray:
        """Return ``-K_rb sat(s / Phi)``; Phi = 0 gives ``sign(s)``."""
        return np.array(sliding_term(self._g, s))


class LPNNController(Controller):
    """The paper's LPNN law (eq. 15) with the adaptation of eq. 17 and its variants."""

    kind = 'lpnn'

    def _derive(self, c: ControllerConfig) -> None:
        super()._derive(c)
        self._law = c.adaptation._law

    def reset(self) -> None:
        """Clear the weights to zero and the step counter; the configuration is kept."""
        super().reset()
        self.W = np.zeros((N_BASIS, 6))
        self._norms = (None, None)
        self.frozen = False
        self.rejected_updates = 0

    def set_weights(self, W: np.ndarray) -> None:
        """Load weights (a warm start); shape (68, 6), finite."""
        W = np.array(W, dtype=float)
        if W.shape != (N_BASIS, 6):
            raise ControllerError(f'weights: expected shape ({N_BASIS}, 6), got {W.shape}')
        if not np.all(np.isfinite(W)):
            raise ControllerError('weights: must be finite')
        self.W = W

    def extra_term(self, f, q_dot, q_ddot, s) -> np.ndarray:
        """Return ``-W_hat^T phi``, phi = `auv_nn_control.core.basis.basis` (q, q_dot, q_ddot)."""
        return nn_term(self._basis, self.W, f, q_dot, q_ddot)

    def post_step(self, s, dt, saturated, active=True) -> bool:
        """Advance W_hat with the configured law unless frozen."""
        if self.frozen:
            return False
        W, adapted = adapt_weights(self.W, self._phi, s, dt, self._law, saturated)
        if adapted:
            norms = _column_norms(W)
            # finite norms have finite entries; otherwise look at the entries (a norm of
            # finite entries can overflow)
            if not math.isfinite(sum(norms.tolist())) and not np.isfinite(W).all():
                # Inputs so large that the update overflowed: keep the last finite weights.
                self.rejected_updates += 1
                return False
            self._norms = (W, norms)
        self.W = W
        return bool(adapted)

    @property
    def phi(self) -> np.ndarray:
        """Return the basis of the last step (a copy)."""
        return self._phi.copy()

    @property
    def weight_norms(self) -> np.ndarray:
        """
        Return ||W_hat[:, i]|| per DOF (read-only).

        Computed once per ``W``: an update replaces ``W`` (`set_weights`, `reset` and the
        adaptation assign a new array, never write into the old one).
        """
        W = self.W
        if self._norms[0] is not W:
            self._norms = (W, _column_norms(W))
        return self._norms[1]


def _column_norms(W: np.ndarray) -> np.ndarray:
    """Return the norms of the columns of W (68, 6), read-only."""
    norms = np.sqrt(np.einsum('ij,ij->j', W, W))
    norms.setflags(write=False)
    return norms


#: min ||phi|| over all states: ||G||^2 = 2 and ||G (x) G||^2 = 4 (basis.py layout).
PHI_NORM_MIN = math.sqrt(6.0)


def default_w_max(tau_max, actuation_mask=None, margin: float = 4.0) -> float:
    """
    Return ``max(1, margin ||mask * tau_max||_2 / PHI_NORM_MIN)``, the default bound on ||W||_F.

    A W of that norm can command ``margin`` times the whole wrench the actuators give; the
    defaults give 2000, four times the largest norm a shipped scenario learns (537).
    """
    tau = np.asarray(tau_max, dtype=float)
    if actuation_mask is not None:
        tau = tau * np.asarray(actuation_mask, dtype=float)
    return max(1.0, float(margin * np.linalg.norm(tau) / PHI_NORM_MIN))


def make_controller(config: ControllerConfig) -> Controller:
    """Build the controller named by ``config.kind``."""
    return {'pd': PDController, 'smc': SMCController, 'lpnn': LPNNController}[config.kind](config)
