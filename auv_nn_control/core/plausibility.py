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
Input checks of the controller: the plausibility limits, the vehicle envelope, the IMU fields.

Implausible and rejected: any |value| above ``input_limit``, and anything outside the
vehicle's envelope (``envelope.*``: body speed, rate, linear and angular acceleration of odom,
accel and trajectory; pitch beyond ``envelope.pitch_max``, where the Euler kinematics become
singular at 90 degrees).
"""

from typing import Any, Mapping, Optional, Sequence

import numpy as np

__all__ = ['Plausibility', 'imu_problem']

NAMES = ('odom pose', 'odom twist', 'accel', 'trajectory pose', 'trajectory twist',
         'trajectory accel')
#: (input index, first entry, envelope parameter, part) of the envelope checks.
_RULES = ((1, 0, 'envelope.speed_max', 'linear'), (1, 3, 'envelope.rate_max', 'angular'),
          (2, 0, 'envelope.accel_max', 'linear'),
          (2, 3, 'envelope.angular_accel_max', 'angular'))


class Plausibility:
    """
    The checks of the six inputs (eta, nu, nu_dot, eta_d, nu_d, nu_dot_d) against limits ``p``.

    ``p`` maps ``input_limit`` and the ``envelope.*`` names to their values.
    """

    def __init__(self, p: Mapping[str, Any]):
        self.p = p
        # The tightest bound of each of the 36 entries: one vector comparison passes a
        # plausible step; any other goes through the checks that name the failure.
        lim = np.full(36, float(p['input_limit']))
        for offset in (0, 3):
            for i, j, key, _ in _RULES:
                k = 6 * (offset + i) + j
                lim[k:k + 3] = np.minimum(lim[k:k + 3], p[key])
            lim[6 * offset + 4] = min(lim[6 * offset + 4], p['envelope.pitch_max'])
        self._lim, self._lim_measured = lim, lim[:18].copy()

    def __call__(self, inputs: Sequence[np.ndarray], desired_ok: bool = False) -> Optional[str]:
        """
        Return why the inputs lie outside ``input_limit`` or the envelope, or None.

        ``desired_ok``: the last three inputs (the trajectory) passed before; only the first
        three are compared unless one fails.
        """
        if desired_ok:
            if (np.abs(np.concatenate(inputs[:3])) <= self._lim_measured).all():
                return None
        elif (np.abs(np.concatenate(inputs)) <= self._lim).all():
            return None
        return self._why(inputs)

    def _why(self, inputs: Sequence[np.ndarray]) -> Optional[str]:
        p = self.p
        v = np.concatenate(inputs).tolist()
        limit = p['input_limit']
        if max(map(abs, v)) > limit:
            name, arr = next((n, x) for n, x in zip(NAMES, inputs) if np.abs(x).max() > limit)
            return f'{name} has |value| > input_limit {limit:g}: {arr.tolist()}'
        for offset in (0, 3):
            for i, j, key, part in _RULES:
                k = 6 * (offset + i) + j
                if max(abs(v[k]), abs(v[k + 1]), abs(v[k + 2])) > p[key]:
                    return (f'{NAMES[offset + i]} {part} {v[k:k + 3]} outside the vehicle '
                            f'envelope: {key} = {p[key]:g}')
        pitch_max = p['envelope.pitch_max']
        for i in (0, 3):
            theta = v[6 * i + 4]
            if abs(theta) > pitch_max:
                return (f'{NAMES[i]} pitch {theta:.6f} rad outside the vehicle envelope: '
                        f'envelope.pitch_max = {pitch_max:g} (Euler kinematics are singular '
                        'at pi/2)')
        return None


def imu_problem(q: np.ndarray, f: np.ndarray, omega: np.ndarray,
                covariances: Sequence[np.ndarray], given: bool) -> Optional[str]:
    """Return why an IMU sample is refused (a non-finite field, |q| not 1), or None."""
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(omega))
            and all(np.all(np.isfinite(c)) for c in covariances)
            and (not given or np.all(np.isfinite(q)))):
        return 'imu: a field is not finite'
    if given and abs(float(np.linalg.norm(q)) - 1.0) > 1e-3:
        return (f'imu orientation: |q| = {float(np.linalg.norm(q)):.6g}, must be within 1e-3 '
                'of 1')
    return None
