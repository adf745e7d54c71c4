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
The loop's interface, in one table: topics, message types, frames, QoS, telemetry layout.

Every node and tool takes its topic names and types from here (docs/design.md section 4).
Names are relative (pushed into a namespace) except ``/clock`` and ``/diagnostics``.  A
topic's ``frame`` says which frame parameter goes into ``header.frame_id`` (``'world'``:
``world_frame``, NED; ``'body'``: ``body_frame``, FRD) and ``child_frame`` the frame of the
twist or the joint name; the defaults are `WORLD_FRAME` and `BODY_FRAME`.
"""

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64MultiArray, Header
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker

__all__ = [
    'ACCEL', 'BODY', 'BODY_FRAME', 'CLOCK', 'CLOCK_QOS', 'CTRL_ERROR', 'CTRL_S', 'CTRL_TAU_CMD',
    'CTRL_U_FF', 'CTRL_U_NN', 'CTRL_U_PD', 'CTRL_WEIGHTS', 'DIAGNOSTICS', 'DIAGNOSTICS_QOS', 'IMU',
    'LOOP_QOS', 'ODOM', 'RECORDED', 'RECORDED_TOPICS', 'RECORDER_WAIT', 'RECORDER_WAIT_TOPICS',
    'REEVAL_INPUTS', 'SENSOR_DROPOUT', 'STATIC_TYPES', 'TELEMETRY', 'TELEMETRY_PATTERN',
    'TELEMETRY_TOPICS', 'TRAJECTORY', 'Topic', 'VIEWS', 'VIEWS_PATTERN', 'VIEWS_QOS',
    'VIEWS_TOPICS', 'WEIGHTS_LAYOUT', 'WORLD', 'WORLD_FRAME', 'WRENCH', 'type_name', 'type_table',
]

#: Default world frame id (NED) and body frame id (FRD): the ``world_frame`` and ``body_frame``
#: parameters of every node.
WORLD_FRAME = 'map_ned'
BODY_FRAME = 'base_link_frd'
WORLD = 'world'
BODY = 'body'

#: The loop's topics: reliable, keep-last with room for a second of the 1 kHz loop, so nothing
#: is dropped when a subscriber falls briefly behind.
LOOP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=1000, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = LOOP_QOS
#: Keep-last depth of /diagnostics and of the views' topics (for people, not the loop).
DIAGNOSTICS_QOS = 10
VIEWS_QOS = 10


def type_name(msg_type: type) -> str:
    """Return ``pkg/msg/Type`` of a message class."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


@dataclass(frozen=True)
class Topic:
    """One topic: name, message class, and which frames fill ``frame_id``/``child_frame_id``."""

    name: str
    msg_type: type
    frame: Optional[str] = None
    child_frame: Optional[str] = None

    @property
    def type_name(self) -> str:
        """``pkg/msg/Type`` of the message."""
        return type_name(self.msg_type)


ODOM = Topic('odom', Odometry, WORLD, BODY)
ACCEL = Topic('accel', AccelStamped, BODY)
IMU = Topic('imu', Imu, BODY)
TRAJECTORY = Topic('trajectory', MultiDOFJointTrajectory, WORLD, BODY)
WRENCH = Topic('wrench', WrenchStamped, BODY)
CLOCK = Topic('/clock', Clock)
#: The plant's lock-step notice that the sensors are out at a tick (the stamp only).
SENSOR_DROPOUT = Topic('sensor_dropout', Header, BODY)
DIAGNOSTICS = Topic('/diagnostics', DiagnosticArray)

#: The controller's telemetry, one message per published step (100 Hz of the stamps by
#: default, ``telemetry_rate``; every ``telemetry_decimation``-th of those): the
#: feed-forward, PD and NN terms in the world frame (eta coordinates), the commanded wrench in
#: the body frame, the tracking error e and the sliding variable s, and the weights row laid
#: out as `WEIGHTS_LAYOUT`.
CTRL_U_FF = Topic('controller/u_ff', WrenchStamped, WORLD)
CTRL_U_PD = Topic('controller/u_pd', WrenchStamped, WORLD)
CTRL_U_NN = Topic('controller/u_nn', WrenchStamped, WORLD)
CTRL_TAU_CMD = Topic('controller/tau_cmd', WrenchStamped, BODY)
CTRL_ERROR = Topic('controller/error', TwistStamped, WORLD)
CTRL_S = Topic('controller/s', TwistStamped, WORLD)
CTRL_WEIGHTS = Topic('controller/weights', Float64MultiArray)
TELEMETRY = (CTRL_U_FF, CTRL_U_PD, CTRL_U_NN, CTRL_TAU_CMD, CTRL_ERROR, CTRL_S, CTRL_WEIGHTS)
#: ``controller/weights`` data: the step time (s), ``||W_hat[:, i]||`` for each DOF i, then
#: the saturated and adapted flags (0 or 1).
WEIGHTS_LAYOUT = ('t',) + tuple(f'w_norm_{i}' for i in range(6)) + ('saturated', 'adapted')

#: The views node's topics (world frame).
VIEWS = (
    Topic('views/actual_path', Path, WORLD),
    Topic('views/desired_path', Path, WORLD),
    Topic('views/vehicle_marker', Marker, WORLD),
    Topic('views/f', WrenchStamped, WORLD),
    Topic('views/f_hat', WrenchStamped, WORLD),
)

#: What a recorder records by default (``controller/*`` also takes any other telemetry).
RECORDED = (ODOM, ACCEL, WRENCH, TRAJECTORY, CLOCK, DIAGNOSTICS) + TELEMETRY
#: What a recorder must hold before the plant's step 0 (``wait_for_recorder``).
RECORDER_WAIT = (ODOM, ACCEL, CLOCK, WRENCH, TRAJECTORY) + TELEMETRY
#: The inputs ``auv-nn reeval`` reads from a bag and the wrench it compares.
REEVAL_INPUTS = (ODOM, ACCEL, TRAJECTORY, WRENCH)


def type_table(topics: Sequence[Topic]) -> Dict[str, str]:
    """Return name -> ``pkg/msg/Type`` of ``topics``."""
    return {t.name: t.type_name for t in topics}


TELEMETRY_TOPICS: Dict[str, str] = type_table(TELEMETRY)
VIEWS_TOPICS: Dict[str, str] = type_table(VIEWS)
#: The recorder's static types, used until the graph shows a topic.
STATIC_TYPES: Dict[str, str] = type_table(RECORDED)
#: Recorder patterns: every topic under ``controller/`` (telemetry), under ``views/``.
TELEMETRY_PATTERN = 'controller/*'
VIEWS_PATTERN = 'views/*'
RECORDED_TOPICS: List[str] = [t.name for t in RECORDED] + [TELEMETRY_PATTERN]
RECORDER_WAIT_TOPICS: List[str] = [t.name for t in RECORDER_WAIT]
