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
Which steps publish the controller's telemetry, for the node and the re-evaluation alike.

A step is due when it is every ``decimation``-th step (counted from 1) and its stamp starts a new
period of ``1 / rate`` seconds of the stamps' time (simulated time in lock-step; 0 Hz: every
step).  The periods count from t = 0, so at 1 kHz and 100 Hz the telemetry comes at t = 0,
10 ms, 20 ms...: deterministic, decided by the stamps, never by the wall clock.  A stamp a
hair before a period boundary (a time in float seconds rounded to ns) counts in the next
period.
"""

from typing import Optional

__all__ = ['TelemetryGate']

_NS = 1_000_000_000


class TelemetryGate:
    """
    Decide step by step whether the telemetry of a step goes out.

    Examples
    --------
    >>> gate = TelemetryGate()
    >>> [k for k in range(1, 31) if gate.due(k, (k - 1) * 1_000_000, 100.0, 1)]
    [1, 11, 21]

    """

    def __init__(self) -> None:
        self.period: Optional[int] = None    # the period of the last step that was due

    def reset(self) -> None:
        """Forget the last period (a cleanup: the next due step publishes)."""
        self.period = None

    def due(self, k: int, t_ns: int, rate: float, decimation: int) -> bool:
        """
        Return whether step ``k`` (counted from 1), stamped ``t_ns``, publishes telemetry.

        Parameters
        ----------
        k : int
            Steps done, this one included.
        t_ns : int
            The step's stamp, ns.
        rate : float
            At most this many steps per second of stamp time (0: no limit), Hz.
        decimation : int
            Only every ``decimation``-th step.

        """
        if k % decimation:
            return False
        if rate <= 0.0:
            return True
        width = max(1, round(_NS / rate))
        period = (t_ns + width // 1000) // width
        if period == self.period:
            return False
        self.period = period
        return True
