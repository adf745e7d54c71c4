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
The plant's model compiled by numba: the same functions, run as machine code.

`auv_sim.model.derivative`, the kinematics it calls and `auv_sim.integrators.rk4` are
compiled from their own source (``numba.extending.register_jitable``); here are only the
loops around them.  A vehicle is a column of component-major arrays: its packed `Model` row
(`auv_sim.model.packed`), state ``x`` (12, N), wrench ``tau`` (6, N), restoring coefficients
``g`` (4, N) and current ``v_c`` (3, N).  `rk4_rows` and `derivative_rows` loop over the
vehicles, in parallel (``numba.prange``, on ``threads`` threads or numba's default: all cores
or ``NUMBA_NUM_THREADS``) or, for one vehicle, in this thread; each vehicle is computed on
its own, so the result does not depend on the number of threads.

At a singular attitude the model gives NaN; `auv_sim.model.step_error` finds the
`KinematicsError` the vehicle's step meets by running it again as plain Python.

The machine code is cached on disk (numba's ``cache=True``: ``__pycache__`` beside this file,
or the user's cache directory, or ``NUMBA_CACHE_DIR``).  numba keys the cache on this file
only; the kernels also hold a hash of the sources they compile (`SOURCES`), so a change of
the model recompiles them.
"""

import contextlib
import hashlib
from pathlib import Path
from typing import Optional

from auv_sim import integrators, kinematics, model
from auv_sim.integrators import rk4
from auv_sim.model import derivative, Model
import numba
from numba.core import types
from numba.extending import intrinsic, overload, register_jitable
import numpy as np

__all__ = ['SOURCES', 'derivative_rows', 'rk4_rows', 'threads', 'warm']

for _fn in (kinematics.rotation, kinematics.frame_of, kinematics.j_times, kinematics.singular,
            model.mat6, model.coriolis, model.restoring, model.damping, model.derivative,
            integrators.rk4):
    register_jitable(_fn)


@intrinsic
def _axpy(typingctx, x, a, k):
    """``x + a k`` for tuples of floats of one length: machine code, component by component."""
    def codegen(context, builder, signature, args):
        tx, ta, tk = args
        out = context.get_constant_undef(signature.return_type)
        for i in range(len(signature.args[0])):
            xi, ki = builder.extract_value(tx, i), builder.extract_value(tk, i)
            out = builder.insert_value(out, builder.fadd(xi, builder.fmul(ta, ki)), i)
        return out
    return x(x, a, k), codegen


@overload(integrators.lin)
def _lin(x, a, k):
    # Compile `auv_sim.integrators.lin` for a tuple state of floats (`_axpy`).
    if (isinstance(x, types.UniTuple) and x.dtype == types.float64 and k == x
            and a == types.float64):
        return lambda x, a, k: _axpy(x, a, k)
    return None


@overload(tuple.__new__)
def _tuple_new(cls, values):
    # Compile ``tuple.__new__(Frame, values)`` (`auv_sim.kinematics.frame_of`).
    def impl(cls, values):
        return cls(*values)
    return impl


#: Hash of the sources the kernels compile: in their closure, so in numba's cache key.
SOURCES = hashlib.sha256(b''.join(
    Path(m.__file__).read_bytes() for m in (model, kinematics, integrators))).hexdigest()


@register_jitable
def _take36(K, i: int, s: int) -> tuple:
    """Return entries ``s .. s + 35`` of row ``i`` of ``K`` as a tuple."""
    return (K[i, s], K[i, s + 1], K[i, s + 2], K[i, s + 3], K[i, s + 4], K[i, s + 5],
            K[i, s + 6], K[i, s + 7], K[i, s + 8], K[i, s + 9], K[i, s + 10], K[i, s + 11],
            K[i, s + 12], K[i, s + 13], K[i, s + 14], K[i, s + 15], K[i, s + 16],
            K[i, s + 17], K[i, s + 18], K[i, s + 19], K[i, s + 20], K[i, s + 21],
            K[i, s + 22], K[i, s + 23], K[i, s + 24], K[i, s + 25], K[i, s + 26],
            K[i, s + 27], K[i, s + 28], K[i, s + 29], K[i, s + 30], K[i, s + 31],
            K[i, s + 32], K[i, s + 33], K[i, s + 34], K[i, s + 35])


@register_jitable
def _model(K, i: int) -> Model:
    """Return the `Model` of vehicle ``i`` from its packed row, as tuples of floats."""
    return Model(_take36(K, i, 0), _take36(K, i, 36), _take36(K, i, 72), _take36(K, i, 108),
                 _take36(K, i, 144), _take36(K, i, 180),
                 (K[i, 216], K[i, 217], K[i, 218], K[i, 219], K[i, 220], K[i, 221]))


@register_jitable
def _vehicle(K, x, tau, g, i: int):
    """Return vehicle ``i``'s model inputs but the current: (Model, state, wrench, g)."""
    return (_model(K, i),
            (x[0, i], x[1, i], x[2, i], x[3, i], x[4, i], x[5, i], x[6, i], x[7, i], x[8, i],
             x[9, i], x[10, i], x[11, i]),
            (tau[0, i], tau[1, i], tau[2, i], tau[3, i], tau[4, i], tau[5, i]),
            (g[0, i], g[1, i], g[2, i], g[3, i]))


def _kernels(sources: str, parallel: bool):
    """Return the compiled (rk4_rows, derivative_rows); ``sources`` keys numba's cache."""
    def rk4_rows(t, K, x, tau, g, v_c, current, h, substeps, out):
        sources  # in the closure: numba's cache key
        for i in numba.prange(x.shape[1]):
            c, xi, ti, gi = _vehicle(K, x, tau, g, i)
            if current:
                y = rk4(derivative, t, xi, h, substeps, c, ti, gi,
                        (v_c[0, i], v_c[1, i], v_c[2, i]))
            else:
                y = rk4(derivative, t, xi, h, substeps, c, ti, gi, None)
            for j in range(12):
                out[j, i] = y[j]

    def derivative_rows(t, K, x, tau, g, v_c, current, out):
        sources  # in the closure: numba's cache key
        for i in numba.prange(x.shape[1]):
            c, xi, ti, gi = _vehicle(K, x, tau, g, i)
            if current:
                y = derivative(t, xi, c, ti, gi, (v_c[0, i], v_c[1, i], v_c[2, i]))
            else:
                y = derivative(t, xi, c, ti, gi, None)
            for j in range(12):
                out[j, i] = y[j]

    jit = numba.njit(cache=True, parallel=parallel, error_model='numpy')
    return jit(rk4_rows), jit(derivative_rows)


_KERNELS = {True: _kernels(SOURCES + ' parallel', True),
            False: _kernels(SOURCES + ' serial', False)}
_NO_CURRENT = np.zeros((3, 1))


def _f64(a) -> np.ndarray:
    """Return ``a`` as a C-contiguous float64 array (one compiled signature for all calls)."""
    return np.ascontiguousarray(a, dtype=np.float64)


def rk4_rows(t: float, K: np.ndarray, x: np.ndarray, tau: np.ndarray, g: np.ndarray,
             v_c: Optional[np.ndarray], h: float, substeps: int,
             parallel: bool = True) -> np.ndarray:
    """
    Return the states of N vehicles after `auv_sim.integrators.rk4` of `derivative`.

    Parameters
    ----------
    t : float
        Time of the step, s.
    K : ndarray, shape (N, 222)
        Packed models (`auv_sim.model.packed`).
    x, tau, g : ndarray, shapes (12, N), (6, N), (4, N)
        States, body wrenches (applied plus disturbance) and restoring coefficients.
    v_c : ndarray, shape (3, N), or None
        NED currents, m/s, or None: no current.
    h : float
        Sub-step, s.
    substeps : int
        RK4 steps of ``h``.
    parallel : bool
        Loop over the vehicles on numba's threads (else in this thread).

    Returns
    -------
    ndarray, shape (12, N)
        The states at ``t + substeps h``; a vehicle at a singular attitude is NaN.

    """
    x = _f64(x)
    out = np.empty_like(x)
    _KERNELS[parallel][0](float(t), _f64(K), x, _f64(tau), _f64(g),
                          _NO_CURRENT if v_c is None else _f64(v_c), v_c is not None,
                          float(h), int(substeps), out)
    return out


def derivative_rows(t: float, K: np.ndarray, x: np.ndarray, tau: np.ndarray, g: np.ndarray,
                    v_c: Optional[np.ndarray], parallel: bool = True) -> np.ndarray:
    """Return `derivative` (12, N) of N vehicles; the arguments are those of `rk4_rows`."""
    x = _f64(x)
    out = np.empty_like(x)
    _KERNELS[parallel][1](float(t), _f64(K), x, _f64(tau), _f64(g),
                          _NO_CURRENT if v_c is None else _f64(v_c), v_c is not None, out)
    return out


@contextlib.contextmanager
def threads(n: Optional[int]):
    """Run the parallel loops of the block on ``n`` CPU threads, or as they are for None."""
    if n is None:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(int(n))
    try:
        yield
    finally:
        numba.set_num_threads(before)


def warm() -> None:
    """
    Compile the kernels, or load them from numba's cache: the first use costs no more.

    A cold compile takes some 15 s (both loops, serial and parallel); a load from the cache
    a fraction of a second.  Processes that start many plants (tests, Monte Carlo workers)
    call it first, so the cache is written once.
    """
    K = np.zeros((1, model.PACKED))
    K[0, 108:144] = np.eye(6).ravel()  # M_inv = I
    x, tau, g = np.zeros((12, 1)), np.zeros((6, 1)), np.zeros((4, 1))
    for parallel in (False, True):
        rk4_rows(0.0, K, x, tau, g, None, 0.01, 1, parallel)
        derivative_rows(0.0, K, x, tau, g, None, parallel)
