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
The plant: one vehicle, its state, the actuators and the environment.

`Plant.step` applies the actuation mask and wrench limits, integrates the dynamics with
RK4 over one control period (optionally in sub-steps) and returns the new state with the
body acceleration evaluated at that state under the same applied wrench, which is what an
accelerometer would report just before the next command.
"""

import math
from typing import Optional, Sequence

from auv_sim.disturbances import Event, OceanCurrent, Schedule, WrenchPulse
from auv_sim.integrators import rk4, rk4_step
from auv_sim.model import Coefficients, derivative, step_error
from auv_sim.vehicle import dynamics, Vehicle
import numpy as np

__all__ = ['Plant', 'PlantError']


class PlantError(ValueError):
    """Invalid input to the plant (wrong size, not finite, bad step)."""


def _override(key: str, doc: str) -> property:
    """Return a property reading ``params[key]`` (else the vehicle's value) and setting it."""
    return property(lambda self: self.params.get(key, getattr(self.vehicle, key)),
                    lambda self, value: self.params.__setitem__(key, value), doc=doc)


class Plant:
    """
    A simulated vehicle.

    The state is integrated by `auv_sim.integrators.rk4` over `auv_sim.model.derivative`,
    compiled (`auv_sim.fast`, the kernels of `auv_sim.batch.BatchPlant` for one vehicle, in
    this thread) or, ``compiled=False``, the same source as plain Python (the result is the
    same to the bit; without numba's import, about 0.35 s and 110 MiB per process, for the
    ROS plant node, which the messaging bounds); ``reference=True`` uses the matrix-form
    `auv_sim.vehicle.dynamics` instead (slow; the independent check of the tests and the
    bench's anchor).  Both agree to rounding.

    ``eta0``, ``nu0``: initial pose (m, rad) and body velocity (m/s, rad/s); ``pulses``:
    external body wrenches; ``substeps``: RK4 sub-steps per step; ``effectiveness``: per DOF
    (1 = nominal), applied after the limits; ``events``: scheduled disturbances and faults
    (`auv_sim.disturbances.parse_events`).
    """

    def __init__(self, vehicle: Vehicle, eta0: Sequence[float] = (0.0,) * 6,
                 nu0: Sequence[float] = (0.0,) * 6, current: Optional[OceanCurrent] = None,
                 pulses: Sequence[WrenchPulse] = (), substeps: int = 1,
                 effectiveness: Optional[Sequence[float]] = None, reference: bool = False,
                 events: Sequence[Event] = (), compiled: bool = True):
        self.params = {'vehicle': vehicle}
        self.reference = bool(reference)
        self._fast = None
        if compiled and not self.reference:
            from auv_sim import fast  # numba: imported by the plants that use it
            self._fast = fast
        self.vehicle = vehicle
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise PlantError(f'Plant: substeps must be >= 1, got {substeps}')
        self.current = current or OceanCurrent()
        self.schedule = Schedule(events, pulses)
        self.events, self.pulses = self.schedule.events, self.schedule.pulses
        self._effectiveness0 = (np.ones(6) if effectiveness is None
                                else np.asarray(effectiveness, dtype=float))
        self._current0 = self.current.mean.copy()
        self._eta0 = self._vec('eta0', eta0)
        self._nu0 = self._vec('nu0', nu0)
        self.reset()

    @property
    def vehicle(self) -> Vehicle:
        """The simulated vehicle; setting it rebuilds the model's coefficients."""
        return self._vehicle

    @vehicle.setter
    def vehicle(self, vehicle: Vehicle) -> None:
        self._vehicle = vehicle
        self._coef = Coefficients(vehicle)
        self._K = self._coef.packed[None, :]
        self._tau_max = tuple(float(c) for c in vehicle.tau_max)
        self._mask = tuple(float(c) for c in vehicle.actuation_mask)
        self.params['vehicle'] = vehicle

    W = _override('W', 'Weight in use, N (a payload drop changes it).')
    B = _override('B', 'Buoyancy in use, N.')

    @staticmethod
    def _vec(name: str, value) -> np.ndarray:
        arr = np.array(value, dtype=float)
        if arr.shape != (6,):
            raise PlantError(f'Plant: {name} must have 6 entries, got shape {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise PlantError(f'Plant: {name} must be finite, got {arr.tolist()}')
        return arr

    def reset(self) -> None:
        """Return to the initial state at t = 0 (scheduled events pending again)."""
        self.effectiveness = self._effectiveness0.copy()
        self.current.mean = self._current0.copy()
        self.params.pop('W', None)
        self.params.pop('B', None)
        self.schedule.reset()
        self.t = 0.0
        self.x = np.concatenate((self._eta0, self._nu0))
        self.tau_applied = np.zeros(6)
        self.nu_dot = self.acceleration(self.x, self.tau_applied)

    @property
    def eta(self) -> np.ndarray:
        """Pose [x, y, z, phi, theta, psi], m and rad (a copy)."""
        return self.x[:6].copy()

    @property
    def nu(self) -> np.ndarray:
        """Body velocity [u, v, w, p, q, r], m/s and rad/s (a copy)."""
        return self.x[6:].copy()

    def _actuate(self, tau_cmd: list) -> list:
        """Return the delivered wrench as floats: clip to the limits, mask, effectiveness."""
        eff = self.effectiveness.tolist()
        lim, mask = self._tau_max, self._mask
        out = []
        for i in range(6):
            t, m = tau_cmd[i], lim[i]
            out.append((m if t > m else (-m if t < -m else t)) * mask[i] * eff[i])
        return out

    def sensor_ok(self, t: Optional[float] = None) -> bool:
        """Return False while a scheduled sensor dropout covers time ``t`` (default: now)."""
        return self.schedule.sensor_ok(self.t if t is None else t)

    def _update_params(self, t: float) -> None:
        p = self.params
        p['v_c'] = self.current.value() if self.current.active else None
        p['tau_dist'] = self.schedule.wrench(t)

    def _inputs(self, applied: list) -> tuple:
        """Return the model's inputs ``(tau, g, v_c)`` for the present params, as floats."""
        p = self.params
        v_c, td = p['v_c'], p['tau_dist']
        tau = applied if td is None else [a + b for a, b in zip(applied, td.tolist())]
        g = (self._coef.g_nominal if 'W' not in p and 'B' not in p
             else self._coef.restoring_coefficients(self.W, self.B))
        return tau, g, None if v_c is None else v_c.tolist()

    def _model(self, x: np.ndarray, inputs: tuple, h: float, substeps: int) -> np.ndarray:
        """
        Return ``x`` after ``substeps`` RK4 steps of ``h`` (0: the derivative at ``x``).

        A singular attitude raises its `KinematicsError` (`auv_sim.model.step_error`).
        """
        tau, g, vc = inputs
        if self._fast is None:
            xl = x.tolist()
            out = np.array(rk4(derivative, self.t, xl, h, substeps, self._coef, *inputs)
                           if substeps else derivative(self.t, xl, self._coef, *inputs))
        else:
            cols = (self._K, x[:, None], np.array(tau)[:, None], np.array(g)[:, None],
                    None if vc is None else np.array(vc)[:, None])
            out = (self._fast.rk4_rows(self.t, *cols, h, substeps, parallel=False) if substeps
                   else self._fast.derivative_rows(self.t, *cols, parallel=False))[:, 0]
        if not all(map(math.isfinite, out.tolist())):
            err = step_error(x, self._K[0], tau, g, vc, h, substeps)
            if err is not None:
                raise err
        return out

    def _nu_dot(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        if self.reference:
            return dynamics(self.t, x, tau, self.params)[6:]
        x = np.asarray(x, dtype=float)
        return self._model(x, self._inputs(np.asarray(tau, dtype=float).tolist()), 0.0, 0)[6:]

    def acceleration(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Return nu_dot at state ``x`` under the applied wrench ``tau``."""
        self._update_params(self.t)
        return self._nu_dot(x, tau)

    def step(self, tau_cmd: np.ndarray, dt: float):
        """
        Advance by ``dt`` (s) under the commanded body wrench ``tau_cmd`` (6,), N and N m.

        Return ``x = [eta, nu]`` (12,) at ``t + dt`` and ``nu_dot`` (6,), the body
        acceleration at the new state under the applied wrench.
        """
        tau_cmd = np.asarray(tau_cmd, dtype=float)
        if tau_cmd.shape != (6,):
            raise PlantError(f'Plant.step: tau must have 6 entries, got shape {tau_cmd.shape}')
        tau_list = tau_cmd.tolist()
        if not all(map(math.isfinite, tau_list)):
            raise PlantError(f'Plant.step: tau must be finite, got {tau_list}')
        if not (dt > 0.0 and math.isfinite(dt)):
            raise PlantError(f'Plant.step: dt must be finite and > 0, got {dt}')
        self.schedule.apply_due(self, self.t)
        applied = self._actuate(tau_list)
        self.tau_applied = np.array(applied)
        self._update_params(self.t)
        if self.reference:
            self.x = rk4_step(dynamics, self.t, self.x, self.tau_applied, self.params, dt,
                              self.substeps)
        else:
            self.x = self._model(self.x, self._inputs(applied), dt / self.substeps,
                                 self.substeps)
        self.current.advance(dt)
        self.t += dt
        self._update_params(self.t)
        self.nu_dot = self._nu_dot(self.x, self.tau_applied)
        return self.x.copy(), self.nu_dot.copy()
