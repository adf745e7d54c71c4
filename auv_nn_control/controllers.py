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
Tracking controllers with one interface: ``lpnn`` (paper eq. 15), ``smc`` and ``pd``.

All three share the earth-fixed formulation of DESIGN.md section 2::

    q_dot  = J(eta) nu,   q_ddot = J_dot(eta, nu) nu + J(eta) nu_dot      (measured)
    e = q - q_d (angles wrapped),   e_dot = q_dot - q_dot_d,   s = e_dot + Lambda e
    u_ff = M_RB (q_ddot_d - Lambda e_dot),   u_pd = -K_PD s

    pd:    u = u_ff + u_pd
    smc:   u = u_ff + u_pd - K_rb sat(s / Phi)            (paper's comparison law)
    lpnn:  u = u_ff + u_pd - W_hat^T phi(q, q_dot, q_ddot) (eq. 15), W_hat adapted (eq. 17)

``u`` is a generalised force in eta coordinates; the body wrench is ``tau = J^T u``, then the
actuation mask and the wrench limits apply.  ``M_RB = diag(m, m, m, I_xx, I_yy, I_zz)``
(DESIGN deviation 1) comes from the controller's own configuration, never from the plant.

A step takes the elapsed ``dt`` and arrays and returns a `ControlOutput` with every part of
the law, so the same code runs in a node, a numpy loop, a Monte Carlo batch and a bag replay.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Optional

from auv_nn_control.adaptation import adapt, AdaptationConfig
from auv_nn_control.basis import basis_into, N_BASIS
from auv_sim.kinematics import J, J_dot, wrap_angle
import numpy as np

__all__ = [
    'CONTROLLER_KINDS', 'ControlOutput', 'ControllerConfig', 'ControllerError', 'Controller',
    'PDController', 'SMCController', 'LPNNController', 'make_controller', 'desired_to_body',
    'desired_to_earth',
]

CONTROLLER_KINDS = ('lpnn', 'smc', 'pd')
_ANGLES = slice(3, 6)


class ControllerError(ValueError):
    """Invalid controller configuration or input; the message names the field."""


def _vec6(name: str, value, nonneg: bool = True) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.shape != (6,):
        raise ControllerError(f'{name}: must have 6 entries (one per DOF), got {arr.size}')
    if not np.all(np.isfinite(arr)):
        raise ControllerError(f'{name}: must be finite, got {arr.tolist()}')
    if nonneg and np.any(arr < 0.0):
        raise ControllerError(f'{name}: entries must be >= 0, got {arr.tolist()}')
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class ControllerConfig:
    """
    Gains and options shared by the three laws (values of the paper scenario as defaults).

    Attributes
    ----------
    kind : str
        ``'lpnn'``, ``'smc'`` or ``'pd'``.
    m_rb : ndarray, shape (6,)
        diag(m, m, m, I_xx, I_yy, I_zz), kg and kg m^2.
    lam : ndarray, shape (6,)
        Lambda (1/s), > 0 on every DOF.
    k_pd : ndarray, shape (6,)
        K_PD (N s/m, N m s/rad).
    k_rb : ndarray, shape (6,)
        Sliding-mode switching gain K_rb (N, N m); smc only.
    boundary : ndarray, shape (6,)
        Boundary-layer thickness Phi; 0 means a pure sign function.
    actuation_mask : ndarray, shape (6,)
        1 for DOFs the vehicle can push.
    tau_max : ndarray, shape (6,)
        Wrench limits (N, N m) used for clipping and the saturation flag.
    adaptation : AdaptationConfig
    dt_max : float
        A step with dt above this (s) is not used for adaptation.

    """

    kind: str = 'lpnn'
    m_rb: np.ndarray = field(default_factory=lambda: np.array(
        [30.48, 30.48, 30.48, 0.177, 3.45, 3.45]))
    lam: np.ndarray = field(default_factory=lambda: np.array([0.5, 0.5, 0.5, 1.0, 1.0, 1.0]))
    k_pd: np.ndarray = field(default_factory=lambda: np.array(
        [200.0, 0.0, 0.0, 0.0, 300.0, 300.0]))
    k_rb: np.ndarray = field(default_factory=lambda: np.array(
        [600.0, 0.0, 0.0, 0.0, 50.0, 50.0]))
    boundary: np.ndarray = field(default_factory=lambda: np.array(
        [0.01, 0.0, 0.0, 0.0, 0.005, 0.005]))
    actuation_mask: np.ndarray = field(default_factory=lambda: np.array(
        [1.0, 0.0, 0.0, 0.0, 1.0, 1.0]))
    tau_max: np.ndarray = field(default_factory=lambda: np.array(
        [1000.0, 0.0, 0.0, 0.0, 500.0, 500.0]))
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    dt_max: float = 0.5

    def __post_init__(self):
        if self.kind not in CONTROLLER_KINDS:
            raise ControllerError(
                f'kind: must be one of {CONTROLLER_KINDS}, got {self.kind!r}')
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

    def with_changes(self, **changes) -> 'ControllerConfig':
        """Return a validated copy with fields changed."""
        return replace(self, **changes)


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


def desired_to_body(eta_d: np.ndarray, eta_dot_d: np.ndarray, eta_ddot_d: np.ndarray):
    """Return (nu_d, nu_dot_d), the body-frame form of an earth-fixed desired motion."""
    Jm = J(eta_d)
    nu_d = np.linalg.solve(Jm, eta_dot_d)
    nu_dot_d = np.linalg.solve(Jm, eta_ddot_d - J_dot(eta_d, nu_d) @ nu_d)
    return nu_d, nu_dot_d


def desired_to_earth(eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray):
    """Return (q_dot_d, q_ddot_d) from the body-frame form carried on the trajectory topic."""
    Jm = J(eta_d)
    return Jm @ nu_d, J_dot(eta_d, nu_d) @ nu_d + Jm @ nu_dot_d


class Controller:
    """
    Base class: the PD part and the common bookkeeping.

    Use `make_controller` to build the law named in a config.
    """

    kind = 'pd'

    def __init__(self, config: ControllerConfig):
        self.config = config
        self._phi = np.zeros(N_BASIS)
        self.reset()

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

    def extra_term(self, q, q_dot, q_ddot, s) -> np.ndarray:
        """Return the law's additional earth-fixed term (zero for pd)."""
        return np.zeros(6)

    def post_step(self, s, dt, saturated) -> bool:
        """Update internal state after the output is computed; return True if adapted."""
        return False

    @property
    def weight_norms(self) -> np.ndarray:
        """Return ||W_hat[:, i]|| per DOF (zeros for laws without weights)."""
        return np.zeros(6)

    def update(self, dt: Optional[float], eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray,
               eta_d: np.ndarray, nu_d: np.ndarray, nu_dot_d: np.ndarray) -> ControlOutput:
        """
        Compute one control step.

        Parameters
        ----------
        dt : float or None
            Time since the previous step, s; None (first step) or a value outside
            (0, dt_max] computes the output but skips adaptation.
        eta, nu, nu_dot : ndarray, shape (6,)
            Measured pose, body velocity and body acceleration (one sample old).
        eta_d, nu_d, nu_dot_d : ndarray, shape (6,)
            Desired pose, body velocity and body acceleration.

        Returns
        -------
        ControlOutput

        """
        c = self.config
        Jm = J(eta)
        q_dot = Jm @ nu
        q_ddot = J_dot(eta, nu) @ nu + Jm @ nu_dot
        q_dot_d, q_ddot_d = desired_to_earth(eta_d, nu_d, nu_dot_d)
        e = eta - eta_d
        e[_ANGLES] = wrap_angle(e[_ANGLES])
        e_dot = q_dot - q_dot_d
        s = e_dot + c.lam * e
        u_ff = c.m_rb * (q_ddot_d - c.lam * e_dot)
        u_pd = -c.k_pd * s
        u_x = self.extra_term(eta, q_dot, q_ddot, s)
        u = u_ff + u_pd + u_x
        tau_cmd = (Jm.T @ u) * c.actuation_mask
        tau = np.clip(tau_cmd, -c.tau_max, c.tau_max)
        saturated = bool(np.any(np.abs(tau_cmd) > c.tau_max))
        ok_dt = dt is not None and 0.0 < dt <= c.dt_max
        adapted = self.post_step(s, dt, saturated) if ok_dt else False
        self.steps += 1
        return ControlOutput(tau=tau, tau_cmd=tau_cmd, u_ff=u_ff, u_pd=u_pd, u_nn=u_x, e=e, s=s,
                             q_dot=q_dot, q_ddot=q_ddot, saturated=saturated, adapted=adapted,
                             weight_norms=self.weight_norms)


class PDController(Controller):
    """Linear feedback with feed-forward: ``u = u_ff - K_PD s``."""

    kind = 'pd'


class SMCController(Controller):
    """The paper's comparison law: ``u = u_ff - K_PD s - K_rb sat(s / Phi)``."""

    kind = 'smc'

    def extra_term(self, q, q_dot, q_ddot, s) -> np.ndarray:
        """Return ``-K_rb sat(s / Phi)``; Phi = 0 gives ``sign(s)``."""
        c = self.config
        phi_b = c.boundary
        with np.errstate(divide='ignore', invalid='ignore'):
            ratio = np.where(phi_b > 0.0, s / np.where(phi_b > 0.0, phi_b, 1.0), np.sign(s))
        return -c.k_rb * np.clip(ratio, -1.0, 1.0)


class LPNNController(Controller):
    """The paper's LPNN law (eq. 15) with the adaptation of eq. 17 and its variants."""

    kind = 'lpnn'

    def reset(self) -> None:
        """Clear the weights to zero and the step counter; the configuration is kept."""
        super().reset()
        self.W = np.zeros((N_BASIS, 6))
        self.frozen = False

    def set_weights(self, W: np.ndarray) -> None:
        """Load weights (a warm start); shape (68, 6), finite."""
        W = np.array(W, dtype=float)
        if W.shape != (N_BASIS, 6):
            raise ControllerError(f'weights: expected shape ({N_BASIS}, 6), got {W.shape}')
        if not np.all(np.isfinite(W)):
            raise ControllerError('weights: must be finite')
        self.W = W

    def extra_term(self, q, q_dot, q_ddot, s) -> np.ndarray:
        """Return ``-W_hat^T phi``."""
        basis_into(self._phi, q, q_dot, q_ddot)
        return -(self._phi @ self.W)

    def post_step(self, s, dt, saturated) -> bool:
        """Advance W_hat with the configured law unless frozen."""
        if self.frozen:
            return False
        self.W, adapted = adapt(self.W, self._phi, s, dt, self.config.adaptation, saturated)
        return adapted

    @property
    def phi(self) -> np.ndarray:
        """Return the basis of the last step (a copy)."""
        return self._phi.copy()

    @property
    def weight_norms(self) -> np.ndarray:
        """Return ||W_hat[:, i]|| per DOF."""
        return np.sqrt(np.sum(self.W * self.W, axis=0))


_REGISTRY = {'pd': PDController, 'smc': SMCController, 'lpnn': LPNNController}


def make_controller(config: ControllerConfig) -> Controller:
    """Build the controller named by ``config.kind``."""
    return _REGISTRY[config.kind](config)
