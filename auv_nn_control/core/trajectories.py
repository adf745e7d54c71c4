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

"""Desired motions q_d(t), earth-fixed; `desired_to_body` gives the topic's body-frame form."""

import math
from typing import Mapping, Sequence

import numpy as np

__all__ = [
    'Trajectory', 'PaperTrajectory', 'HoldTrajectory', 'WaypointTrajectory', 'HelixTrajectory',
    'TrajectoryError', 'make_trajectory', 'TRAJECTORY_TYPES',
]


class TrajectoryError(ValueError):
    """Invalid trajectory specification; the message names the field."""


def _vec(name, value, n=6):
    arr = np.array(value, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise TrajectoryError(f'{name}: must be {n} finite numbers, got {value!r}')
    return arr


class Trajectory:
    """Base class of desired motions."""

    def sample(self, t: float):
        """
        Return ``(eta_d, eta_dot_d, eta_ddot_d)`` at time t (s), new arrays of shape (6,).

        A function of t alone: `auv_nn_control.sim.loop.closed_loop` samples many steps ahead.
        """
        raise NotImplementedError


class PaperTrajectory(Trajectory):
    """
    The paper's desired motion (eq. 29): ``q_dot_d = [u0 + a sin(w t), 0, 0, 0, 0, 0]``.

    Integrated from ``eta0``; ``omega`` w rad/s (not in the paper), mean surge ``u0`` m/s
    (paper 2.5), ``amplitude`` a m/s (paper 1).
    """

    def __init__(self, omega: float = 0.5, u0: float = 2.5, amplitude: float = 1.0,
                 eta0: Sequence[float] = (0.0,) * 6):
        if not (omega > 0.0 and math.isfinite(omega)):
            raise TrajectoryError(f'trajectory.omega: must be finite and > 0, got {omega}')
        for name, v in (('u0', u0), ('amplitude', amplitude)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise TrajectoryError(f'trajectory.{name}: must be a finite number, got {v!r}')
        self.omega, self.u0, self.amplitude = float(omega), float(u0), float(amplitude)
        self.eta0 = _vec('trajectory.eta0', eta0)

    def sample(self, t: float):
        w, a = self.omega, self.amplitude
        eta = self.eta0.copy()
        eta[0] += self.u0 * t + (a / w) * (1.0 - math.cos(w * t))
        eta_dot = np.zeros(6)
        eta_dot[0] = self.u0 + a * math.sin(w * t)
        eta_ddot = np.zeros(6)
        eta_ddot[0] = a * w * math.cos(w * t)
        return eta, eta_dot, eta_ddot


class HoldTrajectory(Trajectory):
    """Hold a constant pose."""

    def __init__(self, eta: Sequence[float] = (0.0,) * 6):
        self.eta = _vec('trajectory.eta', eta)

    def sample(self, t: float):
        return self.eta.copy(), np.zeros(6), np.zeros(6)


class WaypointTrajectory(Trajectory):
    """
    Rest-to-rest quintic (minimum-jerk, C2) segments through >= 2 poses at increasing times.

    Angles are unwrapped between successive waypoints (shortest turn); held at the ends.
    """

    def __init__(self, waypoints: Sequence[Sequence[float]], times: Sequence[float]):
        pts = [_vec(f'trajectory.waypoints[{i}]', p) for i, p in enumerate(waypoints)]
        if len(pts) < 2:
            raise TrajectoryError('trajectory.waypoints: need at least two waypoints')
        tt = np.array(times, dtype=float)
        if tt.shape != (len(pts),) or not np.all(np.isfinite(tt)) or np.any(np.diff(tt) <= 0.0):
            raise TrajectoryError(
                'trajectory.times: need one finite, strictly increasing time per waypoint')
        P = np.array(pts)
        for i in range(1, len(P)):
            d = P[i, 3:] - P[i - 1, 3:]
            P[i, 3:] = P[i - 1, 3:] + (d + np.pi) % (2 * np.pi) - np.pi
        self.points, self.times = P, tt

    def sample(self, t: float):
        tt, P = self.times, self.points
        if t <= tt[0]:
            return P[0].copy(), np.zeros(6), np.zeros(6)
        if t >= tt[-1]:
            return P[-1].copy(), np.zeros(6), np.zeros(6)
        k = int(np.searchsorted(tt, t, side='right') - 1)
        T = tt[k + 1] - tt[k]
        tau = (t - tt[k]) / T
        h = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        hd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        hdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / (T * T)
        d = P[k + 1] - P[k]
        return P[k] + h * d, hd * d, hdd * d


class HelixTrajectory(Trajectory):
    """
    A helix about a vertical axis, heading along the tangent, roll and pitch zero.

    ``x = xc + R sin(w t)``, ``y = yc + R (1 - cos(w t))``, ``z = z0 + v_z t``, ``psi = w t``.
    """

    def __init__(self, radius: float = 10.0, omega: float = 0.1, climb_rate: float = 0.0,
                 center: Sequence[float] = (0.0, 0.0, 0.0)):
        if not (radius > 0.0 and omega != 0.0 and math.isfinite(radius * omega * climb_rate)):
            raise TrajectoryError('trajectory: helix needs radius > 0 and omega != 0, finite')
        self.R, self.w, self.vz = float(radius), float(omega), float(climb_rate)
        self.c = _vec('trajectory.center', center, 3)

    def sample(self, t: float):
        # A negative omega turns the other way round; the signed radius keeps the heading
        # along the velocity.
        R, w = math.copysign(self.R, self.w), self.w
        s, c = math.sin(w * t), math.cos(w * t)
        eta = np.array([self.c[0] + R * s, self.c[1] + R * (1 - c), self.c[2] + self.vz * t,
                        0.0, 0.0, w * t])
        eta_dot = np.array([R * w * c, R * w * s, self.vz, 0.0, 0.0, w])
        eta_ddot = np.array([-R * w * w * s, R * w * w * c, 0.0, 0.0, 0.0, 0.0])
        return eta, eta_dot, eta_ddot


TRAJECTORY_TYPES = {'paper': PaperTrajectory, 'hold': HoldTrajectory,
                    'waypoints': WaypointTrajectory, 'helix': HelixTrajectory}


def make_trajectory(spec: Mapping, where: str = 'trajectory') -> Trajectory:
    """Build a trajectory from a mapping ``{type: ..., <constructor arguments>}``."""
    if not isinstance(spec, Mapping) or 'type' not in spec:
        raise TrajectoryError(f'{where}: must be a mapping with a "type" key')
    kind = spec['type']
    if kind not in TRAJECTORY_TYPES:
        raise TrajectoryError(
            f'{where}.type: must be one of {sorted(TRAJECTORY_TYPES)}, got {kind!r}')
    args = {k: v for k, v in spec.items() if k != 'type'}
    try:
        return TRAJECTORY_TYPES[kind](**args)
    except TypeError as exc:
        raise TrajectoryError(f'{where}: bad arguments for {kind!r}: {exc}') from exc
    except TrajectoryError as exc:
        msg = str(exc)
        raise TrajectoryError(msg if msg.startswith(where) else f'{where}: {msg}') from exc
