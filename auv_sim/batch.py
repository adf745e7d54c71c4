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
N vehicles with different parameters, stepped together: the batched plant.

`VehicleBatch` stacks the parameters of N `auv_sim.vehicle.Vehicle` objects along a leading
axis; `BatchPlant` is the batched `auv_sim.simulator.Plant`: the same equations
(`auv_sim.model.derivative`) and the same RK4 (`auv_sim.integrators.rk4`), compiled and run
vehicle by vehicle on all cores (`auv_sim.fast`), under the same disturbances
(`auv_sim.disturbances`: ocean current with its Gauss-Markov part, wrench pulses, scheduled
current steps, actuator losses and payload drops), on numpy rows of N values.  Public arrays
have the batch axis first (``x`` is ``(N, 12)``); inside, the state is kept component-major,
``(12, N)``.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple, Union

from auv_sim.arrays import freeze_rows
from auv_sim.disturbances import Event, OceanCurrent, Schedule, WrenchPulse
from auv_sim.model import packed, restoring_coefficients, step_error
from auv_sim.vehicle import Vehicle
import numpy as np

__all__ = ['BatchError', 'BatchPlant', 'VehicleBatch']

ArrayLike = Union[float, Sequence[float], np.ndarray]


class BatchError(ValueError):
    """Invalid batch input: wrong shape, not finite, or a bad step."""


@dataclass(frozen=True)
class VehicleBatch:
    """
    The parameters of N vehicles stacked along a leading axis.

    Attributes
    ----------
    names : tuple of str
    M_RB, M_A, M_inv : ndarray, shape (N, 6, 6)
        Rigid-body and added mass matrices and the inverse of their sum.
    D_L : ndarray, shape (N, 6)
        Linear damping, positive.
    Q, L : ndarray, shape (N, 6, 6)
        Quadratic damping and lift derivatives (`auv_sim.vehicle.Vehicle`).
    W, B : ndarray, shape (N,)
        Weight and buoyancy, N.
    r_G, r_B : ndarray, shape (N, 3)
        Centres of gravity and buoyancy, m.
    actuation_mask, tau_max : ndarray, shape (N, 6)
        Actuated DOFs (1/0) and wrench limits (N, N m).

    """

    names: tuple
    M_RB: np.ndarray
    M_A: np.ndarray
    M_inv: np.ndarray
    D_L: np.ndarray
    Q: np.ndarray
    L: np.ndarray
    W: np.ndarray
    B: np.ndarray
    r_G: np.ndarray
    r_B: np.ndarray
    actuation_mask: np.ndarray
    tau_max: np.ndarray

    def __post_init__(self):
        n = len(self.names)
        if n < 1:
            raise BatchError('VehicleBatch: needs at least one vehicle')
        shapes = {'M_RB': (6, 6), 'M_A': (6, 6), 'M_inv': (6, 6), 'D_L': (6,), 'Q': (6, 6),
                  'L': (6, 6), 'W': (), 'B': (), 'r_G': (3,), 'r_B': (3,),
                  'actuation_mask': (6,), 'tau_max': (6,)}
        freeze_rows(self, shapes, n, BatchError, 'VehicleBatch', finite=True)
        object.__setattr__(self, 'names', tuple(str(s) for s in self.names))

    @classmethod
    def from_vehicles(cls, vehicles: Sequence[Vehicle]) -> 'VehicleBatch':
        """
        Stack the parameters of a sequence of vehicles.

        Parameters
        ----------
        vehicles : sequence of Vehicle
            One per batch member (the same object may appear several times).

        Returns
        -------
        VehicleBatch

        """
        vs = list(vehicles)
        if not vs:
            raise BatchError('VehicleBatch.from_vehicles: needs at least one vehicle')
        return cls(
            names=tuple(v.name for v in vs),
            **{f: np.array([getattr(v, f) for v in vs], dtype=float)
               for f in ('M_RB', 'M_A', 'M_inv', 'D_L', 'Q', 'L', 'W', 'B', 'r_G', 'r_B',
                         'actuation_mask', 'tau_max')})

    def __len__(self) -> int:
        """Return the number of vehicles N."""
        return len(self.names)


def _rows(name: str, value, n: int, width: int, allow_none: bool = True):
    """Return an input as component-major rows ``(width, N)``, or None."""
    if value is None:
        if allow_none:
            return None
        raise BatchError(f'{name}: required')
    arr = np.asarray(value, dtype=float)
    if arr.shape == (width,):
        arr = np.broadcast_to(arr, (n, width))
    if arr.shape != (n, width):
        raise BatchError(f'{name}: must have shape ({n}, {width}) or ({width},), got '
                         f'{arr.shape}')
    return np.ascontiguousarray(arr.T)


class BatchPlant:
    """
    N simulated vehicles (the batched `auv_sim.simulator.Plant`).

    Parameters
    ----------
    vehicles : VehicleBatch or sequence of Vehicle
    eta0, nu0 : ndarray, shape (N, 6) or (6,)
        Initial poses (m, rad) and body velocities (m/s, rad/s).
    v_c : ndarray, shape (N, 3) or (3,), optional
        Constant NED ocean current per vehicle, m/s (when no ``current`` is given); it can
        be changed step by step through the ``v_c_next`` argument of `step_rows`.
    substeps : int
        RK4 sub-steps per step.
    singular : str
        At a singular attitude (``|cos theta| < COS_THETA_MIN``): ``'raise'`` a
        `KinematicsError` naming the vehicle, or ``'nan'``: that vehicle's state becomes NaN
        and the others go on (Monte Carlo).
    effectiveness : ndarray, shape (N, 6) or (6,), optional
        Actuator effectiveness per DOF (1 = nominal), applied after the limits and the mask
        as in `auv_sim.simulator.Plant`.
    current : OceanCurrent, optional
        A batched current (``v_c`` of shape (N, 3), one seed per vehicle).
    pulses : sequence of WrenchPulse
        Body wrench disturbances, the same for every vehicle.
    events : sequence of Event
        Scheduled disturbances and faults, the same for every vehicle.
    threads : int, optional
        Threads the vehicles are stepped on (default: numba's, all cores or
        ``NUMBA_NUM_THREADS``); the result does not depend on it.

    """

    def __init__(self, vehicles: Union[VehicleBatch, Sequence[Vehicle]],
                 eta0: ArrayLike = (0.0,) * 6, nu0: ArrayLike = (0.0,) * 6,
                 v_c: Optional[np.ndarray] = None, substeps: int = 1, singular: str = 'raise',
                 effectiveness: Optional[ArrayLike] = None,
                 current: Optional[OceanCurrent] = None, pulses: Sequence[WrenchPulse] = (),
                 events: Sequence[Event] = (), threads: Optional[int] = None):
        self.batch = (vehicles if isinstance(vehicles, VehicleBatch)
                      else VehicleBatch.from_vehicles(vehicles))
        self.n = n = len(self.batch)
        if singular not in ('raise', 'nan'):
            raise ValueError(f"singular: must be 'raise' or 'nan', got {singular!r}")
        self.singular = singular
        self.threads = threads
        from auv_sim import fast  # numba: imported by the plants that use it
        self._fast = fast
        self._K = packed(self.batch)
        self._g_nominal = self._restoring(self.batch.W, self.batch.B)
        self.substeps = int(substeps)
        if self.substeps < 1:
            raise BatchError(f'BatchPlant: substeps must be >= 1, got {substeps}')
        self._eta0 = self._finite('eta0', _rows('eta0', eta0, n, 6, allow_none=False))
        self._nu0 = self._finite('nu0', _rows('nu0', nu0, n, 6, allow_none=False))
        if current is None:
            vc = _rows('v_c', (0.0,) * 3 if v_c is None else v_c, n, 3)
            current = OceanCurrent(self._finite('v_c', vc).T, seed=[0] * n)
        if current.mean.shape != (n, 3):
            raise BatchError(f'BatchPlant: the current must have shape ({n}, 3), got '
                             f'{current.mean.shape}')
        self.current = current
        self._current0 = current.mean.copy()
        eff = _rows('effectiveness', (1.0,) * 6 if effectiveness is None else effectiveness,
                    n, 6)
        self._eff0 = self._finite('effectiveness', eff).T
        self.schedule = Schedule(events, pulses)
        self._tau_max = np.ascontiguousarray(self.batch.tau_max.T)
        self._mask = np.ascontiguousarray(self.batch.actuation_mask.T)
        self._x = np.zeros((12, n))
        self._nu_dot = np.zeros((6, n))
        self.reset()

    @staticmethod
    def _finite(name: str, arr: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(arr)):
            raise BatchError(f'BatchPlant: {name} must be finite')
        return arr

    def reset(self) -> None:
        """Return every vehicle to its initial state at t = 0 (events pending again)."""
        self.t = 0.0
        self.current.mean = self._current0.copy()
        self.effectiveness = self._eff0.copy()
        self.W, self.B = self.batch.W, self.batch.B  # a payload drop replaces them
        self.schedule.reset()
        self._x[0:6] = self._eta0
        self._x[6:12] = self._nu0
        self._F = np.zeros((6, self.n))
        self._nu_dot[:] = self._derivative(self._x)[6:12]

    def _restoring(self, W, B) -> np.ndarray:
        """Return the restoring coefficients (4, N) at weights ``W`` and buoyancies ``B``."""
        g = restoring_coefficients(W, B, self.batch.r_G, self.batch.r_B)
        return np.array([np.broadcast_to(gi, (self.n,)) for gi in g], dtype=float)

    def _inputs(self) -> tuple:
        """Return the model's inputs ``(tau, g, v_c)`` as rows, at the present time."""
        tau = self._F
        td = self.schedule.wrench(self.t)
        if td is not None:
            tau = tau + np.asarray(td, dtype=float)[:, None]
        nominal = self.W is self.batch.W and self.B is self.batch.B
        g = self._g_nominal if nominal else self._restoring(self.W, self.B)
        vc = self.current.value().T if self.current.active else None
        return tau, g, vc

    def _checked(self, out: np.ndarray, x: np.ndarray, inputs: tuple, h: float,
                 substeps: int) -> np.ndarray:
        """Return ``out``, or raise the `KinematicsError` of the first singular vehicle."""
        if self.singular == 'nan' or np.isfinite(out).all():
            return out
        tau, g, vc = inputs
        for i in np.flatnonzero(~np.isfinite(out).all(axis=0)):
            err = step_error(x[:, i], self._K[i], tau[:, i], g[:, i],
                             None if vc is None else vc[:, i], h, substeps,
                             f' for vehicle {i} ({self.batch.names[i]})')
            if err is not None:
                raise err
        return out

    def _derivative(self, x) -> np.ndarray:
        inputs = self._inputs()
        with self._fast.threads(self.threads):
            out = self._fast.derivative_rows(self.t, self._K, x, *inputs)
        return self._checked(out, x, inputs, 0.0, 0)

    @property
    def x(self) -> np.ndarray:
        """States ``[eta, nu]``, shape (N, 12) (a copy)."""
        return self._x.T.copy()

    @property
    def nu_dot(self) -> np.ndarray:
        """Body accelerations at the present state under the applied wrench, (N, 6)."""
        return self._nu_dot.T.copy()

    @property
    def tau_applied(self) -> np.ndarray:
        """The wrenches the actuators delivered in the last step, (N, 6)."""
        return self._F.T.copy()

    def rows(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return views ``(eta, nu, nu_dot)``, each (6, N), of the internal state (no copy)."""
        return self._x[0:6], self._x[6:12], self._nu_dot

    def sensor_ok(self, t: Optional[float] = None) -> bool:
        """Return False while a scheduled sensor dropout covers time ``t`` (default: now)."""
        return self.schedule.sensor_ok(self.t if t is None else t)

    def step_rows(self, tau_cmd: np.ndarray, dt: float,
                  v_c_next: Optional[np.ndarray] = None) -> None:
        """
        Advance by ``dt`` under commanded wrenches given component-major, ``(6, N)``.

        The actuators clip to ``tau_max``, apply the mask and the effectiveness, as
        `auv_sim.simulator.Plant`; the scheduled events, pulses and the current act as there.

        Parameters
        ----------
        tau_cmd : ndarray, shape (6, N)
            Commanded body wrenches, N and N m.
        dt : float
            Step, s.
        v_c_next : ndarray, shape (3, N), optional
            NED current from ``t + dt`` on (component-major, m/s): the acceleration at the
            new state and the next step use it.  Held when omitted.

        """
        self.schedule.apply_due(self, self.t)
        F = np.clip(tau_cmd, -self._tau_max, self._tau_max)
        F *= self._mask
        F *= self.effectiveness.T
        self._F = F
        inputs, h = self._inputs(), dt / self.substeps
        with self._fast.threads(self.threads):
            x = self._fast.rk4_rows(self.t, self._K, self._x, *inputs, h, self.substeps)
        self._x[:] = self._checked(x, self._x, inputs, h, self.substeps)
        self.current.advance(dt)
        self.t += dt
        if v_c_next is not None:
            self.current.mean = np.array(v_c_next, dtype=float).T
        self._nu_dot[:] = self._derivative(self._x)[6:12]

    def step(self, tau_cmd: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
        """
        Advance every vehicle by ``dt`` under the commanded wrenches.

        Parameters
        ----------
        tau_cmd : ndarray, shape (N, 6)
            Commanded body wrenches, N and N m.
        dt : float
            Step, s.

        Returns
        -------
        x : ndarray, shape (N, 12)
            States at ``t + dt``.
        nu_dot : ndarray, shape (N, 6)
            Body accelerations at the new states under the applied wrenches.

        """
        tau = np.asarray(tau_cmd, dtype=float)
        if tau.shape != (self.n, 6):
            raise BatchError(f'BatchPlant.step: tau must have shape ({self.n}, 6), got '
                             f'{tau.shape}')
        if not np.all(np.isfinite(tau)):
            raise BatchError('BatchPlant.step: tau must be finite')
        if not (dt > 0.0 and np.isfinite(dt)):
            raise BatchError(f'BatchPlant.step: dt must be finite and > 0, got {dt}')
        self.step_rows(tau.T, dt)
        return self.x, self.nu_dot
