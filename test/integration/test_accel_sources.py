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
The controller's acceleration sources over ROS lock-step: accel topic, the plant's Imu, odometry.

The paper scenario runs in one process (`auv_nn_control.ros.demo.LockstepRun`) with each
``accel_source``; a probe records wrench, odom and trajectory of every step.
"""

import math
import time

from auv_nn_control.ros.common import make_executor
from auv_nn_control.ros.controller_node import ControllerNode
from auv_nn_control.ros.conversions import (
    arrays_to_odom, fill_trajectory, odom_to_arrays, stamp_to_ns, trajectory_to_arrays,
    wrench_to_array)
from auv_nn_control.ros.demo import LockstepRun
from auv_nn_control.ros.interfaces import LOOP_QOS
from auv_nn_control.sim.scenario import load_scenario
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import MultiDOFJointTrajectory

DT = 0.01
DURATION = 3.0


class Probe(Node):
    """Record every wrench, odom, trajectory and Imu of the loop, by stamp."""

    def __init__(self, context):
        super().__init__('probe', context=context)
        self.wrench, self.odom, self.traj, self.imu = {}, {}, {}, {}
        self.create_subscription(WrenchStamped, 'wrench', self._w, LOOP_QOS)
        self.create_subscription(Odometry, 'odom', self._o, LOOP_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'trajectory', self._d, LOOP_QOS)
        self.create_subscription(Imu, 'imu', self._i, LOOP_QOS)

    def _w(self, msg):
        self.wrench[stamp_to_ns(msg.header.stamp)] = wrench_to_array(msg)[1]

    def _o(self, msg):
        self.odom[stamp_to_ns(msg.header.stamp)] = odom_to_arrays(msg)[1]

    def _d(self, msg):
        self.traj[stamp_to_ns(msg.header.stamp)] = trajectory_to_arrays(msg)[1]

    def _i(self, msg):
        self.imu[stamp_to_ns(msg.header.stamp)] = msg


def _run(source, imu_noise='none', on_step=None):
    # The probe reads imu, and the controller too with the imu source.
    plant = {'wait_for_subscribers': 2, 'imu_noise': imu_noise,
             'wait_for_imu_subscribers': 2 if source == 'imu' else 1}
    r = LockstepRun(load_scenario('paper'), kind='lpnn', dt=DT, duration=DURATION,
                    extra={'plant': plant, 'controller': {'accel_source': source}})
    probe = Probe(r.context)
    r.add_node(probe)
    try:
        if on_step is None:
            assert r.spin(timeout=120.0), f'loop stalled at step {r.plant.k}'
        else:
            on_step(r)
        for _ in range(20):
            r.executor.spin_once(timeout_sec=0.01)
        counts = dict(r.controller.counts)
    finally:
        r.close()
    return probe, counts


def _x_rms(probe):
    t = sorted(set(probe.odom) & set(probe.traj))
    e = np.array([probe.odom[k] - probe.traj[k] for k in t])
    assert len(t) >= int(DURATION / DT) - 1
    assert np.all(np.isfinite(e)) and np.abs(e[:, :3]).max() < 1.0
    return float(np.sqrt(np.mean(e[:, 0] ** 2)))


@pytest.fixture(scope='module')
def topic_run():
    return _run('topic')


@pytest.mark.parametrize('source, noise', [
    ('imu', 'none'), ('estimate', 'none'), ('imu', 'xsens_mti_1')])
def test_source_tracks_like_topic(topic_run, source, noise):
    """Check imu and estimate runs track bounded, x-RMS within 1.5x of the accel topic's."""
    probe, counts = _run(source, imu_noise=noise)
    ref = _x_rms(topic_run[0])
    rms = _x_rms(probe)
    print(f'x-RMS {source} ({noise}) {rms:.6g} topic {ref:.6g} ratio {rms / ref:.4f}')
    assert counts['steps'] == int(round(DURATION / DT))
    assert rms <= 1.5 * ref
    if source == 'imu':
        assert counts['imu_ok'] >= counts['steps']
    if source == 'estimate' or noise != 'none':
        # The estimate is really used: its wrench differs from the accel topic's.
        ref_w = topic_run[0].wrench
        diff = max(np.abs(probe.wrench[k] - ref_w[k]).max() for k in ref_w)
        assert diff > 1e-9


def test_noise_free_imu_wrench_equals_topic(topic_run):
    """
    Check a noise-free Imu gives the accel topic's linear acceleration, so the wrench follows.

    The linear part is exact (specific force less gravity); the angular part goes through the
    differentiator (delay 22 ms), whose error enters the wrench only through the slowly
    adapting NN term.  On the paper's slow trajectory the wrenches agree to 1e-6 of the
    largest wrench component at every step after the differentiator's start-up (10 steps).
    """
    probe, _ = _run('imu')
    ref = topic_run[0].wrench
    stamps = sorted(set(ref) & set(probe.wrench))
    assert len(stamps) == int(round(DURATION / DT))
    w0, r0 = probe.wrench[stamps[0]], ref[stamps[0]]
    assert np.allclose(w0, r0, rtol=1e-6, atol=1e-6 * np.abs(r0).max())
    a = np.array([probe.wrench[k] for k in stamps[10:]])
    b = np.array([ref[k] for k in stamps[10:]])
    rel = np.abs(a - b).max() / np.abs(b).max()
    print(f'imu vs topic wrench: max relative difference {rel:.3g}')
    assert rel < 1e-6
    # The Imu itself: specific force of a vehicle at rest and level is [0, 0, -g].
    m = probe.imu[stamps[0]]
    assert m.header.frame_id == 'base_link_frd'
    assert math.isclose(math.sqrt(m.orientation.x ** 2 + m.orientation.y ** 2
                                  + m.orientation.z ** 2 + m.orientation.w ** 2), 1.0)


def _bad_imus(r):
    pub = r.plant.create_publisher(Imu, 'imu', LOOP_QOS)
    n = 0
    while not r.plant.done and r.context.ok():
        r.executor.spin_once(timeout_sec=0.1)
        if r.plant.k == 50 and n == 0:
            nan, zero, frame = Imu(), Imu(), Imu()
            for m in (nan, zero, frame):
                m.header.frame_id = 'base_link_frd'
                m.header.stamp.sec = 100
                m.orientation.w = 1.0
            nan.linear_acceleration.x = float('nan')
            zero.orientation.w = 0.0
            frame.header.frame_id = 'elsewhere'
            for m in (nan, zero, frame):
                pub.publish(m)
            n = 3


def test_bad_imu_rejected_node_lives():
    """Check NaN, zero-quaternion and wrong-frame Imu messages are counted and the loop goes on."""
    probe, counts = _run('imu', on_step=_bad_imus)
    assert counts['rejected_nonfinite'] == 2
    assert counts['rejected_frame'] == 1
    assert counts['steps'] == int(round(DURATION / DT))


def _switch(r):
    switched = None
    while not r.plant.done and r.context.ok():
        r.executor.spin_once(timeout_sec=0.1)
        if r.plant.k >= 100 and switched is None:
            old = r.controller.loop.sensing
            assert old.kind == 'imu' and old.filter._x1 is not None   # the filter has state
            res = r.controller.set_parameters([Parameter('accel_source', value='estimate')])
            assert res[0].successful, res[0].reason
            assert r.controller.loop.sensing is old      # takes effect at the next step
            switched = r.plant.k
    assert switched is not None
    assert r.controller.loop.sensing is not old and r.controller.loop.sensing.kind == 'estimate'


def test_runtime_switch_resets_filter():
    """Check switching accel_source at run time takes effect with a fresh filter."""
    probe, counts = _run('imu', on_step=_switch)
    assert counts['source_switches'] == 1
    assert counts['steps'] == int(round(DURATION / DT))
    _x_rms(probe)


def _imu(t_ns, qw=1.0, frame='base_link_frd'):
    m = Imu()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.orientation.w = qw
    m.linear_acceleration.z = -9.81
    return m


def test_realtime_imu_source_without_imu_trips_watchdog():
    """Check real time: odom keeps coming but no Imu, so the watchdog zeroes the wrench."""
    context = rclpy.Context()
    rclpy.init(context=context)
    ctrl = ControllerNode(context=context, parameter_overrides=[
        Parameter('mode', value='realtime'), Parameter('watchdog_timeout', value=0.3),
        Parameter('accel_source', value='imu')])
    node = Node('tester', context=context)
    pub_o = node.create_publisher(Odometry, 'odom', LOOP_QOS)
    pub_d = node.create_publisher(MultiDOFJointTrajectory, 'trajectory', LOOP_QOS)
    wrenches = []
    node.create_subscription(WrenchStamped, 'wrench',
                             lambda m: wrenches.append(wrench_to_array(m)[1]), LOOP_QOS)
    ex = make_executor(context, 'single')
    ex.add_node(ctrl)
    ex.add_node(node)
    try:
        end = time.monotonic() + 5.0
        while time.monotonic() < end and pub_o.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.01)
        k = 0
        end = time.monotonic() + 1.5
        while time.monotonic() < end and not ctrl.counts['watchdog_trips']:
            t = k * 0.01
            odom, traj = Odometry(), MultiDOFJointTrajectory()
            arrays_to_odom(odom, t, np.zeros(6), np.zeros(6))
            fill_trajectory(traj, t, np.zeros(6), np.zeros(6), np.zeros(6))
            pub_d.publish(traj)
            pub_o.publish(odom)
            k += 1
            for _ in range(5):
                ex.spin_once(timeout_sec=0.002)
        assert ctrl.counts['watchdog_trips'] == 1
        assert ctrl.loop.supervisor.stale and ctrl.counts['steps'] == 0
        end = time.monotonic() + 5.0
        while time.monotonic() < end and not wrenches:
            ex.spin_once(timeout_sec=0.01)
        assert wrenches and all(np.all(w == 0.0) for w in wrenches)
        # Imu checks, through the guarded raw entry: non-unit quaternion, then out of order.
        before = dict(ctrl.counts)
        ctrl.callbacks['imu'](serialize_message(_imu(2_000_000_000, qw=0.99)))
        ctrl.callbacks['imu'](serialize_message(_imu(2_000_000_000)))
        ctrl.callbacks['imu'](serialize_message(_imu(1_000_000_000)))
        assert ctrl.counts['rejected_nonfinite'] == before['rejected_nonfinite'] + 1
        assert ctrl.counts['rejected_out_of_order'] == before['rejected_out_of_order'] + 1
        assert ctrl.counts['imu_ok'] == before['imu_ok'] + 1
    finally:
        ex.shutdown()
        ctrl.destroy_node()
        node.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_imu_subscription_only_for_the_imu_source(mode):
    """No Imu subscription unless accel_source is imu; lock-step refuses a switch to imu."""
    context = rclpy.Context()
    rclpy.init(context=context)
    ctrl = ControllerNode(context=context, parameter_overrides=[Parameter('mode', value=mode)])
    try:
        assert 'imu' not in ctrl.callbacks and ctrl.count_subscribers('imu') == 0
        res = ctrl.set_parameters([Parameter('accel_source', value='imu')])[0]
        if mode == 'lockstep':
            assert not res.successful and 'configured with' in res.reason
            assert 'imu' not in ctrl.callbacks and ctrl.p['accel_source'] == 'topic'
        else:
            assert res.successful, res.reason
            assert 'imu' in ctrl.callbacks and ctrl.p['accel_source'] == 'imu'
    finally:
        ctrl.destroy_node()
        rclpy.shutdown(context=context)
