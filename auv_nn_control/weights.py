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
LPNN weight files: a warm start that carries its basis layout and vehicle name.

Format: a NumPy ``.npz`` archive (loaded with ``allow_pickle=False``) holding ``W`` (68 x 6,
float64) and ``meta``, a JSON string with ``format``, ``basis_layout``, ``n_basis``,
``vehicle`` and ``dof``.  A file whose layout, shape or vehicle does not match is refused
with the reason.
"""

import json
import os

from auv_nn_control.basis import BASIS_LAYOUT, N_BASIS
import numpy as np

__all__ = ['WeightFileError', 'save_weights', 'load_weights', 'FORMAT']

FORMAT = 'auv_nn_control.weights/1'
DOF = ['x', 'y', 'z', 'roll', 'pitch', 'yaw']


class WeightFileError(ValueError):
    """A weight file is unreadable or does not match the controller."""


def _layout():
    return [list(x) for x in BASIS_LAYOUT]


def save_weights(path: str, W: np.ndarray, vehicle: str) -> str:
    """
    Write weights to ``path`` (``.npz`` is appended if missing); return the path written.

    Parameters
    ----------
    path : str
        Target file.
    W : ndarray, shape (68, 6)
        Weights.
    vehicle : str
        Name of the vehicle the weights were learnt on.

    """
    W = np.asarray(W, dtype=float)
    if W.shape != (N_BASIS, 6) or not np.all(np.isfinite(W)):
        raise WeightFileError(f'{path}: weights must be finite, shape ({N_BASIS}, 6)')
    if not path.endswith('.npz'):
        path += '.npz'
    meta = {'format': FORMAT, 'basis_layout': _layout(), 'n_basis': N_BASIS,
            'vehicle': vehicle, 'dof': DOF}
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    tmp = path + '.tmp.npz'
    np.savez(tmp, W=W, meta=np.array(json.dumps(meta)))
    os.replace(tmp, path)
    return path


def load_weights(path: str, vehicle: str = '') -> np.ndarray:
    """
    Read weights, refusing a file that does not match.

    Parameters
    ----------
    path : str
        A file written by `save_weights`.
    vehicle : str
        If not empty, the file's vehicle must be this one.

    Returns
    -------
    ndarray, shape (68, 6)

    Raises
    ------
    WeightFileError
        With the file and the reason.

    """
    try:
        with np.load(path, allow_pickle=False) as z:
            W = np.array(z['W'], dtype=float)
            meta = json.loads(str(z['meta']))
    except FileNotFoundError as exc:
        raise WeightFileError(f'{path}: no such file') from exc
    except (OSError, ValueError, KeyError) as exc:
        raise WeightFileError(f'{path}: not a weight file ({exc})') from exc
    if meta.get('format') != FORMAT:
        raise WeightFileError(f'{path}: format {meta.get("format")!r}, expected {FORMAT!r}')
    if meta.get('basis_layout') != _layout() or meta.get('n_basis') != N_BASIS:
        raise WeightFileError(f"{path}: basis layout differs from this controller's")
    if W.shape != (N_BASIS, 6):
        raise WeightFileError(f'{path}: W has shape {W.shape}, expected ({N_BASIS}, 6)')
    if not np.all(np.isfinite(W)):
        raise WeightFileError(f'{path}: W holds non-finite values')
    if vehicle and meta.get('vehicle') != vehicle:
        raise WeightFileError(
            f'{path}: learnt on vehicle {meta.get("vehicle")!r}, this controller runs '
            f'{vehicle!r}')
    return W
