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
Fixed-step integrators: the one RK4 step.

`rk4` runs as plain Python on a state of float components (a list or tuple) or an ndarray,
and compiled by numba on a tuple of floats (`auv_sim.fast`, which gives `lin` its tuple form
there).
"""

from typing import Callable, Mapping, Sequence

import numpy as np

__all__ = ['lin', 'rk4', 'rk4_step']


def lin(x, a: float, k):
    """Return ``x + a k``: componentwise for a list or tuple of components, whole for an array."""
    if isinstance(x, np.ndarray):
        return x + a * k
    return tuple([xi + a * ki for xi, ki in zip(x, k)])


def rk4(f: Callable, t: float, x: Sequence, h: float, substeps: int, *args):
    """
    Advance ``x`` by ``substeps`` classical Runge-Kutta steps of ``h``, inputs held.

    The state is a sequence of float components (one vehicle, without numpy overhead) or an
    ndarray; ``f(t, x, *args)`` returns the rates in the same form.  ``x`` is not modified;
    the state at ``t + substeps h`` is returned, a tuple (components) or an ndarray.
    """
    h2, h6 = 0.5 * h, h / 6.0
    for i in range(substeps):
        ti = t + i * h
        k1 = f(ti, x, *args)
        k2 = f(ti + h2, lin(x, h2, k1), *args)
        k3 = f(ti + h2, lin(x, h2, k2), *args)
        k4 = f(ti + h, lin(x, h, k3), *args)
        x = lin(x, h6, lin(lin(lin(k1, 2.0, k2), 2.0, k3), 1.0, k4))  # k1 + 2 k2 + 2 k3 + k4
    return x


def rk4_step(f: Callable, t: float, x: np.ndarray, u: np.ndarray, params: Mapping, dt: float,
             substeps: int = 1) -> np.ndarray:
    """Return ``x`` at ``t + dt`` (``substeps`` RK4 steps) for ``f(t, x, u, params)``, u held."""
    if not dt > 0.0:
        raise ValueError(f'rk4_step: dt must be > 0, got {dt}')
    if substeps < 1:
        raise ValueError(f'rk4_step: substeps must be >= 1, got {substeps}')
    return rk4(f, t, np.asarray(x, dtype=float), dt / substeps, substeps, u, params)
