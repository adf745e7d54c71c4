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
Integration tests of the recorder node, embedded and as a process stopped by a signal.

In the style of rclpy's own tests: a fresh Context per test, nodes and executor bound to it,
spinning until a condition or a deadline, teardown executor -> nodes -> context. Bags are read
back with rosbags (``read_bag``) and with ``mcap_ros2``.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from auv_nn_control.recording import bag_topics, read_bag
from auv_nn_control.ros.recorder_node import RecorderError, RecorderNode
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from mcap_ros2.reader import read_ros2_messages
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
import yaml

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 101))

N = 500
ROOT = Path(__file__).resolve().parents[2]
EXECUTORS = {'events': EventsExecutor, 'single': SingleThreadedExecutor}
PUB_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


class Harness:
    """An executor, the nodes on it and their teardown in the right order."""

    def __init__(self, ctx, executor_cls):
        self.ctx = ctx
        self.executor = executor_cls(context=ctx)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, condition, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return condition()

    def close(self):
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture(params=sorted(EXECUTORS))
def harness(request, context):
    h = Harness(context, EXECUTORS[request.param])
    yield h
    h.close()


def recorder(h: Harness, bag: Path, topics, **params) -> RecorderNode:
    overrides = [Parameter('bag_path', value=str(bag)), Parameter('topics', value=topics)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return h.add(RecorderNode(context=h.ctx, parameter_overrides=overrides))


def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def odom(k: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(10**9 + k * 10**6)
    msg.header.frame_id = 'map_ned'
    msg.child_frame_id = 'base_link_frd'
    msg.pose.pose.position.x = float(k)
    msg.twist.twist.angular.z = -0.5 * k
    return msg


def wrench(k: int) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = stamp(10**9 + k * 10**6)
    msg.wrench.force.x = 2.0 * k
    msg.wrench.torque.z = 1.0
    return msg


def publish_all(h: Harness, pubs, make, n: int = N) -> None:
    """Publish n messages per publisher, spinning now and then so nothing queues up."""
    for k in range(n):
        for pub, fn in zip(pubs, make):
            pub.publish(fn(k))
        if k % 50 == 49:
            h.executor.spin_once(timeout_sec=0.0)


def check_bag(bag: Path, n: int = N) -> None:
    """Assert the bag holds n Odometry and n WrenchStamped with the published values."""
    data = read_bag(bag, topics=['/odom', '/wrench'])
    assert len(data['/odom']) == n and len(data['/wrench']) == n
    assert [m.pose.pose.position.x for _, m in data['/odom']] == [float(k) for k in range(n)]
    assert [m.wrench.force.x for _, m in data['/wrench']] == [2.0 * k for k in range(n)]
    assert data['/odom'][7][1].header.stamp.nanosec == 7 * 10**6
    assert data['/odom'][7][1].child_frame_id == 'base_link_frd'
    mcap_file = next(bag.glob('*.mcap'))
    odoms = list(read_ros2_messages(str(mcap_file), topics=['/odom']))
    wrenches = list(read_ros2_messages(str(mcap_file), topics=['/wrench']))
    assert len(odoms) == n and len(wrenches) == n
    assert [m.ros_msg.pose.pose.position.x for m in odoms] == [float(k) for k in range(n)]
    assert [m.ros_msg.twist.twist.angular.z for m in odoms] == [-0.5 * k for k in range(n)]
    assert [m.ros_msg.wrench.torque.z for m in wrenches] == [1.0] * n
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts['/odom'] == n and counts['/wrench'] == n


# ------------------------------------------------------------------------------------------
# Embedded
# ------------------------------------------------------------------------------------------

def test_records_odom_and_wrench(harness, tmp_path):
    bag = tmp_path / 'bag'
    rec = recorder(harness, bag, ['odom', 'wrench'])
    assert rec.subscribed() == {'/odom': 'nav_msgs/msg/Odometry',
                                '/wrench': 'geometry_msgs/msg/WrenchStamped'}
    test_node = harness.add(rclpy.create_node('source', context=harness.ctx))
    pubs = [test_node.create_publisher(Odometry, 'odom', PUB_QOS),
            test_node.create_publisher(WrenchStamped, 'wrench', PUB_QOS)]
    assert harness.spin_until(lambda: all(p.get_subscription_count() for p in pubs))
    publish_all(harness, pubs, [odom, wrench])
    assert harness.spin_until(lambda: rec.message_count == 2 * N), rec.counts
    assert rec.counts == {'/odom': N, '/wrench': N}
    rec.close_bag()
    rec.close_bag()  # idempotent
    check_bag(bag)


def test_header_stamps_sim_time_diagnostics_and_graph_types(harness, tmp_path):
    bag = tmp_path / 'bag'
    rec = recorder(harness, bag, ['odom', '/clock', 'extra/*', '/diagnostics'],
                   stamp_source='header', use_sim_time=True)
    src = harness.add(rclpy.create_node('source', context=harness.ctx))
    pub_odom = src.create_publisher(Odometry, 'odom', PUB_QOS)
    pub_clock = src.create_publisher(Clock, '/clock', PUB_QOS)
    pub_extra = src.create_publisher(Float64MultiArray, 'extra/e', PUB_QOS)
    diagnostics = []
    src.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    # extra/e is not in DEFAULT_TYPES: the recorder learns its type from the graph.
    assert harness.spin_until(lambda: '/extra/e' in rec.subscribed())
    assert rec.subscribed()['/extra/e'] == 'std_msgs/msg/Float64MultiArray'
    pubs = [pub_odom, pub_clock, pub_extra]
    assert harness.spin_until(lambda: all(p.get_subscription_count() for p in pubs))
    pub_clock.publish(Clock(clock=stamp(5 * 10**9)))
    assert harness.spin_until(lambda: rec.get_clock().now().nanoseconds == 5 * 10**9)
    for k in range(20):
        pub_odom.publish(odom(k))
        pub_extra.publish(Float64MultiArray(data=[float(k)]))
    assert harness.spin_until(lambda: rec.counts.get('/extra/e') == 20
                              and rec.counts['/odom'] == 20)

    def reported():
        for d in diagnostics:
            for s in d.status:
                values = {v.key: v.value for v in s.values}
                if (s.name == 'recorder: recorder' and values.get('count /odom') == '20'
                        and values.get('count /extra/e') == '20'
                        and int(values['messages_written']) >= 41):
                    return True
        return False

    assert harness.spin_until(reported, timeout=5.0)
    assert harness.spin_until(lambda: rec.counts.get('/diagnostics', 0) >= 1)
    rec.close_bag()
    data = read_bag(bag)
    # header stamps for Odometry and Clock, receipt (sim) time for the header-less type
    assert [t for t, _ in data['/odom']] == [10**9 + k * 10**6 for k in range(20)]
    assert [t for t, _ in data['/clock']] == [5 * 10**9]
    assert [t for t, _ in data['/extra/e']] == [5 * 10**9] * 20
    assert [m.data[0] for _, m in data['/extra/e']] == [float(k) for k in range(20)]
    assert data['/diagnostics'], 'the recorder records its own health'


def test_bad_parameters_are_refused(context, tmp_path):
    cases = [
        ({'stamp_source': 'wall'}, 'stamp_source'),
        ({'topic_types': ['odom:nav_msgs/msg/Odometry']}, 'topic_types'),
        ({'topic_types': ['odom=Odometry']}, 'topic_types'),
        ({'topics': ['bad name']}, 'topics'),
    ]
    for params, name in cases:
        overrides = [Parameter('bag_path', value=str(tmp_path / 'b')),
                     *[Parameter(k, value=v) for k, v in params.items()]]
        with pytest.raises(RecorderError, match=f'parameter {name}'):
            RecorderNode(context=context, parameter_overrides=overrides)
    (tmp_path / 'exists').mkdir()
    with pytest.raises(RecorderError, match='bag_path: .*exists already'):
        RecorderNode(context=context,
                     parameter_overrides=[Parameter('bag_path', value=str(tmp_path / 'exists'))])


# ------------------------------------------------------------------------------------------
# As a process
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_process_closes_bag_on_signal(context, tmp_path, ros_env, sig):
    bag = tmp_path / 'bag'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'auv_nn_control.ros.recorder_node', '--ros-args',
         '-p', f'bag_path:={bag}', '-p', 'topics:=[odom,wrench]'],
        env=ros_env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    h = Harness(context, EventsExecutor)
    try:
        src = h.add(rclpy.create_node('source', context=context))
        pubs = [src.create_publisher(Odometry, 'odom', PUB_QOS),
                src.create_publisher(WrenchStamped, 'wrench', PUB_QOS)]
        written = []

        def on_diagnostics(msg):
            for s in msg.status:
                if s.name == 'recorder: recorder':
                    written.append(int({v.key: v.value for v in s.values}['messages_written']))

        src.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
        assert h.spin_until(lambda: all(p.get_subscription_count() for p in pubs), 20.0)
        publish_all(h, pubs, [odom, wrench])
        assert h.spin_until(lambda: written and written[-1] == 2 * N, 10.0), written
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        h.close()
    assert proc.returncode == 0, out
    assert (bag / 'metadata.yaml').is_file(), out
    assert bag_topics(bag) == {'/odom': ('nav_msgs/msg/Odometry', N),
                               '/wrench': ('geometry_msgs/msg/WrenchStamped', N)}
    check_bag(bag)
