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


"""The parameter tables of the plant and recorder nodes, and the recorder's default topics."""

from typing import Dict, List

from auv_nn_control.ros.interfaces import (
    BODY_FRAME, RECORDED_TOPICS, RECORDER_WAIT_TOPICS, STATIC_TYPES, WORLD_FRAME)
from auv_nn_control.ros.parameters import ParamSpec
from auv_sim.sensors import IMU_SPECS, NAV_SPECS

__all__ = ['PLANT_PARAMS', 'RECORDER_TOPICS', 'RECORDER_PARAMS', 'DEFAULT_TYPES',
           'DEFAULT_TOPICS', 'STAMP_SOURCES']

#: The loop topics a recorder must hold before step 0 (``wait_for_recorder``): the plant's,
#: the controller's wrench and telemetry, and the desired trajectory.
RECORDER_TOPICS = list(RECORDER_WAIT_TOPICS)


PLANT_PARAMS = [
    ParamSpec('vehicle', 'remus100_prestero', 'vehicle file: a shipped name or a path',
              'string', read_only=True),
    ParamSpec('eta0', [0.0] * 6, 'initial pose [x y z phi theta psi]', 'double_array', 6,
              read_only=True, unit='m, rad'),
    ParamSpec('nu0', [0.0] * 6, 'initial body velocity [u v w p q r]', 'double_array', 6,
              read_only=True, unit='m/s, rad/s'),
    ParamSpec('rate', 1000.0, 'integration and publish rate', low=0.0, low_open=True,
              high=100000.0, read_only=True, unit='Hz'),
    ParamSpec('substeps', 1, 'RK4 sub-steps per step', 'int', low=1, high=1000),
    ParamSpec('compiled', False, 'run the model compiled by numba (the same source, results '
              "equal to the bit; a faster step for numba's import and memory in the process); "
              'auv-nn demo sets it', 'bool', read_only=True),
    ParamSpec('mode', 'lockstep', 'lockstep (simulated time) or realtime (wall-clock timer)',
              'string', choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('publish_clock', True, 'publish /clock with the simulated time', 'bool',
              read_only=True),
    ParamSpec('duration', 0.0, 'stop after this simulated time (log, last /diagnostics '
              'status, exit 0); 0 runs until shut down', low=0.0, read_only=True, unit='s'),
    ParamSpec('lockstep_timeout', 1.0, 'lock-step: a step whose wrench takes longer than this '
              'wall time is a WARN (log and /diagnostics); the plant keeps waiting', low=0.0,
              low_open=True, high=3600.0, unit='s'),
    ParamSpec('lockstep_give_up', 0.0, 'lock-step: give up after this wall time without the '
              'wrench of a step and exit with status 1; 0 waits for ever', low=0.0,
              high=86400.0, unit='s'),
    ParamSpec('wait_for_subscribers', 1, 'lock-step start: wait until odom has this many '
              'matched subscriptions (and accel at least one, if this is > 0)', 'int', low=0,
              high=100, read_only=True),
    ParamSpec('wait_for_clock_subscribers', 0, 'lock-step start: wait until /clock has this '
              'many matched subscriptions (the trajectory node is one)', 'int', low=0,
              high=100, read_only=True),
    ParamSpec('wait_for_wrench_subscribers', 1, 'lock-step start: wait until the graph shows '
              'this many wrench subscriptions (the plant is one, a recorder another)', 'int',
              low=0, high=100, read_only=True),
    ParamSpec('wait_for_controller', False, 'lock-step start: also wait for a node that '
              'subscribes odom and accel and publishes wrench (seen in the graph)', 'bool',
              read_only=True),
    ParamSpec('wait_for_trajectory', False, 'lock-step start: also wait for a node that '
              'subscribes /clock and publishes trajectory (seen in the graph)', 'bool',
              read_only=True),
    ParamSpec('wait_for_recorder', False, 'lock-step start: also wait for a node that '
              'subscribes every topic of recorder_topics (seen in the graph), so the bag holds '
              'step 0', 'bool', read_only=True),
    ParamSpec('recorder_topics', list(RECORDER_TOPICS), 'topics the recorder must hold '
              'before step 0 (wait_for_recorder)', 'string_array', read_only=True),
    ParamSpec('wait_timeout', 10.0, 'lock-step start: WARN (log and /diagnostics) naming what '
              'is missing after this wall time; the plant keeps waiting', low=0.0,
              low_open=True, high=3600.0, read_only=True, unit='s'),
    ParamSpec('start_delay', 0.0, 'lock-step start: extra wall time after the peers are seen, '
              'for the other processes to match each other', low=0.0, high=60.0,
              read_only=True, unit='s'),
    ParamSpec('diagnostics_window', 10.0, 'a WARN or ERROR on /diagnostics reports what '
              'happened within this recent wall time (rejected wrenches, slow lock-step '
              'steps, falling behind real time)', low=0.0, low_open=True, high=3600.0,
              unit='s'),
    ParamSpec('current', [0.0, 0.0, 0.0], 'constant ocean current in NED', 'double_array', 3,
              low=-10.0, high=10.0, read_only=True, unit='m/s'),
    ParamSpec('current_sigma', 0.0, 'Gauss-Markov current standard deviation per axis',
              low=0.0, high=10.0, read_only=True, unit='m/s'),
    ParamSpec('current_time_constant', 30.0, 'Gauss-Markov correlation time', low=0.0,
              low_open=True, read_only=True, unit='s'),
    ParamSpec('current_seed', 0, 'seed of the current process', 'int', low=0, high=2**31 - 1,
              read_only=True),
    ParamSpec('disturbances', '', 'file with a "disturbances:" list of scheduled faults (a '
              'scenario name or path); empty for none', 'string', read_only=True),
    ParamSpec('noise_std', [0.0] * 4, 'sensor noise std: position, attitude, body velocity '
              '(linear and angular), body acceleration', 'double_array', 4, low=0.0,
              high=100.0, read_only=True, unit='m, rad, m/s | rad/s, m/s^2 | rad/s^2'),
    ParamSpec('noise_seed', 0, 'seed of the sensor noise', 'int', low=0, high=2**31 - 1,
              read_only=True),
    ParamSpec('imu_noise', 'none', 'IMU noise of the imu topic: none, or xsens_mti_1 (Xsens '
              'MTi-1 datasheet: white noise and Gauss-Markov bias), seeded by noise_seed',
              'string', choices=tuple(IMU_SPECS), read_only=True),
    ParamSpec('odom_noise', 'none', 'navigation-solution errors of odom: none, or '
              'ins_dvl_tang_2013 (DVL-aided INS figures of Tang et al., Sensors 2013: DVL '
              'velocity noise, drift with the distance travelled, gyro bias, roll and pitch '
              'error), seeded by noise_seed', 'string', choices=tuple(NAV_SPECS),
              read_only=True),
    ParamSpec('wait_for_imu_subscribers', 0, 'lock-step start: wait until imu has this many '
              'matched subscriptions (1 for a controller with accel_source imu)', 'int', low=0,
              high=100, read_only=True),
    ParamSpec('world_frame', WORLD_FRAME, 'world frame id (NED)', 'string', read_only=True),
    ParamSpec('body_frame', BODY_FRAME, 'body frame id (FRD)', 'string', read_only=True),
]

#: Static types of the loop's topics (docs/design.md section 4), keyed by the name as written in
#: ``topics``; the fallback when the graph does not show a topic yet.
DEFAULT_TYPES: Dict[str, str] = dict(STATIC_TYPES)

#: Topics recorded when the ``topics`` parameter is not given: ``controller/*`` records anything
#: else that appears under the controller.
DEFAULT_TOPICS: List[str] = list(RECORDED_TOPICS)

STAMP_SOURCES = ('receipt', 'header')

RECORDER_PARAMS = [
    ParamSpec('bag_path', '', 'bag directory to create; rosbag2_<date>-<time> in the working '
              'directory if empty', 'string', read_only=True),
    ParamSpec('overwrite', False, 'replace an existing bag_path if it is a bag this package '
              'wrote (metadata.yaml and .mcap files only); anything else is refused', 'bool',
              read_only=True),
    ParamSpec('topics', list(DEFAULT_TOPICS), 'topics to record; "ns/*" records every topic '
              'under ns', 'string_array', read_only=True),
    ParamSpec('topic_types', [], 'static types "topic=pkg/msg/Type", used until the graph '
              'shows the topic (fallback after these: DEFAULT_TYPES)', 'string_array',
              read_only=True),
    ParamSpec('stamp_source', 'receipt', 'bag clock: "receipt" (node clock at receipt, follows '
              '/clock with use_sim_time) or "header" (header stamps; unstamped messages and '
              '/diagnostics at the latest stamp seen)', 'string', choices=STAMP_SOURCES,
              read_only=True),
    ParamSpec('qos_depth', 1000, 'history depth of the reliable KEEP_LAST subscriptions', 'int',
              low=1, high=100000, read_only=True),
    ParamSpec('discovery_period', 0.2, 'period of the graph polling for topic types (steady '
              'clock)', low=0.01, high=10.0, read_only=True, unit='s'),
    ParamSpec('chunk_size', 256 * 1024, 'close the pending MCAP chunk at this size', 'int',
              low=1024, high=64 * 2**20, read_only=True, unit='B'),
    ParamSpec('max_chunk_age', 0.5, 'close the pending MCAP chunk at this age (wall clock)',
              low=0.01, high=60.0, read_only=True, unit='s'),
    ParamSpec('warn_window', 10.0, '/diagnostics warns while messages went missing in the last '
              'warn_window seconds', low=0.1, high=3600.0, read_only=True, unit='s'),
    ParamSpec('drain_timeout', 2.0, 'at shutdown, write what was received but not yet taken for '
              'at most this long (ends earlier once nothing comes for 0.3 s)', low=0.0,
              high=60.0, read_only=True, unit='s'),
]
