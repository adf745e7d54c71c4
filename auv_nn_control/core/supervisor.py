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
The watchdog and hold policy around a controller, for the node and the numpy loops alike.

While measurements are missing (a sensor dropout) the actuators hold the last command until
the last measurement is older than ``timeout``; from then on the wrench is zero and the
controller is *stale*: the next measurement resumes control without adaptation (no valid
elapsed time).  The controller node and `auv_nn_control.sim.simulation` both run this class.

`TimeBase` keeps the node's stamps on one time base: a stamp more than ``time_jump_max`` ahead
of the last step, or behind it, is rejected; ``RESET_SAMPLES`` consistent stamps in a row on a
new base are a time-base reset (the step after it does not adapt), never a permanent lock-out.
"""

from typing import Optional

import numpy as np

__all__ = ['RESET_SAMPLES', 'Supervisor', 'TimeBase', 'WATCHDOG_TIMEOUT']

#: Seconds without a measurement after which the wrench is zeroed (the node's default).
WATCHDOG_TIMEOUT = 0.5
#: Consistent samples in a row on a new time base that make a time-base reset.
RESET_SAMPLES = 3


class Supervisor:
    """
    Hold the last command through short dropouts, zero it after ``timeout``.

    Parameters
    ----------
    timeout : float
        Age of the last measurement (s) beyond which the wrench is zero.

    """

    def __init__(self, timeout: float = WATCHDOG_TIMEOUT):
        self.timeout = float(timeout)
        self.reset()

    def reset(self) -> None:
        """Forget the last measurement and command."""
        self.last_t: Optional[float] = None
        self.stale = False
        self.held = None

    def resume(self) -> bool:
        """Clear the stale state on a fresh measurement; return True if it was stale."""
        was, self.stale = self.stale, False
        return was

    def measured(self, t: float) -> Optional[float]:
        """
        Register a measurement at time ``t``; return the controller's ``dt``.

        Returns
        -------
        float or None
            The time since the previous measurement, or None on the first one and after a
            watchdog trip (adaptation needs a valid elapsed time).

        """
        last, self.last_t = self.last_t, t
        if self.stale:   # the first measurement after a watchdog trip (`resume`)
            self.stale = False
            return None
        return None if last is None else t - last

    def command(self, tau) -> None:
        """Remember the command sent for the latest measurement."""
        self.held = tau

    def check(self, age: Optional[float], timeout: Optional[float] = None) -> bool:
        """
        Apply the watchdog to the age of the last measurement (s, None: never measured).

        ``timeout`` overrides the constructor's (a node whose parameter changed).

        Returns
        -------
        bool
            True when this call tripped the watchdog (the controller became stale).

        """
        limit = self.timeout if timeout is None else timeout
        if age is not None and age > limit and not self.stale:
            self.stale = True
            return True
        return False

    def hold(self, zero=None):
        """Return the held command, or the zero wrench when stale or nothing was sent."""
        if self.stale or self.held is None:
            return np.zeros(6) if zero is None else zero
        return self.held

    def missing(self, t: float, zero=None):
        """
        Return the wrench to send at time ``t`` without a measurement (held or zero).

        Parameters
        ----------
        t : float
            Present time, s (same clock as `measured`).
        zero : array_like, optional
            The zero wrench in the caller's layout; ``np.zeros(6)`` by default.

        """
        self.check(None if self.last_t is None else t - self.last_t)
        return self.hold(zero)


class TimeBase:
    """The stamp of the last step (``last``, ns) and the run of stamps off its time base."""

    def __init__(self):
        self.last: Optional[int] = None
        self.chain = None               # (t_ns, n): samples in a row off the time base

    def check(self, t_ns: int, jump_ns: int) -> str:
        """
        Classify a stamp: ``ok``, ``reset``, ``out_of_order`` or ``time_jump``.

        A stamp in ``(last, last + jump_ns]`` continues the base.  A run of `RESET_SAMPLES`
        other stamps, each after the previous by at most ``jump_ns``, is a ``reset``: the
        caller moves the base to them (``last = None``).
        """
        last = self.last
        if last is None or last < t_ns <= last + jump_ns:
            self.chain = None
            return 'ok'
        chain = self.chain
        n = chain[1] + 1 if chain is not None and chain[0] < t_ns <= chain[0] + jump_ns else 1
        self.chain = (t_ns, n)
        if n >= RESET_SAMPLES:
            self.chain = None
            return 'reset'
        return 'out_of_order' if t_ns <= last else 'time_jump'
