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

"""Fixed-step integrators with python-control's ``f(t, x, u, params)`` signature."""

from typing import Callable, Mapping

import numpy as np

__all__ = ['rk4_step', 'euler_step']


def rk4_step(f: Callable, t: float, x: np.ndarray, u: np.ndarray, params: Mapping, dt: float,
             substeps: int = 1) -> np.ndarray:
    """
    Advance ``x`` by ``dt`` with classical Runge-Kutta, ``u`` held (zero-order hold).

    Parameters
    ----------
    f : callable
        ``f(t, x, u, params) -> x_dot``.
    t : float
        Time at the start of the step, s.
    x : ndarray
        State at ``t``; not modified.
    u : ndarray
        Input, held over the step.
    params : mapping
        Passed through to ``f``.
    dt : float
        Step, s (> 0).
    substeps : int
        Number of RK4 sub-steps of ``dt / substeps`` each.

    Returns
    -------
    ndarray
        State at ``t + dt``.

    """
    if not dt > 0.0:
        raise ValueError(f'rk4_step: dt must be > 0, got {dt}')
    if substeps < 1:
        raise ValueError(f'rk4_step: substeps must be >= 1, got {substeps}')
    h = dt / substeps
    for i in range(substeps):
        ti = t + i * h
        k1 = f(ti, x, u, params)
        k2 = f(ti + 0.5 * h, x + (0.5 * h) * k1, u, params)
        k3 = f(ti + 0.5 * h, x + (0.5 * h) * k2, u, params)
        k4 = f(ti + h, x + h * k3, u, params)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def euler_step(f: Callable, t: float, x: np.ndarray, u: np.ndarray, params: Mapping,
               dt: float, substeps: int = 1) -> np.ndarray:
    """Advance ``x`` by ``dt`` with explicit Euler sub-steps (reference and tests only)."""
    h = dt / substeps
    for i in range(substeps):
        x = x + h * f(t + i * h, x, u, params)
    return x
