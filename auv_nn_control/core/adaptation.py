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
Weight adaptation laws for the LPNN (paper eq. 17 and robust variants).

The law is ``W_dot = Gamma (phi s^T - rho W)`` with the leakage ``rho``:

- ``sigma`` (the paper): ``rho = alpha``;
- ``e_mod`` (Narendra and Annaswamy): ``rho = alpha ||s||``.

Options, all off by default except what the paper uses:

- ``gamma``: adaptation gain, a scalar or one value per basis entry (diagonal Gamma);
- ``w_max``: projection onto the Frobenius ball ``||W||_F <= w_max`` after every step;
- ``dead_zone``: no adaptation while ``||s|| < dead_zone``;
- ``freeze_on_saturation``: no adaptation while an actuated DOF saturates;
- ``mask_unactuated``: adapt only where the actuators can act, on ``P^T s = J B J^-1 s``
  instead of ``s`` (B the body actuation mask; docs/design.md section 2.1).  The controller
  forms ``P^T s`` (`auv_nn_control.core.control_law.adaptation_error`); the law, its dead
  zone and its e-modification then see that error.

Discretisation: with ``phi`` and ``s`` held over the step (zero-order hold) the law is a
linear ODE per row of W and is integrated exactly,
``W <- e^(-Gamma rho dt) W + (1 - e^(-Gamma rho dt)) / rho * phi s^T``; this equals the
paper's continuous law for piecewise-constant inputs and, unlike explicit Euler, cannot
overshoot for any dt.  ``method='euler'`` gives ``W <- W + dt Gamma (phi s^T - rho W)``.

One implementation, `adapt_weights`, written over arrays with an optional leading batch
axis: the single vehicle (``W`` of shape (68, 6)) and N runs at once (``(N, 68, 6)``, each run
with its own gains, `AdaptationLaw.stack`) run the same lines.
"""

from dataclasses import dataclass
import math
from operator import mul
from typing import NamedTuple, Sequence, Union

from auv_nn_control.core.basis import N_BASIS
import numpy as np

__all__ = ['AdaptationConfig', 'AdaptationError', 'AdaptationLaw', 'adapt', 'adapt_weights',
           'LAWS']

LAWS = ('sigma', 'e_mod')
METHODS = ('exact', 'euler')


class AdaptationError(ValueError):
    """Invalid adaptation configuration or input."""


@dataclass(frozen=True)
class AdaptationConfig:
    """
    Configuration of the adaptation law.

    Attributes
    ----------
    law : str
        ``'sigma'`` (paper) or ``'e_mod'``.
    alpha : float
        Leakage gain (1/s for sigma-modification), >= 0.
    gamma : float or ndarray, shape (68,)
        Adaptation gain (Gamma = gamma I by default; the paper uses 1).
    w_max : float
        Projection bound on ||W||_F; ``inf`` disables it.
    dead_zone : float
        ||s|| below which adaptation stops; 0 disables it.
    freeze_on_saturation : bool
        Stop adapting while the actuators saturate.
    method : str
        ``'exact'`` (zero-order-hold exact) or ``'euler'``.
    mask_unactuated : bool
        Adapt on ``P^T s`` (design section 2.1) so the weights do not grow in directions the
        actuation cannot reach.

    """

    law: str = 'sigma'
    alpha: float = 0.05
    gamma: Union[float, np.ndarray] = 1.0
    w_max: float = math.inf
    dead_zone: float = 0.0
    freeze_on_saturation: bool = False
    method: str = 'exact'
    mask_unactuated: bool = False

    def __post_init__(self):
        if self.law not in LAWS:
            raise AdaptationError(f'law: must be one of {LAWS}, got {self.law!r}')
        if self.method not in METHODS:
            raise AdaptationError(
                f'method: must be one of {METHODS}, got {self.method!r}')
        if not (math.isfinite(self.alpha) and self.alpha >= 0.0):
            raise AdaptationError(f'alpha: must be finite and >= 0, got {self.alpha}')
        g = np.asarray(self.gamma, dtype=float)
        if g.shape not in ((), (N_BASIS,)) or not np.all(np.isfinite(g)) or np.any(g < 0.0):
            raise AdaptationError(
                f'gamma: must be a scalar or {N_BASIS} finite values >= 0, got '
                f'shape {g.shape}')
        if not isinstance(self.mask_unactuated, (bool, np.bool_)):
            raise AdaptationError(
                f'mask_unactuated: must be true or false, got {self.mask_unactuated!r}')
        if not (self.w_max > 0.0):
            raise AdaptationError(f'w_max: must be > 0 (inf = off), got {self.w_max}')
        if not (math.isfinite(self.dead_zone) and self.dead_zone >= 0.0):
            raise AdaptationError(
                f'dead_zone: must be finite and >= 0, got {self.dead_zone}')
        # Derived constants, computed once: the config is frozen.
        object.__setattr__(self, '_law', AdaptationLaw.stack([self], batch=False))

    @property
    def gamma_column(self) -> np.ndarray:
        """Return Gamma's diagonal as a column, shape (68, 1) or (1, 1)."""
        g = np.asarray(self.gamma, dtype=float)
        return g.reshape(-1, 1) if g.ndim else g.reshape(1, 1)


class AdaptationLaw(NamedTuple):
    """
    The constants of one adaptation law, or of N laws stacked.

    One law: Python scalars, gamma a float or a (68, 1) column; N laws: arrays of shape
    (N,), gamma (N, 68).

    Built once per config (`from_config`) or per batch (`stack`), so a step reads no config.
    """

    alpha: np.ndarray
    e_mod: np.ndarray
    gamma: np.ndarray
    w_max: np.ndarray
    dead_zone: np.ndarray
    freeze: np.ndarray
    euler: np.ndarray
    project: bool
    method: str

    @classmethod
    def stack(cls, cfgs: Sequence['AdaptationConfig'], batch: bool = True) -> 'AdaptationLaw':
        """Return the constants of N configs (``batch=False``: of one, as Python scalars)."""
        def arr(values, dtype=float):
            if not batch:
                return dtype(values[0])
            out = np.array(values, dtype=dtype)
            out.setflags(write=False)
            return out

        gam = [np.broadcast_to(np.asarray(c.gamma, dtype=float), (N_BASIS,)) for c in cfgs]
        if not batch:
            g = np.asarray(cfgs[0].gamma, dtype=float)
            gam = float(g) if g.ndim == 0 else np.array(g).reshape(-1, 1)
        w_max = [float(c.w_max) for c in cfgs]
        methods = {c.method for c in cfgs}
        return cls(alpha=arr([c.alpha for c in cfgs]),
                   e_mod=arr([c.law == 'e_mod' for c in cfgs], bool),
                   gamma=arr(gam) if batch else gam, w_max=arr(w_max),
                   dead_zone=arr([c.dead_zone for c in cfgs]),
                   freeze=arr([c.freeze_on_saturation for c in cfgs], bool),
                   euler=arr([c.method == 'euler' for c in cfgs], bool),
                   project=any(math.isfinite(w) for w in w_max),
                   method=methods.pop() if len(methods) == 1 else 'mixed')

    def step(self, W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt: float,
             saturated: bool = False) -> tuple:
        """Advance the weights by one sample (`adapt_weights`)."""
        return adapt_weights(W, phi, s, dt, self, saturated)


def adapt_weights(W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt, law: AdaptationLaw,
                  saturated=False, active=True) -> tuple:
    """
    Advance the weights of one run or of N runs by one sample (eq. 17 and its options).

    Shapes: W (68, 6) or (N, 68, 6), not modified; phi (68,) or (N, 68); s (6,) or (N, 6);
    dt, s since the previous sample (> 0 where ``active``), a float or (N,); ``law`` the
    constants, scalars or one per run; ``saturated`` and ``active`` bools or (N,).  Returns
    ``(W_new, adapted)``, adapted False where the dead zone, the saturation freeze or
    ``active`` held the weights.
    """
    one = W.ndim == 2   # one run: the per-run quantities are Python floats and bools
    if one:
        c = s.tolist()
        s_norm = math.sqrt(sum(map(mul, c, c)))
        adapted = bool(active) and not (s_norm < law.dead_zone) \
            and not (saturated and law.freeze)
        if not adapted:
            return W, False
    else:
        s_norm = np.sqrt(np.einsum('ni,ni->n', s, s))
        adapted = active & ~(s_norm < law.dead_zone) & ~(saturated & law.freeze)
        if not adapted.any():
            return W, adapted
        dt = np.where(adapted, dt, 0.0)
    rho = law.alpha * s_norm if one and law.e_mod else (
        law.alpha if one else np.where(law.e_mod, law.alpha * s_norm, law.alpha))
    g = law.gamma if one else law.gamma[:, :, None]          # () / (68, 1) or (N, 68, 1)
    rho_dt = rho * dt if one else (rho * dt)[:, None, None]
    drive = phi[..., :, None] * s[..., None, :]
    if law.method != 'euler':
        decay = math.exp(-g * rho_dt) if type(g) is float else np.exp(-g * rho_dt)
        if one:
            coef = (1.0 - decay) / rho if rho > 0.0 else dt * g
        else:
            pos = (rho > 0.0)[:, None, None]
            coef = np.where(pos, (1.0 - decay) / np.where(pos, rho[:, None, None], 1.0),
                            dt[:, None, None] * g)
        W_new = decay * W   # + coef drive, in drive's memory unless an Euler step reads it
        W_new += np.multiply(coef, drive, out=drive if law.method == 'exact' else None)
    if law.method != 'exact':
        r = rho if one else rho[:, None, None]
        W_eul = W + ((dt if one else dt[:, None, None]) * g) * (drive - r * W)
        W_new = W_eul if law.method == 'euler' else np.where(
            law.euler[:, None, None], W_eul, W_new)
    if law.project:
        n = np.sqrt(np.einsum('...ij,...ij->...', W_new, W_new))
        W_new = W_new * np.where(n > law.w_max, law.w_max / np.where(n > 0.0, n, 1.0), 1.0)[
            ..., None, None]
    if not (one or adapted.all()):
        W_new = np.where(adapted[:, None, None], W_new, W)
    return W_new, adapted


def adapt(W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt: float, cfg: AdaptationConfig,
          saturated: bool = False) -> tuple:
    """
    Advance the weights by one sample (`adapt_weights` with the constants of ``cfg``).

    Parameters
    ----------
    W : ndarray, shape (68, 6)
        Present weights; not modified.
    phi : ndarray, shape (68,)
        Basis at this sample.
    s : ndarray, shape (6,)
        Combined error at this sample.
    dt : float
        Elapsed time since the previous sample, s (> 0).
    cfg : AdaptationConfig
        The law and its options.
    saturated : bool
        Whether the actuators saturated at this sample.

    Returns
    -------
    W_new : ndarray, shape (68, 6)
    adapted : bool
        False when the dead zone or the saturation freeze held the weights.

    """
    return adapt_weights(W, phi, np.asarray(s, dtype=float), dt, cfg._law, saturated)
