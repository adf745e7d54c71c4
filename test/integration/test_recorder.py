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
import re
import resource
import signal
import subprocess
import sys
import time

from auv_nn_control.bags.reading import iter_raw
from auv_nn_control.bags.recording import bag_topics, read_bag
from auv_nn_control.ros.common import OK, WARN
from auv_nn_control.ros.recorder_node import RecorderError, RecorderNode
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, WrenchStamped
from mcap_ros2.reader import read_ros2_messages
from nav_msgs.msg import Odometry
import numpy as np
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
                if (s.name == 'recorder: bag' and values.get('count /odom') == '20'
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
        ({'qos_depth': 0}, 'qos_depth'),
        ({'drain_timeout': 'soon'}, 'drain_timeout'),
    ]
    for params, name in cases:
        overrides = [Parameter('bag_path', value=str(tmp_path / 'b')),
                     *[Parameter(k, value=v) for k, v in params.items()]]
        with pytest.raises(RecorderError, match=f'parameter.*{name}'):
            RecorderNode(context=context, parameter_overrides=overrides)
        assert not (tmp_path / 'b').exists(), 'nothing is created for a bad parameter'


def _bag_path(path: Path, **params) -> list:
    return [Parameter('bag_path', value=str(path)), Parameter('topics', value=['odom']),
            *[Parameter(k, value=v) for k, v in params.items()]]


def test_existing_bag_path_is_refused_and_never_touched(context, tmp_path):
    """Issue 9 item 1: an existing path needs overwrite, and only a bag of ours is replaced."""
    precious = tmp_path / 'precious'
    (precious / 'sub').mkdir(parents=True)
    (precious / 'notes.txt').write_text('keep me')
    (precious / 'sub' / 'data.csv').write_text('1,2\n')
    with pytest.raises(RecorderError, match=r'parameter bag_path .*precious: already exists; '
                                            r'.*set overwrite:=true'):
        RecorderNode(context=context, parameter_overrides=_bag_path(precious))
    with pytest.raises(RecorderError, match='precious: exists and is not a bag written by this '
                                            'package'):
        RecorderNode(context=context, parameter_overrides=_bag_path(precious, overwrite=True))
    assert (precious / 'notes.txt').read_text() == 'keep me'
    assert (precious / 'sub' / 'data.csv').read_text() == '1,2\n'
    # A bag this package wrote is replaced when asked.
    old = tmp_path / 'old'
    rec = RecorderNode(context=context, parameter_overrides=_bag_path(old))
    rec.destroy_node()
    assert sorted(p.name for p in old.iterdir()) == ['metadata.yaml', 'old_0.mcap']
    with pytest.raises(RecorderError, match='already exists'):
        RecorderNode(context=context, parameter_overrides=_bag_path(old))
    rec = RecorderNode(context=context, parameter_overrides=_bag_path(old, overwrite=True))
    rec.destroy_node()
    assert (old / 'metadata.yaml').is_file()


def test_no_middleware_event_is_armed(context, tmp_path):
    """Issue 9 item 5: no QoS event on the recorder's subscriptions or its publisher."""
    rec = RecorderNode(context=context, parameter_overrides=[
        Parameter('bag_path', value=str(tmp_path / 'bag'))])
    try:
        subs = list(rec.subscriptions)
        assert len(subs) >= 10, 'the loop topics are subscribed at construction'
        assert [s.event_handlers for s in subs] == [[]] * len(subs)
        pubs = [p for p in rec.publishers if p.topic_name == '/diagnostics']
        assert pubs and all(p.event_handlers == [] for p in pubs)
    finally:
        rec.destroy_node()


def test_missing_steps_warn_for_a_window_only(harness, tmp_path):
    """Issue 9 items 5 and 14: loss counted from the stamps' grid; the WARN clears."""
    bag = tmp_path / 'bag'
    rec = recorder(harness, bag, ['odom', 'wrench'], warn_window=1.0)
    src = harness.add(rclpy.create_node('source', context=harness.ctx))
    pub = src.create_publisher(Odometry, 'odom', PUB_QOS)
    pub_w = src.create_publisher(WrenchStamped, 'wrench', PUB_QOS)
    assert harness.spin_until(lambda: pub.get_subscription_count() and
                              pub_w.get_subscription_count())
    sent = [k for k in range(200) if k not in (50, 51, 52, 120)]
    for k in sent:
        pub.publish(odom(k))
        pub_w.publish(wrench(k))
    assert harness.spin_until(lambda: rec.counts['/odom'] == len(sent)
                              and rec.counts['/wrench'] == len(sent))
    assert rec.missing() == {'/odom': 4, '/wrench': 4}
    level, message, values = rec._report()
    assert level == WARN and message.startswith('8 messages missing in the last 1 s'), message
    assert values['messages_missing_total'] == 8
    time.sleep(1.2)
    level, message, values = rec._report()
    assert level == OK, message
    assert values['messages_missing_recent'] == 0 and values['messages_missing_total'] == 8


def test_one_clock_in_header_mode(harness, tmp_path):
    """Issue 9 item 2: wall-stamped /diagnostics and unstamped messages go on the stamps' clock."""
    bag = tmp_path / 'bag'
    rec = recorder(harness, bag, ['odom', '/diagnostics', 'extra'], stamp_source='header',
                   topic_types=['extra=std_msgs/msg/Float64MultiArray'])
    src = harness.add(rclpy.create_node('source', context=harness.ctx))
    pub_odom = src.create_publisher(Odometry, 'odom', PUB_QOS)
    pub_diag = src.create_publisher(DiagnosticArray, '/diagnostics', PUB_QOS)
    pub_extra = src.create_publisher(Float64MultiArray, 'extra', PUB_QOS)
    pubs = [pub_odom, pub_diag, pub_extra]
    assert harness.spin_until(lambda: all(p.get_subscription_count() for p in pubs))
    wall = DiagnosticArray()
    wall.header.stamp = src.get_clock().now().to_msg()       # another clock: wall time
    pub_diag.publish(wall)
    pub_extra.publish(Float64MultiArray(data=[-1.0]))       # before any stamp: held
    harness.spin_until(lambda: False, timeout=0.5)             # both received, none stamped
    for k in range(10):
        pub_odom.publish(odom(k))
    assert harness.spin_until(lambda: rec.counts['/odom'] == 10)
    pub_diag.publish(wall)
    pub_extra.publish(Float64MultiArray(data=[9.0]))        # at the latest stamp
    assert harness.spin_until(lambda: rec.counts['/extra'] == 2
                              and rec.counts['/diagnostics'] == 2)
    rec.close_bag()
    data = read_bag(bag)
    lo, hi = odom_ns(0), odom_ns(9)
    for topic, msgs in data.items():
        assert all(lo <= t <= hi for t, _ in msgs), (topic, [t for t, _ in msgs])
    assert [t for t, _ in data['/extra']] == [lo, hi]
    assert [t for t, _ in data['/diagnostics']] == [lo, hi]
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['duration']['nanoseconds'] == hi - lo
    assert info['starting_time']['nanoseconds_since_epoch'] == lo
    diag = rec.diagnostics.publish()      # the recorder's own health, on the bag's clock
    assert diag.header.stamp.sec * 10**9 + diag.header.stamp.nanosec == hi


def odom_ns(k: int) -> int:
    return 10**9 + k * 10**6


def test_lockstep_bag_is_on_simulated_time(tmp_path):
    """Issue 9 item 2: a lock-step bag spans the simulated run, /diagnostics included."""
    from auv_nn_control.ros.demo import LockstepRun
    from auv_nn_control.sim.scenario import load_scenario
    bag = tmp_path / 'lockstep'
    duration = 0.3
    scenario = load_scenario('paper')
    run = LockstepRun(scenario, duration=duration, bag=str(bag))
    try:
        dt_ns = run.plant.dt_ns
        for node in (run.plant, run.controller, run.trajectory):
            node.diagnostics.publish()          # before step 0: no simulated time yet
        assert run.spin(timeout=120.0)
        for node in (run.plant, run.controller, run.trajectory):
            node.diagnostics.publish()          # at the end
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            run.executor.spin_once(timeout_sec=0.02)
    finally:
        run.close()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    sim_ns = int(round(duration * 1e9))
    assert abs(info['duration']['nanoseconds'] - sim_ns) <= dt_ns, info['duration']
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    data = read_bag(bag)
    assert len(data['/diagnostics']) >= 6
    for topic, msgs in data.items():
        times = [t for t, _ in msgs]
        assert times and 0 <= min(times) and max(times) <= sim_ns, (topic, times[:3], times[-3:])
    statuses = {s.name: s for _, m in data['/diagnostics'] for s in m.status}
    assert {'plant: odom', 'controller: wrench', 'trajectory: trajectory'} <= set(statuses)
    assert statuses['plant: odom'].hardware_id == scenario.vehicle
    assert statuses['controller: wrench'].hardware_id == scenario.vehicle
    for _, m in data['/diagnostics']:
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec <= sim_ns


def test_demo_bag_has_the_loop_at_every_step_and_telemetry_at_100_hz(tmp_path):
    """
    Hold the demo's 1 kHz loop as shipped to every loop topic at every step.

    Odom, accel, trajectory, wrench and /clock come at every step, once each; every telemetry
    topic at >= 100 Hz of simulated time, from step 0 to the last 10 ms, on the steps the
    controller computed.
    """
    from auv_nn_control.ros.demo import LockstepRun
    from auv_nn_control.ros.interfaces import TELEMETRY
    from auv_nn_control.sim.scenario import load_scenario
    bag = tmp_path / 'demo'
    run = LockstepRun(load_scenario('paper'), dt=0.001, duration=0.25, bag=str(bag))
    try:
        assert run.spin(timeout=120.0)
        steps, dt_ns = run.plant.k, run.plant.dt_ns
    finally:
        run.close()
    assert steps == 250
    stamps = {}
    for topic, t_ns, data in iter_raw(bag):
        stamps.setdefault(topic, []).append(t_ns)
    grid = [k * dt_ns for k in range(steps)]
    for topic in ('/odom', '/accel', '/trajectory', '/wrench', '/clock'):
        assert stamps[topic] == grid, topic
    for topic in ['/' + t.name for t in TELEMETRY]:
        t = np.array(stamps[topic])
        assert t[0] == 0 and t[-1] >= grid[-1] - 10_000_000, topic
        assert np.all(np.diff(t) > 0) and np.diff(t).max() <= 10_000_000, topic
        assert set(t) <= set(grid), topic
        assert len(t) < steps, topic            # decimated: fewer than one per step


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
                if s.name == 'recorder: bag':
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


def _recorder_process(env, *params, preexec_fn=None) -> subprocess.Popen:
    args = [a for p in params for a in ('-p', p)]
    return subprocess.Popen(
        [sys.executable, '-m', 'auv_nn_control.ros.recorder_node', '--ros-args', *args],
        env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True, preexec_fn=preexec_fn)


def _finish(proc: subprocess.Popen, sig=None, timeout: float = 30.0) -> str:
    try:
        if sig is not None:
            proc.send_signal(sig)
        out, _ = proc.communicate(timeout=timeout)
        return out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.parametrize('param, text', [
    ('stamp_source:=wall', 'parameter stamp_source'),
    ('qos_depth:=0', 'parameter .*qos_depth'),
    ('overwrite:=maybe', 'parameter .*overwrite'),
    ('EXISTING', r'parameter bag_path .*precious: already exists'),
])
def test_process_bad_parameter_is_one_line_and_exit_2(tmp_path, ros_env, param, text):
    """Issue 9 items 1 and 9: one line with the node's prefix, exit 2, nothing touched."""
    precious = tmp_path / 'precious'
    precious.mkdir()
    (precious / 'notes.txt').write_text('keep me')
    bag = precious if param == 'EXISTING' else tmp_path / 'bag'
    params = [f'bag_path:={bag}'] + ([] if param == 'EXISTING' else [param])
    proc = _recorder_process(ros_env, *params)
    out = _finish(proc)
    assert proc.returncode == 2, out
    lines = out.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('recorder_node: error: '), out
    assert re.search(text, lines[0]), out
    assert not (tmp_path / 'bag').exists()
    assert [p.name for p in precious.iterdir()] == ['notes.txt']


def test_process_drains_what_it_received_on_sigint(context, tmp_path, ros_env):
    """Issue 9 item 11: SIGINT right after a burst: every message of every topic is in the bag."""
    bag = tmp_path / 'bag'
    proc = _recorder_process(ros_env, f'bag_path:={bag}', 'topics:=[odom,accel,wrench]',
                             'stamp_source:=header')
    h = Harness(context, EventsExecutor)
    n = 900
    try:
        src = h.add(rclpy.create_node('source', context=context))
        pubs = [src.create_publisher(Odometry, 'odom', PUB_QOS),
                src.create_publisher(AccelStamped, 'accel', PUB_QOS),
                src.create_publisher(WrenchStamped, 'wrench', PUB_QOS)]
        assert h.spin_until(lambda: all(p.get_subscription_count() for p in pubs), 20.0)
        accel = AccelStamped()
        for k in range(n):
            pubs[0].publish(odom(k))
            accel.header.stamp = stamp(10**9 + k * 10**6)
            pubs[1].publish(accel)
            pubs[2].publish(wrench(k))
        proc.send_signal(signal.SIGINT)
        h.spin_until(lambda: proc.poll() is not None, 20.0)   # keep the writers alive
        out = _finish(proc)
    finally:
        h.close()
    assert proc.returncode == 0, out
    assert 'subscribed to 3 topics (/accel, /odom, /wrench)' in out
    assert bag_topics(bag) == {'/odom': ('nav_msgs/msg/Odometry', n),
                               '/accel': ('geometry_msgs/msg/AccelStamped', n),
                               '/wrench': ('geometry_msgs/msg/WrenchStamped', n)}, out
    assert 'Traceback' not in out and 'rosout' not in out, out


def _small_files(limit: int):
    def preexec():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_process_full_disk_stops_with_one_error_and_a_closed_bag(context, tmp_path, ros_env):
    """
    Issue 9 item 13: a write error stops the recorder: one error line, a readable bag, exit 1.

    The full disk is a file size limit (RLIMIT_FSIZE, SIGXFSZ ignored: writes fail with
    EFBIG as they would with ENOSPC), which needs no root.
    """
    bag = tmp_path / 'bag'
    limit = 3 * 2**20
    proc = _recorder_process(ros_env, f'bag_path:={bag}', 'topics:=[big]',
                             'topic_types:=[big=std_msgs/msg/Float64MultiArray]',
                             'chunk_size:=65536', preexec_fn=_small_files(limit))
    h = Harness(context, EventsExecutor)
    try:
        src = h.add(rclpy.create_node('source', context=context))
        pub = src.create_publisher(Float64MultiArray, 'big', PUB_QOS)
        assert h.spin_until(lambda: pub.get_subscription_count(), 20.0)
        for k in range(600):                                    # 600 x 8 kB > 3 MiB
            pub.publish(Float64MultiArray(data=[float(k)] * 1000))
            if k % 50 == 49:
                h.spin_until(lambda: proc.poll() is not None, 0.05)
        h.spin_until(lambda: proc.poll() is not None, 20.0)
        out = _finish(proc, signal.SIGINT if proc.poll() is None else None)
    finally:
        h.close()
    assert proc.returncode == 1, out
    assert 'Traceback' not in out, out
    errors = [line for line in out.splitlines() if '[ERROR]' in line or ' error: ' in line]
    assert len(errors) == 1 and 'File too large' in errors[0], out
    assert 'recording stopped' in errors[0]
    assert (bag / 'metadata.yaml').is_file(), out
    data = read_bag(bag)['/big']
    assert 0 < len(data) < 600
    assert [m.data[0] for _, m in data] == [float(k) for k in range(len(data))]
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == len(data)
    assert (bag / 'bag_0.mcap').stat().st_size <= limit


def test_real_time_full_rate_run_ends_cleanly_on_sigint(tmp_path, ros_env):
    """
    Issue 9 item 5: a minute of the real-time loop at 1 kHz, four processes, then SIGINT.

    The recorder once deadlocked in rmw_fastrtps 16 s into such a run (message-lost event
    under the EventsExecutor) and then ignored SIGINT. It must record to the end, exit 0 and
    leave metadata.yaml. The one long test of the suite (about 65 s).
    """
    bin_dir = Path(sys.executable).parent
    params = ROOT / 'config' / 'params' / 'paper.yaml'
    bag = tmp_path / 'realtime'
    common = ['--ros-args', '--params-file', str(params)]
    procs, logs = {}, {}

    def start(name, *extra):
        logs[name] = open(tmp_path / f'{name}.log', 'w')
        procs[name] = subprocess.Popen([str(bin_dir / name), *common, *extra], env=ros_env,
                                       stdout=logs[name], stderr=subprocess.STDOUT,
                                       start_new_session=True)

    try:
        start('recorder_node', '-p', f'bag_path:={bag}')
        start('controller_node', '-p', 'mode:=realtime')
        start('trajectory_node', '-p', 'mode:=realtime')
        start('plant_node', '-p', 'mode:=realtime', '-p', 'rate:=1000.0')
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and all(p.poll() is None for p in procs.values()):
            time.sleep(0.5)
        running = {n: p.poll() is None for n, p in procs.items()}
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        try:
            rec_code = procs['recorder_node'].wait(timeout=30)
        except subprocess.TimeoutExpired:
            rec_code = None
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        for f in logs.values():
            f.close()
    out = (tmp_path / 'recorder_node.log').read_text()
    assert running['recorder_node'], f'recorder ended before SIGINT:\n{out}'
    assert rec_code == 0, f'recorder exit {rec_code}:\n{out}'
    assert 'Traceback' not in out, out
    assert (bag / 'metadata.yaml').is_file(), out
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    # Whatever rate the plant achieved here, the recording went on to the end of the minute.
    assert counts.get('/odom', 0) > 5000, counts
    data = read_bag(bag, ['/odom'])['/odom']
    last = data[-1][1].header.stamp
    assert last.sec + last.nanosec * 1e-9 > 5.0
    print(f'real time, 60 s: {counts["/odom"]} odom recorded ({counts["/odom"] / 60:.0f} Hz)')


def test_in_process_publishers_are_recorded_once_at_the_publish_call(context, tmp_path):
    """
    ``record_in_process``: every message of a taken publisher is in the bag once, its bytes.

    The topic's DDS subscription is dropped (a second publisher in another node of the
    process is taken too); a message object is serialized; a lifecycle publisher is recorded
    only while active; a topic under a ``ns/*`` prefix is taken before it was discovered; an
    error of the recording is a warning, never an exception in the publisher's node.
    """
    from rclpy.lifecycle import LifecycleNode
    from rclpy.serialization import serialize_message
    h = Harness(context, SingleThreadedExecutor)
    try:
        rec = recorder(h, tmp_path / 'bag', ['/odom', '/wrench', 'extra/*'],
                       stamp_source='header')
        pub_node = h.add(rclpy.create_node('pub', context=context))
        other = h.add(LifecycleNode('other', context=context))
        pub = pub_node.create_publisher(Odometry, 'odom', PUB_QOS)
        pub2 = other.create_publisher(Odometry, 'odom', PUB_QOS)
        lpub = other.create_lifecycle_publisher(WrenchStamped, 'wrench', PUB_QOS)
        extra = pub_node.create_publisher(Float64MultiArray, 'extra/e', PUB_QOS)
        event = pub_node.create_publisher(Float64MultiArray, 'extra/transition_event', PUB_QOS)
        assert '/odom' in rec.subscribed()
        taken = rec.record_in_process([pub, pub2, lpub, extra, event])   # ns/* skips events
        assert sorted(taken) == ['/extra/e', '/odom', '/odom', '/wrench']
        assert '/odom' not in rec.subscribed() and '/wrench' not in rec.subscribed()
        sent = []
        for k in range(20):
            data = serialize_message(odom(k))
            (pub if k % 2 else pub2).publish(data if k % 3 else odom(k))
            sent.append(data)
        w = WrenchStamped()
        w.header.stamp = stamp(10**9)
        lpub.publish(w)                         # inactive: neither sent nor recorded
        lpub.on_activate(None)
        w.header.stamp = stamp(10**9 + 5 * 10**6)
        lpub.publish(w)
        extra.publish(Float64MultiArray(data=[1.0, 2.0]))
        for _ in range(20):
            h.executor.spin_once(timeout_sec=0.01)
        assert rec.counts['/odom'] == 20 and rec.counts['/wrench'] == 1
        assert rec.counts['/extra/e'] == 1
        rec.rec.topics['/odom'].stamp = lambda data: 1 // 0     # a recording that fails
        pub.publish(sent[0])                    # sent; a warning, not recorded
        assert rec.counts['/odom'] == 20
        rec.close_bag()
    finally:
        h.close()
    got = list(iter_raw(tmp_path / 'bag'))
    assert [bytes(d) for t, _, d in got if t == '/odom'] == sent
    assert [t_ns for t, t_ns, _ in got if t == '/wrench'] == [10**9 + 5 * 10**6]


def test_demo_bag_in_process_equals_the_bag_recorded_over_dds(tmp_path):
    """The demo's in-process recording writes the messages the DDS recording writes."""
    from auv_nn_control.ros.demo import LockstepRun
    from auv_nn_control.sim.scenario import load_scenario
    bags = {}
    for in_process in (True, False):
        bag = tmp_path / f'demo_{in_process}'
        run = LockstepRun(load_scenario('paper'), dt=0.001, duration=0.1, bag=str(bag),
                          in_process=in_process)
        try:
            assert run.spin(timeout=120.0)
            local = sorted(t.name for t in run.recorder.rec.topics.values() if t.local)
        finally:
            run.close()
        bags[in_process] = sorted((t, t_ns, bytes(d)) for t, t_ns, d in iter_raw(bag)
                                  if t != '/diagnostics')
        assert (local != []) == in_process
    assert len(bags[True]) > 5 * 100
    assert bags[True] == bags[False]
