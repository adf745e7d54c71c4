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
The controller node over its ROS interfaces: parameter services, safety and weight services.

Parameters are set through ``/<node>/set_parameters`` (rcl_interfaces/srv/SetParameters),
the service that ``ros2 param set`` calls, with the value types it sends.
"""

import itertools
import os
import time

from auv_nn_control.ros.common import make_executor
from auv_nn_control.ros.controller_node import ControllerNode
from auv_nn_control.ros.conversions import (
    arrays_to_odom, fill_accel, fill_trajectory, stamp_to_ns, wrench_to_array)
from auv_nn_control.ros.interfaces import LOOP_QOS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter as RclpyParameter
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory


def pvalue(v):
    """Build a ParameterValue as ros2 param set does from a YAML value."""
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    elif all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        pv.type, pv.integer_array_value = ParameterType.PARAMETER_INTEGER_ARRAY, list(v)
    else:
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(v)
    return pv


_NAMESPACES = itertools.count()


def fresh_namespace() -> str:
    """
    Return a namespace no other harness of this run has used.

    A participant of an earlier test (or a node of an earlier subprocess) whose end was not yet
    announced stays in the DDS graph for the lease time; a service of the same name then counts
    as unavailable, because servers and their response writers no longer pair up.  A harness in
    its own namespace shares no name with them.
    """
    return f'/t{os.getpid()}_{next(_NAMESPACES)}'


class Harness:
    """A controller node fed by a test node, all in one Context and its own namespace."""

    def __init__(self, tmp_path, **params):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.ns = fresh_namespace()
        base = {'watchdog_timeout': 0.3, 'weights_file': str(tmp_path / 'w.npz'),
                'vehicle_name': 'remus100_prestero'}
        base.update(params)
        self.ctrl = ControllerNode(context=self.context, namespace=self.ns, parameter_overrides=[
            RclpyParameter(k, value=v) for k, v in base.items()])
        self.node = Node('tester', context=self.context, namespace=self.ns)
        self.pub_odom = self.node.create_publisher(Odometry, 'odom', LOOP_QOS)
        self.pub_accel = self.node.create_publisher(AccelStamped, 'accel', LOOP_QOS)
        self.pub_traj = self.node.create_publisher(MultiDOFJointTrajectory, 'trajectory',
                                                   LOOP_QOS)
        self.wrenches = []
        self.diag = []
        self.node.create_subscription(WrenchStamped, 'wrench', self._on_wrench, LOOP_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.set_cli = self.node.create_client(SetParameters, 'controller/set_parameters')
        self.get_cli = self.node.create_client(GetParameters, 'controller/get_parameters')
        self.ex = make_executor(self.context, 'single')
        self.ex.add_node(self.ctrl)
        self.ex.add_node(self.node)
        self.k = 0
        self.spin_until(lambda: self.pub_odom.get_subscription_count() > 0
                        and self.set_cli.service_is_ready())

    def _on_wrench(self, msg):
        self.wrenches.append((stamp_to_ns(msg.header.stamp), wrench_to_array(msg)[1]))

    def spin_until(self, cond, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if cond():
                return True
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def ready(self, client, timeout):
        """
        Return ``client`` once its service is matched, or a new client of the same service.

        Under load a DDS match can be missed for good, which waiting does not repair: after a
        third of the timeout the client is made anew (new endpoints are matched anew), and the
        attribute that held it is pointed at the new one.
        """
        for _ in range(3):
            if client.wait_for_service(timeout_sec=timeout / 3):
                return client
            new = self.node.create_client(client.srv_type, client.srv_name)
            for name, value in list(vars(self).items()):
                if value is client:
                    setattr(self, name, new)
            self.node.destroy_client(client)
            client = new
        raise AssertionError(f'service {client.srv_name} not available after {timeout} s')

    def call(self, client, request, timeout=10.0):
        client = self.ready(client, timeout)
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), 'service call timed out'
        return future.result()

    def set_params(self, **values):
        req = SetParameters.Request()
        req.parameters = [Parameter(name=k.replace('__', '.'), value=pvalue(v))
                          for k, v in values.items()]
        return self.call(self.set_cli, req).results

    def send(self, eta=None, nu=None, nu_dot=None, frame='map_ned', t=None, wait=True):
        t = self.k * 0.01 if t is None else t
        eta = np.array([1.0, 0.0, 0.0, 0.0, 0.05, 0.0]) if eta is None else eta
        nu = np.array([2.0, 0.0, 0.1, 0.0, 0.0, 0.0]) if nu is None else nu
        nu_dot = np.zeros(6) if nu_dot is None else nu_dot
        odom = Odometry()
        arrays_to_odom(odom, t, np.nan_to_num(eta), np.nan_to_num(nu), frame)
        # The writer refuses NaN; put it in by hand, as a faulty driver would.
        if not np.all(np.isfinite(eta)):
            odom.pose.pose.position.x = float('nan')
        accel = AccelStamped()
        fill_accel(accel, t, nu_dot)
        traj = MultiDOFJointTrajectory()
        fill_trajectory(traj, t, np.zeros(6), np.array([2.5, 0, 0, 0, 0, 0.0]), np.zeros(6))
        n = len(self.wrenches)
        self.pub_traj.publish(traj)
        self.pub_accel.publish(accel)
        self.pub_odom.publish(odom)
        self.k += 1
        if wait:
            assert self.spin_until(lambda: len(self.wrenches) > n), 'no wrench'
            return self.wrenches[-1][1]
        return None

    def close(self):
        self.ex.shutdown()
        self.ctrl.destroy_node()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def harness(tmp_path):
    h = Harness(tmp_path)
    yield h
    h.close()


def test_gain_change_takes_effect_next_step(harness):
    """A K_PD change through set_parameters changes the wrench of the next step."""
    h = harness
    before = h.send()
    res = h.set_params(k_pd=[400, 0, 0, 0, 300, 300])   # integers, as ros2 param set sends
    assert res[0].successful, res[0].reason
    after = h.send()
    assert not np.allclose(before[0], after[0])
    assert list(h.ctrl.get_parameter('k_pd').value) == [400.0, 0.0, 0.0, 0.0, 300.0, 300.0]


@pytest.mark.parametrize('name, value, words', [
    ('k_pd', [200.0, 0.0, 0.0], 'exactly 6 entries'),
    ('k_pd', [-1.0, 0.0, 0.0, 0.0, 300.0, 300.0], 'k_pd[0]: must be >= 0'),
    ('controller', 'pid', 'must be one of lpnn, smc, pd'),
    ('lam', [0.0, 0.5, 0.5, 1.0, 1.0, 1.0], 'lam[0]: must be > 0'),
    ('adaptation__alpha', float('nan'), 'adaptation.alpha'),
    ('adaptation__alpha', 2e4, 'adaptation.alpha'),
    ('mass', 'heavy', 'mass: must be a number'),
])
def test_bad_values_refused_with_reason(harness, name, value, words):
    """A bad value is refused with a reason naming parameter and rule; nothing changes."""
    h = harness
    pname = name.replace('__', '.')
    old = h.ctrl.get_parameter(pname).value
    cfg_before = h.ctrl.controller.config
    res = h.set_params(**{name: value})
    assert not res[0].successful
    assert words in res[0].reason, res[0].reason
    assert h.ctrl.get_parameter(pname).value == old
    h.send()
    assert h.ctrl.controller.config is cfg_before


def test_read_only_parameter_refused(harness):
    """A read-only parameter cannot be changed at run time."""
    res = harness.set_params(mode='realtime')
    assert not res[0].successful
    assert harness.ctrl.get_parameter('mode').value == 'lockstep'


def test_switch_law_at_run_time(harness):
    """Changing the law to smc builds an smc controller at the next step."""
    h = harness
    h.send()
    assert h.set_params(controller='smc')[0].successful
    h.send()
    assert h.ctrl.controller.kind == 'smc'


@pytest.fixture
def realtime(tmp_path):
    h = Harness(tmp_path, mode='realtime')
    yield h
    h.close()


def test_watchdog_zeroes_and_recovers(realtime):
    """Real time: no odom for longer than the timeout gives zero wrench, ERROR, recovery."""
    h = realtime
    h.send()
    h.send()
    assert np.any(h.wrenches[-1][1] != 0.0)
    n = len(h.wrenches)
    assert h.spin_until(lambda: h.ctrl.loop.supervisor.stale, timeout=3.0)
    assert h.spin_until(lambda: len(h.wrenches) > n)
    assert np.all(h.wrenches[-1][1] == 0.0)
    assert h.spin_until(lambda: any(
        s.level == DiagnosticStatus.ERROR for d in h.diag for s in d.status), timeout=3.0)
    W_frozen = h.ctrl.controller.W.copy()
    tau = h.send()
    assert not h.ctrl.loop.supervisor.stale
    assert np.any(tau != 0.0)
    # the first step after recovery has no usable dt: the weights did not jump
    assert np.array_equal(h.ctrl.controller.W, W_frozen)
    h.send()
    assert not np.array_equal(h.ctrl.controller.W, W_frozen)
    assert h.ctrl.counts['watchdog_trips'] == 1


def test_nan_and_wrong_frame_rejected_and_counted(harness):
    """A NaN odom and a wrong-frame odom are rejected, counted, and yield no wrench."""
    h = harness
    h.send()
    n = len(h.wrenches)
    h.send(eta=np.array([np.nan, 0, 0, 0, 0, 0]), wait=False)
    h.send(frame='odom', wait=False)
    h.spin_until(lambda: h.ctrl.counts['rejected_nonfinite'] >= 1
                 and h.ctrl.counts['rejected_frame'] >= 1, timeout=3.0)
    assert h.ctrl.counts['rejected_nonfinite'] == 1
    assert h.ctrl.counts['rejected_frame'] == 1
    assert len(h.wrenches) == n
    tau = h.send()
    assert np.all(np.isfinite(tau))
    assert np.all(np.isfinite(h.ctrl.controller.W))


def test_out_of_order_odom_rejected(harness):
    """An odom stamped earlier than the last step is rejected."""
    h = harness
    h.send(t=1.0)
    h.send(t=0.5, wait=False)
    assert h.spin_until(lambda: h.ctrl.counts['rejected_out_of_order'] == 1, timeout=3.0)


def test_weights_reset_save_load_round_trip(harness, tmp_path):
    """Save, reset and load weights through the std_srvs services."""
    h = harness
    for _ in range(5):
        h.send()
    W = h.ctrl.controller.W.copy()
    assert np.linalg.norm(W) > 0.0
    save = h.node.create_client(Trigger, 'controller/save_weights')
    reset = h.node.create_client(Trigger, 'controller/reset_weights')
    load = h.node.create_client(Trigger, 'controller/load_weights')
    freeze = h.node.create_client(SetBool, 'controller/freeze_adaptation')
    r = h.call(save, Trigger.Request())
    assert r.success, r.message
    r = h.call(reset, Trigger.Request())
    assert r.success and np.all(h.ctrl.controller.W == 0.0)
    assert list(h.ctrl.get_parameter('k_pd').value) == [200.0, 0.0, 0.0, 0.0, 300.0, 300.0]
    r = h.call(load, Trigger.Request())
    assert r.success, r.message
    assert np.array_equal(h.ctrl.controller.W, W)
    r = h.call(freeze, SetBool.Request(data=True))
    assert r.success
    h.send()
    h.send()
    assert np.array_equal(h.ctrl.controller.W, W)
    # a file learnt on another vehicle is refused with the reason
    assert h.set_params(vehicle_name='bluerov2_heavy')[0].successful
    r = h.call(load, Trigger.Request())
    assert not r.success and 'bluerov2_heavy' in r.message


def _raw_odom(h, t, x=1.0, frame='map_ned', child='base_link_frd', qw=1.0):
    odom = Odometry()
    odom.header.frame_id = frame
    odom.child_frame_id = child
    odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(int(round(t * 1e9)), 10**9)
    odom.pose.pose.position.x = x
    odom.pose.pose.orientation.w = qw
    odom.twist.twist.linear.x = 2.0
    return odom


@pytest.mark.parametrize('case', [
    'nan_position', 'inf_position', 'zero_quaternion', 'nan_accel', 'inf_trajectory',
    'wrong_frame', 'wrong_child_frame', 'stamp_backwards', 'stamp_repeated', 'huge_values'])
def test_malformed_inputs_counted_never_nan(harness, case):
    """Malformed inputs are rejected and counted, shown on /diagnostics, and no NaN goes out."""
    h = harness
    h.send(t=1.0)
    h.send(t=1.01)
    before = dict(h.ctrl.counts)
    n = len(h.wrenches)
    t = 1.02
    traj = MultiDOFJointTrajectory()
    fill_trajectory(traj, t, np.zeros(6), np.array([2.5, 0, 0, 0, 0, 0.0]), np.zeros(6))
    accel = AccelStamped()
    fill_accel(accel, t, np.zeros(6))
    odom = _raw_odom(h, t)
    key = 'rejected_nonfinite'
    if case == 'nan_position':
        odom.pose.pose.position.y = float('nan')
    elif case == 'inf_position':
        odom.pose.pose.position.z = float('inf')
    elif case == 'zero_quaternion':
        odom.pose.pose.orientation.w = 0.0
    elif case == 'nan_accel':
        accel.accel.linear.x = float('nan')
    elif case == 'inf_trajectory':
        traj.points[0].velocities[0].linear.x = float('inf')
    elif case == 'wrong_frame':
        odom.header.frame_id = 'odom'
        key = 'rejected_frame'
    elif case == 'wrong_child_frame':
        odom.child_frame_id = 'base_link'
        key = 'rejected_frame'
    elif case in ('stamp_backwards', 'stamp_repeated'):
        odom = _raw_odom(h, 0.5 if case == 'stamp_backwards' else 1.01)
        key = 'rejected_out_of_order'
    elif case == 'huge_values':
        odom.pose.pose.position.x = 1e300
        odom.twist.twist.linear.x = 1e300
        key = 'rejected_implausible'
    h.pub_traj.publish(traj)
    h.pub_accel.publish(accel)
    h.pub_odom.publish(odom)
    if key is not None:
        assert h.spin_until(lambda: h.ctrl.counts[key] == before[key] + 1, timeout=3.0), (
            case, h.ctrl.counts)
        for _ in range(20):
            h.ex.spin_once(timeout_sec=0.01)
        assert len(h.wrenches) == n, f'{case}: a rejected input produced a wrench'
        report = h.ctrl.diagnostics.publish().status[0]
        values = {kv.key: kv.value for kv in report.values}
        assert int(values[key]) == before[key] + 1
    else:
        h.spin_until(lambda: len(h.wrenches) > n, timeout=2.0)
    assert all(np.all(np.isfinite(w)) for _, w in h.wrenches)
    assert np.all(np.isfinite(h.ctrl.controller.W))
    # and the loop goes on with good data
    tau = h.send(t=2.0)
    assert np.all(np.isfinite(tau))


def test_integer_values_are_stored_as_doubles(harness):
    """An integer array from ros2 param set is stored with the declared double type."""
    h = harness
    assert h.set_params(k_pd=[400, 0, 0, 0, 300, 300], mass=31)[0].successful
    p = h.ctrl.get_parameter('k_pd')
    assert p.type_ == RclpyParameter.Type.DOUBLE_ARRAY
    assert list(p.value) == [400.0, 0.0, 0.0, 0.0, 300.0, 300.0]
    assert h.ctrl.get_parameter('mass').type_ == RclpyParameter.Type.DOUBLE
    req = GetParameters.Request(names=['k_pd'])
    res = h.call(h.get_cli, req)
    assert res.values[0].type == ParameterType.PARAMETER_DOUBLE_ARRAY


def test_mixed_lists_sent_as_strings_are_parsed(harness):
    """ros2 param set sends "[-1.0, 0, ...]" and "2e4" as strings; they are read as numbers."""
    h = harness
    res = h.set_params(k_pd='[250.0, 0, 0, 0, 300, 300]', dt_max='0.25')
    assert res[0].successful and res[1].successful, (res[0].reason, res[1].reason)
    assert list(h.ctrl.get_parameter('k_pd').value) == [250.0, 0.0, 0.0, 0.0, 300.0, 300.0]
    bad = h.set_params(k_pd='[-1.0, 0, 0, 0, 300, 300]')[0]
    assert not bad.successful and 'k_pd[0]: must be >= 0' in bad.reason
    bad = h.set_params(k_pd='fast')[0]
    assert not bad.successful and 'k_pd' in bad.reason


def test_first_wrench_waits_for_its_subscribers(tmp_path):
    """
    Lock-step: the first wrench waits until wrench has wait_for_subscribers matched readers.

    A recorder that matches late still receives step 0 (issue: the bag missed the start).
    """
    h = Harness(tmp_path, wait_for_subscribers=2)
    try:
        h.send(wait=False)
        assert not h.spin_until(lambda: h.wrenches, timeout=1.0), 'sent before its readers'
        late = []
        h.node.create_subscription(WrenchStamped, 'wrench', late.append, LOOP_QOS)
        assert h.spin_until(lambda: h.wrenches and late, timeout=10.0)
        assert h.wrenches[0][0] == 0 and stamp_to_ns(late[0].header.stamp) == 0
        assert h.send() is not None     # later steps are not held
        assert h.spin_until(lambda: len(late) == 2, timeout=5.0)
    finally:
        h.close()
