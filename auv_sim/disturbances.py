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
Environmental disturbances: ocean current and external wrenches.

All processes are seeded and advance with the simulation step, so a run is reproducible.
"""

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

__all__ = ['OceanCurrent', 'WrenchPulse', 'pulse_wrench']


class OceanCurrent:
    """
    Irrotational ocean current in NED: a constant part plus first-order Gauss-Markov noise.

    ``v_dot = -v / T + w``, ``w`` white with standard deviation ``sigma`` in steady state,
    integrated exactly over each step.

    Parameters
    ----------
    v_c : sequence of 3 floats
        Constant NED current, m/s.
    sigma : float
        Steady-state standard deviation of the Gauss-Markov part per axis, m/s.
    time_constant : float
        Correlation time T, s.
    seed : int
        Seed of the noise generator.

    """

    def __init__(self, v_c: Sequence[float] = (0.0, 0.0, 0.0), sigma: float = 0.0,
                 time_constant: float = 30.0, seed: int = 0):
        self.mean = np.array(v_c, dtype=float)
        if self.mean.shape != (3,) or not np.all(np.isfinite(self.mean)):
            raise ValueError(f'OceanCurrent: v_c must be 3 finite numbers, got {v_c!r}')
        if sigma < 0.0 or time_constant <= 0.0:
            raise ValueError('OceanCurrent: sigma must be >= 0 and time_constant > 0, got '
                             f'{sigma}, {time_constant}')
        self.sigma = float(sigma)
        self.time_constant = float(time_constant)
        self._rng = np.random.default_rng(seed)
        self._gm = np.zeros(3)

    @property
    def active(self) -> bool:
        """Return True when the current can be non-zero."""
        return self.sigma > 0.0 or bool(self.mean.any())

    def value(self) -> np.ndarray:
        """Return the present NED current, m/s."""
        return self.mean + self._gm

    def advance(self, dt: float) -> None:
        """Advance the Gauss-Markov part by ``dt`` seconds."""
        if self.sigma == 0.0:
            return
        a = np.exp(-dt / self.time_constant)
        self._gm = a * self._gm + self.sigma * np.sqrt(1.0 - a * a) * self._rng.standard_normal(3)


@dataclass(frozen=True)
class WrenchPulse:
    """A body-frame wrench applied during ``[t_start, t_start + duration)``."""

    t_start: float
    duration: float
    wrench: tuple


def pulse_wrench(pulses: Sequence[WrenchPulse], t: float) -> Optional[np.ndarray]:
    """Return the sum of the pulses active at ``t``, or None if none is active."""
    out = None
    for p in pulses:
        if p.t_start <= t < p.t_start + p.duration:
            w = np.asarray(p.wrench, dtype=float)
            out = w if out is None else out + w
    return out
