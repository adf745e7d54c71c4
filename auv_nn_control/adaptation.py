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
- ``freeze_on_saturation``: no adaptation while an actuated DOF saturates.

Discretisation: with ``phi`` and ``s`` held over the step (zero-order hold) the law is a
linear ODE per row of W and is integrated exactly,
``W <- e^(-Gamma rho dt) W + (1 - e^(-Gamma rho dt)) / rho * phi s^T``; this equals the
paper's continuous law for piecewise-constant inputs and, unlike explicit Euler, cannot
overshoot for any dt.  ``method='euler'`` gives ``W <- W + dt Gamma (phi s^T - rho W)``.

`AdaptationLaw` holds a config's constants unpacked (each `AdaptationConfig` builds one), so
a step reads no config attributes; `adapt` uses it.
"""

from dataclasses import dataclass
import math
from typing import Union

from auv_nn_control.basis import N_BASIS
import numpy as np

__all__ = ['AdaptationConfig', 'AdaptationError', 'AdaptationLaw', 'adapt', 'LAWS']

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

    """

    law: str = 'sigma'
    alpha: float = 0.05
    gamma: Union[float, np.ndarray] = 1.0
    w_max: float = math.inf
    dead_zone: float = 0.0
    freeze_on_saturation: bool = False
    method: str = 'exact'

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
        if not (self.w_max > 0.0):
            raise AdaptationError(f'w_max: must be > 0 (inf = off), got {self.w_max}')
        if not (math.isfinite(self.dead_zone) and self.dead_zone >= 0.0):
            raise AdaptationError(
                f'dead_zone: must be finite and >= 0, got {self.dead_zone}')
        # Derived constants, computed once: the config is frozen.
        object.__setattr__(self, '_law', AdaptationLaw(self))

    @property
    def gamma_column(self) -> np.ndarray:
        """Return Gamma's diagonal as a column, shape (68, 1) or (1, 1)."""
        g = np.asarray(self.gamma, dtype=float)
        return g.reshape(-1, 1) if g.ndim else g.reshape(1, 1)


class AdaptationLaw:
    """
    An `AdaptationConfig` with its derived constants unpacked, for one step per sample.

    Parameters
    ----------
    cfg : AdaptationConfig
        The law and its options.

    """

    __slots__ = ('cfg', 'sigma', 'alpha', 'g', 'g_scalar', 'euler', 'w_max', 'project',
                 'dead_zone', 'freeze')

    def __init__(self, cfg: 'AdaptationConfig'):
        self.cfg = cfg
        self.sigma = cfg.law == 'sigma'
        self.alpha = float(cfg.alpha)
        self.g = np.array(cfg.gamma_column)
        self.g.setflags(write=False)
        self.g_scalar = float(self.g[0, 0]) if self.g.shape == (1, 1) else None
        self.euler = cfg.method == 'euler'
        self.w_max = float(cfg.w_max)
        self.project = math.isfinite(self.w_max)
        self.dead_zone = float(cfg.dead_zone)
        self.freeze = bool(cfg.freeze_on_saturation)

    def step(self, W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt: float,
             saturated: bool = False) -> tuple:
        """
        Advance the weights by one sample (see `adapt`).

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
        saturated : bool
            Whether the actuators saturated at this sample.

        Returns
        -------
        W_new : ndarray, shape (68, 6)
        adapted : bool

        """
        s_list = s.tolist()
        s_norm = math.sqrt(sum([c * c for c in s_list]))
        if s_norm < self.dead_zone or (saturated and self.freeze):
            return W, False
        rho = self.alpha if self.sigma else self.alpha * s_norm
        g = self.g
        if self.euler:
            W_new = W + dt * g * (np.outer(phi, s) - rho * W)
        elif rho > 0.0:
            if self.g_scalar is not None:
                decay = math.exp(-self.g_scalar * (rho * dt))
                W_new = W * decay
                W_new += np.multiply.outer(phi, s * ((1.0 - decay) / rho))
            else:
                decay = np.exp(-g * (rho * dt))
                W_new = decay * W + ((1.0 - decay) / rho) * np.outer(phi, s)
        elif self.g_scalar is not None:
            W_new = W + np.multiply.outer(phi, s * (dt * self.g_scalar))
        else:
            W_new = W + (dt * g) * np.outer(phi, s)
        if self.project:
            n = math.sqrt(float(np.einsum('ij,ij->', W_new, W_new)))
            if n > self.w_max:
                W_new *= self.w_max / n
        return W_new, True


def adapt(W: np.ndarray, phi: np.ndarray, s: np.ndarray, dt: float, cfg: AdaptationConfig,
          saturated: bool = False) -> tuple:
    """
    Advance the weights by one sample.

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
    return cfg._law.step(W, phi, np.asarray(s, dtype=float), dt, saturated)
