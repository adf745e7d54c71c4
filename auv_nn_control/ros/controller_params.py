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

"""The controller node's parameters: the one ParamSpec table and the ControllerConfig it gives."""

import math
from typing import Any, Dict

from auv_nn_control.core.adaptation import AdaptationConfig
from auv_nn_control.core.controllers import ControllerConfig, default_w_max
from auv_nn_control.core.sensing import ACCEL_SOURCES
from auv_nn_control.core.supervisor import WATCHDOG_TIMEOUT
from auv_nn_control.ros.interfaces import BODY_FRAME, WORLD_FRAME
from auv_nn_control.ros.parameters import ParamSpec
import numpy as np

__all__ = ['CONTROLLER_PARAMS', 'config_from_params', 'params_from_config']

_D = ControllerConfig()
_A = AdaptationConfig()
_W_MAX = default_w_max(_D.tau_max, _D.actuation_mask)
CONTROLLER_PARAMS = [
    ParamSpec('controller', _D.kind, 'control law', 'string', choices=('lpnn', 'smc', 'pd')),
    ParamSpec('mass', float(_D.m_rb[0]), 'vehicle mass m of M_RB', low=0.0, low_open=True,
              high=1e6, unit='kg'),
    ParamSpec('inertia', _D.m_rb[3:].tolist(), 'I_xx, I_yy, I_zz of M_RB', 'double_array', 3,
              low=0.0, low_open=True, high=1e6, unit='kg m^2'),
    ParamSpec('lam', _D.lam.tolist(), 'Lambda, the sliding-surface slope per DOF',
              'double_array', 6, low=0.0, low_open=True, high=1e4, unit='1/s'),
    ParamSpec('k_pd', _D.k_pd.tolist(), 'K_PD per DOF', 'double_array', 6, low=0.0, high=1e7,
              unit='N s/m, N m s/rad'),
    ParamSpec('k_rb', _D.k_rb.tolist(), 'sliding-mode switching gain K_rb per DOF (smc)',
              'double_array', 6, low=0.0, high=1e7, unit='N, N m'),
    ParamSpec('boundary', _D.boundary.tolist(), 'boundary-layer thickness Phi per DOF '
              '(smc; 0 = sign)', 'double_array', 6, low=0.0, high=1e3),
    ParamSpec('actuation_mask', _D.actuation_mask.tolist(), '1 for each DOF the vehicle can '
              'push', 'double_array', 6, choices=(0.0, 1.0)),
    ParamSpec('tau_max', _D.tau_max.tolist(), 'wrench limits per DOF', 'double_array', 6,
              low=0.0, high=1e7, unit='N, N m'),
    ParamSpec('dt_max', _D.dt_max, 'steps with a longer dt skip adaptation', low=0.0,
              low_open=True, high=60.0, unit='s'),
    ParamSpec('adaptation.law', _A.law, 'sigma (paper) or e_mod', 'string',
              choices=('sigma', 'e_mod')),
    ParamSpec('adaptation.alpha', _A.alpha, 'leakage gain alpha', low=0.0, high=1e4,
              unit='1/s'),
    ParamSpec('adaptation.gamma', 1.0, 'adaptation gain: Gamma = gamma I', low=0.0, high=1e6),
    ParamSpec('adaptation.w_max', _W_MAX, 'projection bound on ||W_hat||_F; 0 = off.  Default '
              '4 ||tau_max||_2 / sqrt(6) of the default tau_max (||phi|| >= sqrt(6) in every '
              'state; see the node docs)', low=0.0, high=1e9),
    ParamSpec('adaptation.dead_zone', 0.0, 'no adaptation while ||s|| is below this',
              low=0.0, high=1e6),
    ParamSpec('adaptation.freeze_on_saturation', False, 'no adaptation while saturated',
              'bool'),
    ParamSpec('adaptation.method', _A.method, 'exact (zero-order hold) or euler', 'string',
              choices=('exact', 'euler')),
    ParamSpec('adaptation.mask_unactuated', False, 'adapt on P^T s = J B J^-1 s, only where '
              'the actuation mask B can act (design section 2.1)', 'bool'),
    ParamSpec('depth.kp', 0.0, 'depth-by-pitch outer loop: desired pitch per metre of depth '
              'error (0 with depth.kd = 0: off)', low=0.0, high=100.0, unit='rad/m'),
    ParamSpec('depth.kd', 0.0, 'depth-by-pitch: desired pitch per m/s of depth-rate error',
              low=0.0, high=100.0, unit='rad s/m'),
    ParamSpec('depth.pitch_max', _D.pitch_max, 'depth-by-pitch: limit of the desired pitch',
              low=0.0, low_open=True, high=1.5, unit='rad'),
    ParamSpec('accel_source', 'topic', 'where nu_dot comes from: topic (the accel topic), imu '
              '(sensor_msgs/Imu on imu: specific force less gravity, differentiated gyro) or '
              'estimate (odometry through the differentiator); a change resets the filter '
              '(lock-step: a change to imu only if configured with it)',
              'string', choices=ACCEL_SOURCES),
    ParamSpec('accel_filter_bandwidth', 10.0, 'natural frequency of the second-order '
              'differentiator (imu: angular part; estimate: all six); delay about '
              '2 damping / (2 pi bandwidth)', low=0.0, low_open=True, high=1e4, unit='Hz'),
    ParamSpec('accel_filter_damping', math.sqrt(0.5), 'damping ratio of the differentiator',
              low=0.1, high=10.0),
    ParamSpec('mode', 'lockstep', 'lockstep: compute once odom, accel and trajectory of one '
              'stamp are in; realtime: compute on each odom/accel pair with the latest '
              'trajectory', 'string', choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('watchdog_timeout', WATCHDOG_TIMEOUT, 'zero wrench when no odom arrives for '
              'this long (real time: wall clock; lock-step: simulated time across announced '
              'sensor dropouts, the wall clock only reports)', low=0.0, low_open=True,
              high=3600.0, unit='s'),
    ParamSpec('wait_for_subscribers', 0, 'lock-step: hold the first wrench until wrench has '
              'this many matched subscriptions (the plant and a recorder: 2), so every '
              'subscriber gets step 0', 'int', low=0, high=100, read_only=True),
    ParamSpec('wait_for_telemetry_subscribers', 0, 'lock-step: with the first wrench, also wait '
              'until each telemetry topic has this many matched subscriptions (a recorder: 1)',
              'int', low=0, high=100, read_only=True),
    ParamSpec('dropout_grace', 0.02, 'lock-step: a tick (the newest stamp of an input) whose '
              'inputs have not all come after this wall time is reported (WARN on '
              '/diagnostics); the controller still waits for them, and answers a dropout only '
              'when the plant announces it on sensor_dropout', low=0.0, low_open=True,
              high=1.0, read_only=True, unit='s'),
    ParamSpec('input_limit', 1e5, 'inputs with any |value| above this are rejected as '
              'implausible (m, rad, m/s, rad/s, m/s^2)', low=0.0, low_open=True, high=1e12),
    ParamSpec('envelope.speed_max', 20.0, 'vehicle envelope: odom or trajectory with a body '
              'velocity component above this is rejected as implausible (shipped scenarios '
              'reach 3.7)', low=0.0, low_open=True, high=1e6, unit='m/s'),
    ParamSpec('envelope.rate_max', 10.0, 'vehicle envelope: body rates above this are '
              'implausible (shipped scenarios reach 1.4)', low=0.0, low_open=True, high=1e6,
              unit='rad/s'),
    ParamSpec('envelope.accel_max', 100.0, 'vehicle envelope: linear accelerations (measured '
              'or desired) above this are implausible (about 3 tau_max[X] / m; shipped '
              'scenarios reach 2.1)', low=0.0, low_open=True, high=1e6, unit='m/s^2'),
    ParamSpec('envelope.angular_accel_max', 1000.0, 'vehicle envelope: angular accelerations '
              'above this are implausible (shipped scenarios reach 11)', low=0.0,
              low_open=True, high=1e7, unit='rad/s^2'),
    ParamSpec('envelope.pitch_max', 1.4, 'vehicle envelope: |pitch| of odom or trajectory above '
              'this is implausible (the Euler kinematics are singular at pi/2)', low=0.0,
              low_open=True, high=1.5, unit='rad'),
    ParamSpec('time_jump_max', 10.0, 'a stamp this far ahead of the last step, or behind it, '
              'leaves the time base: rejected, and 3 consistent ones in a row are a time-base '
              'reset', low=0.0, low_open=True, high=1e6, unit='s'),
    ParamSpec('telemetry', True, 'publish telemetry under controller/', 'bool'),
    ParamSpec('telemetry_rate', 100.0, 'publish telemetry at most at this rate of the stamp '
              'time (simulated time in lock-step): the first step of each 1/rate period from '
              't = 0; 0 = every step', low=0.0, high=1e6, unit='Hz'),
    ParamSpec('telemetry_decimation', 1, 'publish telemetry every n-th step (and at most at '
              'telemetry_rate)', 'int', low=1, high=100000),
    ParamSpec('vehicle_name', 'remus100_prestero', 'vehicle the weights belong to (weight '
              'files are refused for another)', 'string'),
    ParamSpec('weights_file', '', 'file for the save/load services (.npz)', 'string'),
    ParamSpec('load_weights_on_start', False, 'warm start from weights_file', 'bool',
              read_only=True),
    ParamSpec('world_frame', WORLD_FRAME, 'world frame id (NED)', 'string', read_only=True),
    ParamSpec('body_frame', BODY_FRAME, 'body frame id (FRD)', 'string', read_only=True),
    ParamSpec('autostart', True, 'lifecycle: configure and activate at start (false: start '
              'unconfigured and wait for a lifecycle manager or ros2 lifecycle set)', 'bool',
              read_only=True),
]


def config_from_params(v: Dict[str, Any]) -> ControllerConfig:
    """Build the core ControllerConfig from parameter values (raises ValueError if invalid)."""
    w_max = v['adaptation.w_max']
    adaptation = AdaptationConfig(
        law=v['adaptation.law'], alpha=v['adaptation.alpha'], gamma=v['adaptation.gamma'],
        w_max=w_max if w_max > 0.0 else math.inf, dead_zone=v['adaptation.dead_zone'],
        freeze_on_saturation=v['adaptation.freeze_on_saturation'],
        method=v['adaptation.method'], mask_unactuated=v['adaptation.mask_unactuated'])
    m = v['mass']
    return ControllerConfig(
        kind=v['controller'], m_rb=np.array([m, m, m] + list(v['inertia'])),
        lam=np.array(v['lam']), k_pd=np.array(v['k_pd']), k_rb=np.array(v['k_rb']),
        boundary=np.array(v['boundary']), actuation_mask=np.array(v['actuation_mask']),
        tau_max=np.array(v['tau_max']), adaptation=adaptation, dt_max=v['dt_max'],
        depth_kp=v['depth.kp'], depth_kd=v['depth.kd'], pitch_max=v['depth.pitch_max'])


def params_from_config(c: ControllerConfig) -> Dict[str, Any]:
    """Return the parameter values that reproduce a ControllerConfig."""
    a = c.adaptation
    gamma = np.asarray(a.gamma, dtype=float)
    if gamma.ndim:
        raise ValueError('adaptation.gamma: the node takes a scalar gain (Gamma = gamma I)')
    return {
        'controller': c.kind, 'mass': float(c.m_rb[0]), 'inertia': c.m_rb[3:].tolist(),
        'lam': c.lam.tolist(), 'k_pd': c.k_pd.tolist(), 'k_rb': c.k_rb.tolist(),
        'boundary': c.boundary.tolist(), 'actuation_mask': c.actuation_mask.tolist(),
        'tau_max': c.tau_max.tolist(), 'dt_max': float(c.dt_max),
        'adaptation.law': a.law, 'adaptation.alpha': float(a.alpha),
        'adaptation.gamma': float(gamma),
        'adaptation.w_max': 0.0 if math.isinf(a.w_max) else float(a.w_max),
        'adaptation.dead_zone': float(a.dead_zone),
        'adaptation.freeze_on_saturation': bool(a.freeze_on_saturation),
        'adaptation.method': a.method,
        'adaptation.mask_unactuated': bool(a.mask_unactuated),
        'depth.kp': float(c.depth_kp), 'depth.kd': float(c.depth_kd),
        'depth.pitch_max': float(c.pitch_max),
    }
