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
The one sampled-data closed loop: plant + controller + trajectory, one vehicle or N.

Each step k at ``t_k = k dt``:

1. the trajectory gives the desired motion at t_k (sent in body form, as on the topic;
   sampled and converted `DESIRED_CHUNK` steps at a time, the trajectory being a function
   of t);
2. the sensors measure the plant at t_k: eta, nu and nu_dot (nu_dot evaluated at the state
   under the previous wrench: one sample old) with the odometry noise, and the IMU
   (`auv_sim.sensors.ImuModel`, every step, as the plant node publishes it); the controller's
   acceleration source (`auv_nn_control.core.sensing.AccelSource`: topic, imu or estimate)
   gives the nu_dot it uses, and the controller computes tau_k; without a measurement (a
   sensor dropout) the `auv_nn_control.core.supervisor.Supervisor` holds the last command,
   then zero;
3. the plant integrates over [t_k, t_k + dt] with tau_k held.

`closed_loop` runs this sequence for `SinglePlantIO` (one `auv_sim.simulator.Plant`, used by
`auv_nn_control.sim.simulation.run`) and `BatchPlantIO` (N vehicles on
`auv_sim.batch.BatchPlant`, used by `auv_nn_control.sim.simulation.run_batch` and Monte Carlo),
with the same disturbance classes (`auv_sim.disturbances`) and the same supervisor.
"""

from typing import Callable, Optional, Sequence

from auv_nn_control.core.control_law import desired_to_body, desired_to_earth
from auv_nn_control.core.sensing import AccelSource
from auv_nn_control.core.supervisor import Supervisor
from auv_sim.batch import BatchPlant, VehicleBatch
from auv_sim.disturbances import Event, OceanCurrent, SensorNoise, WrenchPulse
from auv_sim.kinematics import COS_THETA_MIN, KinematicsError
from auv_sim.sensors import ImuModel
from auv_sim.simulator import Plant
import numpy as np

__all__ = ['BatchPlantIO', 'SinglePlantIO', 'BatchStats', 'closed_loop', 'DESIRED_CHUNK']

#: Threads of the batched plant in a closed loop.  The plant is a tenth of a closed-loop step
#: (the controller's numpy is the rest, in this thread); on a shared machine a second thread
#: waits for a core at every step and the loop runs 1x to 4x slower, on one thread it runs as
#: fast as with two when the cores are idle (BENCHMARKS.md).  Monte Carlo workers are
#: processes: one thread each.
PLANT_THREADS = 1


def closed_loop(plant, control: Callable, trajectory, dt: float, steps: int,
                supervisor: Supervisor, observe: Callable,
                progress: Optional[Callable[[int], None]] = None,
                source: Optional[AccelSource] = None) -> None:
    """
    Run ``steps`` control steps.

    Parameters
    ----------
    plant : SinglePlantIO or BatchPlantIO
        The vehicle(s), sensors and actuators.
    control : callable
        ``control(dt, eta, nu, nu_dot, eta_d, nu_d, nu_dot_d, earth_d=...) -> ControlOutput``
        (a controller's ``update`` or ``update_rows``).
    trajectory : object
        Gives ``sample(t) -> (eta_d, q_dot_d, q_ddot_d)``.
    dt : float
        Control period, s.
    steps : int
        Number of steps.
    supervisor : Supervisor
        The hold policy through dropouts.
    observe : callable
        ``observe(k, t, truth, eta_d, q_dot_d, out, tau)`` after each step: ``truth`` the
        plant's (eta, nu, nu_dot) at t_k, ``out`` the ControlOutput (None in a dropout),
        ``tau`` the command sent.
    progress : callable, optional
        Called with the number of steps done, about every 2 % of the run.
    source : AccelSource, optional
        The controller's acceleration source (None or ``topic``: the measured nu_dot).

    """
    every = max(1, steps // 50)
    if source is not None and source.kind == 'topic':
        source = None
    truth_of, measure, desired, step = plant.truth, plant.measure, plant.desired, plant.step
    measured, command = supervisor.measured, supervisor.command
    k0 = k1 = 0
    for k in range(steps):
        if k == k1:
            k0, k1 = k, min(k + DESIRED_CHUNK, steps)
            samples, nu_ds, nu_dot_ds, *earth_ds = _desired(trajectory, dt, k0, k1)
        t, i = k * dt, k - k0
        eta_d, q_dot_d, q_ddot_d = samples[i]
        truth = truth_of()
        meas = measure(k, t, truth, dt)
        if meas is not None and source is not None:
            meas = plant.sensed(source, t, meas)
        if meas is None:
            out = None
            tau = supervisor.missing(t, plant.zero)
        else:
            out = control(measured(t), *meas, *desired(eta_d, nu_ds[i], nu_dot_ds[i]),
                          earth_d=desired(earth_ds[0][i], earth_ds[1][i]))
            tau = out.tau
            command(tau)
        step(k, tau, dt)
        observe(k, t, truth, eta_d, q_dot_d, out, tau)
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1)


#: Steps whose desired motion `closed_loop` converts to body form in one call.
DESIRED_CHUNK = 1000


def _desired(trajectory, dt: float, k0: int, k1: int) -> tuple:
    """
    Return the samples of steps ``k0 <= k < k1`` and the desired motion the controller sees.

    Returns the list of ``trajectory.sample(t_k)``, then arrays (k1 - k0, 6): ``nu_d`` and
    ``nu_dot_d`` (`desired_to_body`, as on the topic), ``q_dot_d`` and ``q_ddot_d`` (their
    `desired_to_earth`, the controller's conversion back).  ``trajectory.sample`` is a
    function of t alone; both conversions run on rows (6, n), the same operations on each
    component as one sample at a time.  A singular desired attitude raises the error of its
    sample.
    """
    sample = trajectory.sample
    samples = [sample(k * dt) for k in range(k0, k1)]
    rows = [np.array(part).T for part in zip(*samples)]
    try:
        body = desired_to_body(*rows)
    except KinematicsError:
        for x in samples:   # raise the error of the first singular sample
            desired_to_body(*x)
        raise
    earth = desired_to_earth(rows[0], *body)
    return samples, *(np.ascontiguousarray(a.T) for a in (*body, *earth))


class SinglePlantIO:
    """
    One `auv_sim.simulator.Plant` and its sensors: its scheduled dropouts, odometry noise, IMU.

    Parameters
    ----------
    plant : Plant
    noise : SensorNoise, optional
        White noise on the measured ``[eta, nu, nu_dot]``, drawn every step.
    imu : ImuModel, optional
        The IMU, sampled every step from the true state (needed by the ``imu`` source).

    """

    zero = None

    def __init__(self, plant: Plant, noise: Optional[SensorNoise] = None,
                 imu: Optional[ImuModel] = None):
        self.plant = plant
        self.dropouts = any(e.kind == 'sensor_dropout' for e in plant.events)
        self.noise = noise if noise is not None and noise.active else None
        self.imu, self.imu_sample = imu, None

    def truth(self) -> tuple:
        """Return (eta, nu, nu_dot) now (arrays the plant replaces, never mutates)."""
        p = self.plant
        return p.x[:6], p.x[6:], p.nu_dot

    def measure(self, k: int, t: float, truth: tuple, dt: float) -> Optional[tuple]:
        """Return the measurement at t (noisy if so set), None during a sensor dropout."""
        if self.imu is not None:
            self.imu_sample = self.imu.measure(*truth, dt)
        if self.noise is not None:
            z = self.noise.sample()
            truth = (truth[0] + z[0:6], truth[1] + z[6:12], truth[2] + z[12:18])
        return None if self.dropouts and not self.plant.sensor_ok(t) else truth

    def sensed(self, source: AccelSource, t: float, meas: tuple) -> tuple:
        """Return ``meas`` with the nu_dot of the acceleration source."""
        eta, nu, nu_dot = meas
        imu = self.imu_sample or (None, None)
        return eta, nu, source.at(t, eta, nu, nu_dot, *imu)

    @staticmethod
    def desired(*parts) -> tuple:
        """Return the parts of the desired motion in the controller's layout."""
        return parts

    def step(self, k: int, tau: np.ndarray, dt: float) -> None:
        """Integrate one period under ``tau``."""
        self.plant.step(tau, dt)


class BatchPlantIO:
    """
    N vehicles on `auv_sim.batch.BatchPlant`, rows (6, N), with noisy sensors and a delay.

    The plant runs the current, the scheduled events and the wrench pulses itself, as
    `auv_sim.simulator.Plant` does for one vehicle; this adds what lives in the loop: the
    sensors' noise (`auv_sim.disturbances.SensorNoise`, one stream per run, drawn every step)
    and the control delay.

    Parameters
    ----------
    vehicles : sequence of Vehicle
    eta0, nu0 : array_like, shape (6,) or (N, 6)
    substeps : int
    current : OceanCurrent, optional
        The runs' current, batched: ``v_c`` (N, 3), one seed per run.
    effectiveness : ndarray, shape (N, 6), optional
        Actuator effectiveness per run (1 = nominal).
    events : sequence of Event
        Scheduled disturbances and faults shared by the runs (any kind).
    pulses : sequence of WrenchPulse
        Further body wrench pulses shared by the runs.
    noise : SensorNoise, optional
        Measurement noise on [eta, nu, nu_dot], one seed per run.
    delay : ndarray of int, shape (N,), optional
        Control delay in samples (the wrench of t_k acts from t_(k+d); zero before).
    imu : ImuModel, optional
        The runs' IMU (shape (N,), one seed per run), sampled every step from the truth.

    """

    def __init__(self, vehicles: Sequence, eta0, nu0, substeps: int,
                 current: Optional[OceanCurrent] = None,
                 effectiveness: Optional[np.ndarray] = None, events: Sequence[Event] = (),
                 pulses: Sequence[WrenchPulse] = (), noise: Optional[SensorNoise] = None,
                 delay: Optional[np.ndarray] = None, imu: Optional[ImuModel] = None):
        self.n = n = len(vehicles)
        self.plant = BatchPlant(VehicleBatch.from_vehicles(vehicles), eta0, nu0,
                                substeps=substeps, singular='nan', effectiveness=effectiveness,
                                current=current, pulses=pulses, events=events,
                                threads=PLANT_THREADS)
        self.zero = np.zeros((6, n))
        self.dropouts = any(e.kind == 'sensor_dropout' for e in self.plant.schedule.events)
        self.noise = noise if noise is not None and noise.active else None
        self.delay = None if delay is None or not np.any(delay) else np.asarray(delay, int)
        self.imu, self.imu_sample = imu, None
        if self.delay is not None:
            self._buf = np.zeros((int(self.delay.max()) + 1, 6, n))
            self._cols = np.arange(n)

    def truth(self) -> tuple:
        """Return copies of (eta, nu, nu_dot), rows (6, N)."""
        return tuple(r.copy() for r in self.plant.rows())

    def measure(self, k: int, t: float, truth: tuple, dt: float) -> Optional[tuple]:
        """Return the measurement (with the runs' sensor noise), None during a dropout."""
        eta, nu, nu_dot = truth
        if self.imu is not None:
            self.imu_sample = self.imu.measure(eta.T, nu.T, nu_dot.T, dt)
        if self.noise is not None:
            z = self.noise.sample().T  # every step, so that step k reads the k-th draw
            eta, nu, nu_dot = eta + z[0:6], nu + z[6:12], nu_dot + z[12:18]
        if self.dropouts and not self.plant.sensor_ok(t):
            return None
        bad = np.abs(np.cos(eta[4])) < COS_THETA_MIN
        if bad.any():
            # a run at a singular attitude fails alone (the controllers would raise)
            eta = eta.copy()
            eta[:, bad] = np.nan
        return eta, nu, nu_dot

    def sensed(self, source: AccelSource, t: float, meas: tuple) -> tuple:
        """Return ``meas`` with the nu_dot of the acceleration source (rows (6, N))."""
        eta, nu, nu_dot = meas
        imu = self.imu_sample or (None, None)
        return eta, nu, np.ascontiguousarray(source.at(t, eta.T, nu.T, nu_dot.T, *imu).T)

    @staticmethod
    def desired(*parts) -> tuple:
        """Return the parts of the desired motion as columns (6, 1), broadcast over the runs."""
        return tuple(p[:, None] for p in parts)

    def step(self, k: int, tau: np.ndarray, dt: float) -> None:
        """Delay the command and integrate one period (the plant actuates and disturbs)."""
        if self.delay is not None:
            depth = self._buf.shape[0]
            self._buf[k % depth] = tau
            tau = self._buf[(k - self.delay) % depth, :, self._cols].T
            if k < depth:
                tau[:, self.delay > k] = 0.0
        self.plant.step_rows(tau, dt)


class BatchStats:
    """
    Per-run statistics of a batched loop: RMS and peak |e|, saturation, chatter.

    Parameters
    ----------
    n : int
        Runs.
    settle : float
        Seconds ignored at the start in the RMS errors.
    true_error : bool
        Use the true error against the trajectory (Monte Carlo, noisy sensors) instead of the
        controller's ``e`` (as `auv_nn_control.sim.simulation.metrics` does).

    """

    def __init__(self, n: int, settle: float = 0.0, true_error: bool = True):
        self.settle = settle
        self.true_error = true_error
        self.sq, self.peak, self.dsq = np.zeros((6, n)), np.zeros((6, n)), np.zeros((6, n))
        self.sat = np.zeros(n)
        self.used = 0
        self.steps = 0
        self.prev = None

    def __call__(self, k, t, truth, eta_d, q_dot_d, out, tau) -> None:
        """Accumulate one step (the `closed_loop` observer)."""
        if out is None or self.true_error:
            e = truth[0] - eta_d[:, None]
            e[3:6] = (e[3:6] + np.pi) % (2.0 * np.pi) - np.pi
        else:
            e = out.e
        np.fmax(self.peak, np.where(np.isfinite(e), np.abs(e), np.inf), out=self.peak)
        if t >= self.settle:
            self.sq += e * e
            self.used += 1
        if out is not None:
            self.sat += out.saturated
        if self.prev is not None:
            self.dsq += (tau - self.prev) ** 2
        self.prev = tau
        self.steps += 1

    def result(self, plant: BatchPlantIO, e_max, W: np.ndarray) -> dict:
        """Return the arrays of `auv_nn_control.sim.montecarlo.simulate_chunk` (``rms`` ...)."""
        eta, nu, _ = plant.plant.rows()
        finite = np.all(np.isfinite(eta), axis=0) & np.all(np.isfinite(nu), axis=0)
        bounded = finite & np.all(self.peak <= np.asarray(e_max, dtype=float)[:, None], axis=0)
        return {'rms': np.sqrt(self.sq / max(self.used, 1)).T, 'max_abs': self.peak.T,
                'bounded': bounded, 'saturated': self.sat / max(self.steps, 1),
                'dtau_rms': np.sqrt(self.dsq / max(self.steps - 1, 1)).T,
                'w_norm': np.sqrt(np.einsum('nij,nij->n', W, W))}
