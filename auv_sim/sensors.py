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
Sensors of the plant: a strapdown IMU at the body origin, as a real one measures.

The accelerometer measures the specific force (`auv_sim.kinematics.specific_force`: the body
acceleration minus gravity, so a vehicle at rest and level reads ``[0, 0, -g]``), the gyroscope
the body rate ``[p, q, r]``. Each channel adds white noise of the datasheet's noise density and
a bias that drifts as a first-order Gauss-Markov process whose steady-state standard deviation
is the datasheet's bias instability. One model serves one vehicle (rows of shape ``(6,)``) and
a batch (``(N, 6)``) alike.

The named default `XSENS_MTI_1` takes the Xsens MTi-1 series datasheet figures, as tabulated in
"Characteristics of IMU Xsens MTi-1 sensors", Transport/Aviation research, 2023,
doi:10.2478/tar-2023-0022: accelerometer noise density 120 ug/sqrt(Hz) and zero-offset
instability 0.03 mg; gyroscope noise density 0.007 deg/s/sqrt(Hz) and bias instability 10 deg/h.
The bias correlation time (300 s) is a modelling choice, not a datasheet figure.

The odometry of a navigation solution (`NavModel`: an inertial navigation system aided by a
Doppler velocity log, DVL) is the truth plus the errors such a solution has: DVL velocity
white noise proportional to the speed plus an offset, a horizontal position error that grows
with the distance travelled, a constant gyro bias on the body rates and a constant roll and
pitch error. The named default `INS_DVL_TANG_2013` takes the hardware figures of Tang, Wang, Li
and Wu, "A Novel INS and Doppler Sensors Calibration Method for Long Range Underwater Vehicle
Navigation", Sensors, 28 October 2013: DVL accuracy 0.5 % V +- 0.5 cm/s, ring-laser gyros of
0.03 deg/h (1 sigma), quartz accelerometers of 5e-5 g (1 sigma), and INS/DVL navigation to about
1 per mille of the distance travelled (CEP, river trial). The roll and pitch error is the level
error an accelerometer bias b gives, b / g = 5e-5 rad; heading and depth errors are not given
there and are not modelled (depth comes from a pressure sensor).
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

from auv_sim.disturbances import NormalStream
from auv_sim.kinematics import specific_force
import numpy as np

__all__ = ['ImuSpec', 'ImuModel', 'XSENS_MTI_1', 'IMU_SPECS', 'NavSpec', 'NavModel',
           'INS_DVL_TANG_2013', 'NAV_SPECS', 'SensorError']

_G0 = 9.80665  # standard gravity, for datasheet figures given in g


class SensorError(ValueError):
    """A sensor specification is out of range."""


def _check_figures(spec, prefix: str, high: float, *names: str) -> None:
    """Raise `SensorError` unless each named field of ``spec`` is a finite number in [0, high)."""
    for name in names:
        v = getattr(spec, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v < high):
            raise SensorError(f'{prefix}.{name}: must be a finite number in [0, {high:g}), '
                              f'got {v!r}')


@dataclass(frozen=True)
class ImuSpec:
    """
    Noise figures of an IMU, in SI units.

    Attributes
    ----------
    accel_noise_density : float
        Accelerometer white-noise density, m/s^2/sqrt(Hz).
    gyro_noise_density : float
        Gyroscope white-noise density, rad/s/sqrt(Hz).
    accel_bias_instability : float
        Steady-state standard deviation of the accelerometer bias, m/s^2.
    gyro_bias_instability : float
        Steady-state standard deviation of the gyroscope bias, rad/s.
    bias_time_constant : float
        Correlation time of both biases, s.
    source : str
        Where the figures come from.

    """

    accel_noise_density: float = 0.0
    gyro_noise_density: float = 0.0
    accel_bias_instability: float = 0.0
    gyro_bias_instability: float = 0.0
    bias_time_constant: float = 300.0
    source: str = 'noise-free'

    def __post_init__(self):
        _check_figures(self, 'imu', 1e3, 'accel_noise_density', 'gyro_noise_density',
                       'accel_bias_instability', 'gyro_bias_instability')
        tc = self.bias_time_constant
        if not (isinstance(tc, (int, float)) and math.isfinite(tc) and tc > 0.0):
            raise SensorError(f'imu.bias_time_constant: must be a finite number > 0, got {tc!r}')


XSENS_MTI_1 = ImuSpec(
    accel_noise_density=120e-6 * _G0,
    gyro_noise_density=math.radians(0.007),
    accel_bias_instability=0.03e-3 * _G0,
    gyro_bias_instability=math.radians(10.0) / 3600.0,
    bias_time_constant=300.0,
    source='Xsens MTi-1 datasheet figures (doi:10.2478/tar-2023-0022)',
)

#: Named IMU specifications a scenario or the plant node may ask for.
IMU_SPECS = {'none': ImuSpec(), 'xsens_mti_1': XSENS_MTI_1}


class ImuModel:
    """
    A strapdown IMU at the body origin, noise and bias included.

    Parameters
    ----------
    spec : ImuSpec
        Noise figures; `ImuSpec()` is a perfect IMU.
    g : float
        Gravitational acceleration of the plant, m/s^2.
    shape : tuple
        Leading (batch) shape: ``()`` for one vehicle, ``(N,)`` for a batch.
    seed : int or sequence of N ints
        Seed of the noise generator; the same seed gives the same measurements.  N seeds
        give a batch of N (``shape`` is then ``(N,)``) with one generator per vehicle
        (`auv_sim.disturbances.NormalStream`): vehicle i measures what
        ``ImuModel(spec, g, seed=seed[i])`` measures.

    """

    def __init__(self, spec: ImuSpec = ImuSpec(), g: float = 9.81, shape: Tuple = (),
                 seed=0):
        self.spec = spec
        self.g = float(g)
        self.per_run = np.ndim(seed) > 0
        self.seed = [int(x) for x in seed] if self.per_run else int(seed)
        self.shape = (len(self.seed),) if self.per_run else tuple(shape)
        self.noisy = any((spec.accel_noise_density, spec.gyro_noise_density,
                          spec.accel_bias_instability, spec.gyro_bias_instability))
        self.reset()

    def _draw(self) -> np.ndarray:
        """Return the next 12 standard normals per vehicle, shape ``shape + (12,)``."""
        if self.per_run:
            return self._rng.draw()
        return self._rng.standard_normal(self.shape + (12,))

    def reset(self) -> None:
        """Restart the noise generator and draw the biases from their steady state."""
        self._rng = (NormalStream(12, self.seed) if self.per_run
                     else np.random.default_rng(self.seed))
        s = self.spec
        z = self._draw()
        self.accel_bias = s.accel_bias_instability * z[..., 0:3]
        self.gyro_bias = s.gyro_bias_instability * z[..., 3:6]

    def _advance_bias(self, bias: np.ndarray, sigma: float, dt: float,
                      z: np.ndarray) -> np.ndarray:
        """Exact discrete step of a first-order Gauss-Markov bias of steady-state std sigma."""
        if sigma == 0.0:
            return bias
        a = math.exp(-dt / self.spec.bias_time_constant)
        return a * bias + sigma * math.sqrt(1.0 - a * a) * z

    def measure(self, eta: np.ndarray, nu: np.ndarray, nu_dot: np.ndarray,
                dt: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return one IMU sample for the true state.

        Parameters
        ----------
        eta, nu, nu_dot : ndarray, shape (..., 6)
            True pose, body velocity and body acceleration.
        dt : float, optional
            Sample period, s; needed (and > 0) when the spec has noise.

        Returns
        -------
        f : ndarray, shape (..., 3)
            Measured specific force in the body frame, m/s^2.
        omega : ndarray, shape (..., 3)
            Measured body rate, rad/s.

        """
        f = specific_force(eta, nu, nu_dot, self.g)
        omega = np.array(np.asarray(nu)[..., 3:], dtype=float)
        if not self.noisy:
            return f, omega
        if dt is None or not dt > 0.0:
            raise SensorError(f'ImuModel.measure: dt must be > 0 for a noisy IMU, got {dt!r}')
        s = self.spec
        z = self._draw()
        self.accel_bias = self._advance_bias(self.accel_bias, s.accel_bias_instability, dt,
                                             z[..., 0:3])
        self.gyro_bias = self._advance_bias(self.gyro_bias, s.gyro_bias_instability, dt,
                                            z[..., 3:6])
        # A white-noise density N gives a per-sample standard deviation N sqrt(1 / dt).
        root = math.sqrt(1.0 / dt)
        f = f + self.accel_bias + s.accel_noise_density * root * z[..., 6:9]
        omega = omega + self.gyro_bias + s.gyro_noise_density * root * z[..., 9:12]
        return f, omega


#: The circular error probable of a 2-D normal error of standard deviation sigma per axis is
#: ``sqrt(2 ln 2) sigma``.
_CEP_PER_SIGMA = math.sqrt(2.0 * math.log(2.0))


@dataclass(frozen=True)
class NavSpec:
    """
    Error figures of a navigation solution (INS aided by a DVL), in SI units.

    Attributes
    ----------
    velocity_scale : float
        DVL velocity error proportional to the speed of each axis (fraction, 1 sigma).
    velocity_offset : float
        DVL velocity error offset, m/s (1 sigma).
    position_drift : float
        Horizontal position error (CEP) per distance travelled (fraction).
    rate_bias : float
        Gyro bias on the body rates, rad/s (1 sigma).
    tilt_bias : float
        Roll and pitch error, rad (1 sigma).
    source : str
        Where the figures come from.

    """

    velocity_scale: float = 0.0
    velocity_offset: float = 0.0
    position_drift: float = 0.0
    rate_bias: float = 0.0
    tilt_bias: float = 0.0
    source: str = 'noise-free'

    def __post_init__(self):
        _check_figures(self, 'odom', 1.0, 'velocity_scale', 'velocity_offset', 'position_drift',
                       'rate_bias', 'tilt_bias')


INS_DVL_TANG_2013 = NavSpec(
    velocity_scale=0.005,
    velocity_offset=0.005,
    position_drift=1e-3,
    rate_bias=math.radians(0.03) / 3600.0,
    tilt_bias=5e-5,
    source='INS/DVL figures of Tang, Wang, Li and Wu, Sensors 2013 (0.5 % V +- 0.5 cm/s, '
           '0.03 deg/h, 5e-5 g, 1 per mille of distance CEP)',
)

#: Named navigation-solution specifications the plant node may ask for (``odom_noise``).
NAV_SPECS = {'none': NavSpec(), 'ins_dvl_tang_2013': INS_DVL_TANG_2013}


class NavModel:
    """
    The odometry a DVL-aided INS reports of the true state, errors included.

    The constant errors (direction of the position drift, gyro bias, roll and pitch error) are
    drawn once from their standard deviations; the velocity noise is white. One model serves
    one vehicle (rows of shape ``(6,)``) and a batch (``(N, 6)``) alike.

    Parameters
    ----------
    spec : NavSpec
        Error figures; `NavSpec()` gives the truth.
    shape : tuple
        Leading (batch) shape.
    seed : int
        Seed of the noise generator (a stream apart from an `ImuModel` of the same seed).

    """

    def __init__(self, spec: NavSpec = NavSpec(), shape: Tuple = (), seed: int = 0):
        self.spec = spec
        self.shape = tuple(shape)
        self.seed = int(seed)
        self.noisy = any((spec.velocity_scale, spec.velocity_offset, spec.position_drift,
                          spec.rate_bias, spec.tilt_bias))
        self.reset()

    def reset(self) -> None:
        """Restart the noise generator, the distance travelled and the constant errors."""
        self._rng = np.random.default_rng([self.seed, 1])
        s, n = self.spec, self.shape
        self.distance = np.zeros(n)
        self.drift = s.position_drift / _CEP_PER_SIGMA * self._rng.standard_normal(n + (2,))
        self.rate_bias = s.rate_bias * self._rng.standard_normal(n + (3,))
        self.tilt = s.tilt_bias * self._rng.standard_normal(n + (2,))

    def measure(self, eta: np.ndarray, nu: np.ndarray,
                dt: float) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the reported pose and body velocity of the true ones after a step of ``dt`` s.

        The distance travelled grows by the true speed times ``dt`` before the sample.
        """
        eta = np.array(eta, dtype=float)
        nu = np.array(nu, dtype=float)
        if not self.noisy:
            return eta, nu
        s = self.spec
        self.distance = self.distance + np.linalg.norm(nu[..., :3], axis=-1) * float(dt)
        eta[..., :2] += self.distance[..., None] * self.drift
        eta[..., 3:5] += self.tilt
        sigma = s.velocity_scale * np.abs(nu[..., :3]) + s.velocity_offset
        nu[..., :3] += sigma * self._rng.standard_normal(sigma.shape)
        nu[..., 3:] += self.rate_bias
        return eta, nu
