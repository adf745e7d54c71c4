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
The physically built basis of the LPNN (paper eq. 27).

Layout of ``phi`` (68 entries, 0-based slices)::

    [ 0:6 ]   q_ddot                    earth-fixed acceleration  (paper phi_1)
    [ 6:12]   q_dot                     earth-fixed velocity       (phi_2, first part)
    [12:48]   kron(q_dot, q_dot)        index 12 + 6 i + j = q_dot_i q_dot_j
    [48:52]   G = [sin phi, sin theta, cos phi, cos theta]            (phi_3)
    [52:68]   kron(G, G)                index 52 + 4 i + j = G_i G_j

``q_dot (x) q_dot`` keeps the paper's 36 products, duplicates included, so a weight file is
interchangeable with the paper's network.
"""

import numpy as np

__all__ = ['N_BASIS', 'BASIS_LAYOUT', 'BasisBuffer', 'basis', 'basis_into', 'basis_labels']

N_BASIS = 68
BASIS_LAYOUT = (('q_ddot', 0, 6), ('q_dot', 6, 12), ('q_dot_kron_q_dot', 12, 48),
                ('G', 48, 52), ('G_kron_G', 52, 68))


class BasisBuffer:
    """
    An array of bases, (68,) or (N, 68), with the views of its parts, made once.

    `fill` writes phi(q, q_dot, q_ddot) into ``phi`` in place, `fill_parts` from the
    components of q_dot and q_ddot and the sines and cosines of G; a controller fills the same
    array every step without rebuilding the views.

    Parameters
    ----------
    phi : ndarray, shape (68,) or (N, 68)
        The array to fill, C-contiguous.

    """

    __slots__ = ('phi', '_q_ddot', '_q_dot', '_kron', '_sin', '_cos', '_factors', '_parts')

    def __init__(self, phi: np.ndarray):
        lead = phi.shape[:-1]
        self.phi = phi
        self._q_ddot, self._q_dot = phi[..., 0:6], phi[..., 6:12]
        self._sin, self._cos = phi[..., 48:50], phi[..., 50:52]
        G = phi[..., 48:52]
        # component-major views (6,) or (6, N): q_ddot, q_dot, G
        self._parts = (self._q_ddot.T, self._q_dot.T, G.T)
        # the Kronecker products: (column, row, out) views of phi
        self._factors = ((self._q_dot[..., :, None], self._q_dot[..., None, :],
                          phi[..., 12:48].reshape(lead + (6, 6))),
                         (G[..., :, None], G[..., None, :],
                          phi[..., 52:68].reshape(lead + (4, 4))))

    def __reduce__(self):
        # the views are rebuilt on the copy of phi (a pickled view would be an array apart)
        return BasisBuffer, (self.phi,)

    def fill(self, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
        """Fill and return ``phi`` from q, q_dot, q_ddot, shape (6,) or (N, 6)."""
        self._q_ddot[...] = q_ddot
        self._q_dot[...] = q_dot
        att = q[..., 3:5]
        np.sin(att, self._sin)
        np.cos(att, self._cos)
        return self._products()

    def fill_parts(self, q_dot, q_ddot, g) -> np.ndarray:
        """
        Fill and return ``phi`` from components, as the control law holds them.

        ``q_dot`` and ``q_ddot`` are 6 floats, or 6 rows (N,) for N runs; ``g`` is G =
        ``(sin phi, sin theta, cos phi, cos theta)`` of q, 4 floats or rows.
        """
        dd, d, G = self._parts
        dd[...] = q_ddot
        d[...] = q_dot
        G[...] = g
        return self._products()

    def _products(self) -> np.ndarray:
        for col, row, out in self._factors:
            np.multiply(col, row, out)
        return self.phi


def basis_into(out: np.ndarray, q: np.ndarray, q_dot: np.ndarray,
               q_ddot: np.ndarray) -> np.ndarray:
    """Fill and return ``out`` (68,) or (N, 68), C-contiguous, from q, q_dot, q_ddot (6,)/(N,6)."""
    return BasisBuffer(out).fill(q, q_dot, q_ddot)


def basis(q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
    """Return phi(q, q_dot, q_ddot), shape (68,) (or (N, 68) for batched inputs)."""
    q = np.asarray(q, dtype=float)
    return basis_into(np.empty(q.shape[:-1] + (N_BASIS,)), q, np.asarray(q_dot, dtype=float),
                      np.asarray(q_ddot, dtype=float))


def basis_labels() -> list:
    """Return a human-readable label for each of the 68 entries, in layout order."""
    dof = ('x', 'y', 'z', 'phi', 'theta', 'psi')
    g = ('sin_phi', 'sin_theta', 'cos_phi', 'cos_theta')
    labels = [f'{d}_ddot' for d in dof] + [f'{d}_dot' for d in dof]
    labels += [f'{a}_dot*{b}_dot' for a in dof for b in dof]
    labels += list(g) + [f'{a}*{b}' for a in g for b in g]
    return labels
