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
The controller as a managed node, driven through its lifecycle services as a manager would.

The transitions go through ``/controller/change_state`` and ``/controller/get_state``
(lifecycle_msgs), the services ``ros2 lifecycle set`` and a lifecycle manager call; the node
runs with ``autostart: false``.  One Context per test, the single-threaded executor (an
exception escaping a callback would end ``spin_once`` and the test); the last test runs the
installed executable under the events executor of ``run_node`` and checks its output.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from auv_nn_control.core.controllers import make_controller
from auv_nn_control.core.weights import load_weights
from auv_nn_control.ros.common import make_executor
from auv_nn_control.ros.controller_node import ControllerNode
from auv_nn_control.ros.controller_params import config_from_params
from auv_nn_control.ros.conversions import arrays_to_odom
from auv_nn_control.ros.demo import LockstepRun
from auv_nn_control.ros.interfaces import LOOP_QOS
from auv_nn_control.ros.recorder_node import RecorderNode
from auv_nn_control.sim.scenario import load_scenario
from geometry_msgs.msg import AccelStamped, WrenchStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_controller_node import fresh_namespace, Harness
from trajectory_msgs.msg import MultiDOFJointTrajectory

BIN = Path(sys.executable).parent
VEHICLE = 'remus100_prestero'
# The inputs Harness.send publishes (a tracking error, so the law adapts).
ETA = np.array([1.0, 0.0, 0.0, 0.0, 0.05, 0.0])
NU = np.array([2.0, 0.0, 0.1, 0.0, 0.0, 0.0])
DESIRED = (np.zeros(6), np.array([2.5, 0, 0, 0, 0, 0.0]), np.zeros(6))


class Managed(Harness):
    """A controller started with ``autostart: false`` and a tester with lifecycle clients."""

    def __init__(self, tmp_path, **params):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.weights_file = str(tmp_path / 'w.npz')
        # A watchdog that cannot trip on a loaded machine: it is not what is tested here.
        base = {'autostart': False, 'watchdog_timeout': 5.0, 'weights_file': self.weights_file,
                'vehicle_name': VEHICLE}
        base.update(params)
        self.ns = fresh_namespace()
        self.ctrl = ControllerNode(context=self.context, namespace=self.ns, parameter_overrides=[
            Parameter(k, value=v) for k, v in base.items()])
        self.node = Node('tester', context=self.context, namespace=self.ns)
        self.pub_odom = self.node.create_publisher(Odometry, 'odom', LOOP_QOS)
        self.pub_accel = self.node.create_publisher(AccelStamped, 'accel', LOOP_QOS)
        self.pub_traj = self.node.create_publisher(MultiDOFJointTrajectory, 'trajectory',
                                                   LOOP_QOS)
        self.wrenches = []
        self.telemetry = []
        self.node.create_subscription(WrenchStamped, 'wrench', self._on_wrench, LOOP_QOS)
        self.node.create_subscription(Float64MultiArray, 'controller/weights',
                                      lambda m: self.telemetry.append(list(m.data)), LOOP_QOS)
        self.change_cli = self.node.create_client(ChangeState, 'controller/change_state')
        self.state_cli = self.node.create_client(GetState, 'controller/get_state')
        self.avail_cli = self.node.create_client(GetAvailableTransitions,
                                                 'controller/get_available_transitions')
        self.save_cli = self.node.create_client(Trigger, 'controller/save_weights')
        self.ex = make_executor(self.context, 'single')
        self.ex.add_node(self.ctrl)
        self.ex.add_node(self.node)
        self.k = 0
        assert self.spin_until(lambda: self.change_cli.service_is_ready()
                               and self.state_cli.service_is_ready())

    # Generous bounds: discovery of a node with this many services is slow on a loaded machine.
    def spin_until(self, cond, timeout=30.0):
        return super().spin_until(cond, timeout)

    def call(self, client, request, timeout=30.0):
        return super().call(client, request, timeout)

    def state(self) -> str:
        return self.call(self.state_cli, GetState.Request()).current_state.label

    def change(self, transition_id: int = 0, label: str = '') -> bool:
        req = ChangeState.Request(transition=Transition(id=transition_id, label=label))
        return self.call(self.change_cli, req).success

    def available(self) -> set:
        res = self.call(self.avail_cli, GetAvailableTransitions.Request())
        return {t.transition.label for t in res.available_transitions}

    def matched(self) -> None:
        """Wait until the controller's subscriptions and publishers see the tester."""
        pubs = [self.pub_odom, self.pub_accel, self.pub_traj, self.ctrl.out.wrench]
        pubs += [self.ctrl.out.tele['weights']] if 'weights' in self.ctrl.out.tele else []
        assert self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs))

    def saved(self) -> np.ndarray:
        r = self.call(self.save_cli, Trigger.Request())
        assert r.success, r.message
        return load_weights(self.weights_file, VEHICLE)

    def diag(self):
        report = self.ctrl.diagnostics.publish().status[0]
        return report, {kv.key: kv.value for kv in report.values}

    def settle(self, n: int = 20) -> None:
        for _ in range(n):
            self.ex.spin_once(timeout_sec=0.01)


@pytest.fixture
def managed(tmp_path):
    h = Managed(tmp_path)
    yield h
    h.close()


def _configured(h) -> None:
    assert h.change(Transition.TRANSITION_CONFIGURE)
    h.matched()


def test_autostart_false_comes_up_unconfigured(managed):
    """Unconfigured: no subscriptions and no wrench publisher; configure and shutdown only."""
    h = managed
    assert h.state() == 'unconfigured'
    h.settle()
    assert h.pub_odom.get_subscription_count() == 0
    assert h.node.count_publishers('wrench') == 0
    assert h.available() == {'configure', 'shutdown'}
    report, values = h.diag()
    assert values['lifecycle'] == 'unconfigured' and 'unconfigured' in report.message


def test_autostart_default_is_active(tmp_path):
    """Without the parameter the node configures and activates itself, as before."""
    h = Managed(tmp_path, autostart=True)
    try:
        assert h.state() == 'active'
        h.matched()
        assert np.any(h.send() != 0.0)
    finally:
        h.close()


def test_configure_gives_inactive_and_zero_wrench(managed):
    """Inactive: each odom is answered with a zero wrench of its stamp; no telemetry, no W."""
    h = managed
    _configured(h)
    assert h.state() == 'inactive'
    assert h.available() == {'activate', 'cleanup', 'shutdown'}
    for _ in range(5):
        assert np.all(h.send() == 0.0)
    assert [t for t, _ in h.wrenches] == [k * 10**7 for k in range(5)]
    h.settle()
    assert h.telemetry == []
    assert np.all(h.ctrl.controller.W == 0.0)
    assert h.ctrl.counts['inactive_answers'] == 5 and h.ctrl.counts['steps'] == 0
    report, values = h.diag()
    assert values['lifecycle'] == 'inactive' and 'zero wrench' in report.message


def test_activate_deactivate_keeps_weights_and_reactivation_resumes(managed):
    """Active computes and adapts; inactive gives zero and freezes W; reactivation resumes."""
    h = managed
    _configured(h)
    assert h.change(Transition.TRANSITION_ACTIVATE)
    assert h.state() == 'active'
    for _ in range(5):
        assert np.any(h.send() != 0.0)
    assert h.spin_until(lambda: len(h.telemetry) == 5)
    W1 = h.saved()
    assert np.linalg.norm(W1) > 0.0
    assert h.change(Transition.TRANSITION_DEACTIVATE)
    assert h.state() == 'inactive'
    n_tele = len(h.telemetry)
    for _ in range(5):                      # odometry goes on while inactive
        assert np.all(h.send() == 0.0)
    h.settle()
    assert len(h.telemetry) == n_tele       # no law output, no telemetry
    assert np.array_equal(h.saved(), W1)    # adaptation frozen, weights kept
    assert h.diag()[1]['lifecycle'] == 'inactive'
    assert h.change(Transition.TRANSITION_ACTIVATE)
    tau = h.send()
    # The first step after reactivation is the law with the kept weights (no adaptation across
    # the pause), not the one of zero weights.
    cfg = config_from_params(h.ctrl.p)
    kept, fresh = make_controller(cfg), make_controller(cfg)
    kept.set_weights(W1)
    expected = kept.update(None, ETA, NU, np.zeros(6), *DESIRED).tau
    assert np.allclose(tau, expected, rtol=1e-9, atol=1e-9)
    assert not np.allclose(tau, fresh.update(None, ETA, NU, np.zeros(6), *DESIRED).tau)
    assert h.spin_until(lambda: len(h.telemetry) == n_tele + 1)
    first = h.telemetry[-1]
    assert np.allclose(first[1:7], np.linalg.norm(W1, axis=0)) and first[8] == 0.0
    h.send()
    assert h.spin_until(lambda: len(h.telemetry) == n_tele + 2)
    assert h.telemetry[-1][8] == 1.0        # adapting again from the next step
    assert not np.array_equal(h.ctrl.controller.W, W1)


def test_deactivate_answers_a_waiting_tick_with_zero(managed):
    """Lock-step: odom of a tick in, accel and trajectory not yet: deactivation answers zero."""
    h = managed
    _configured(h)
    assert h.change(Transition.TRANSITION_ACTIVATE)
    h.send()
    odom = Odometry()
    arrays_to_odom(odom, 0.01, ETA, NU, 'map_ned')
    h.pub_odom.publish(odom)
    assert h.spin_until(lambda: h.ctrl.loop.odom is not None)
    n = len(h.wrenches)
    assert h.change(Transition.TRANSITION_DEACTIVATE)
    assert h.spin_until(lambda: len(h.wrenches) > n)
    assert h.wrenches[-1][0] == 10**7 and np.all(h.wrenches[-1][1] == 0.0)


def test_realtime_deactivate_zeroes_at_once(tmp_path):
    """Real time: the plant holds the latest wrench, so deactivation sends zero at once."""
    h = Managed(tmp_path, mode='realtime')
    try:
        _configured(h)
        assert h.change(Transition.TRANSITION_ACTIVATE)
        assert np.any(h.send() != 0.0)
        n = len(h.wrenches)
        assert h.change(Transition.TRANSITION_DEACTIVATE)
        assert h.spin_until(lambda: len(h.wrenches) > n)
        assert np.all(h.wrenches[-1][1] == 0.0)
        assert np.all(h.send() == 0.0)
    finally:
        h.close()


def test_cleanup_and_shutdown(managed):
    """Cleanup removes subscriptions and publishers and clears W; shutdown finalizes."""
    h = managed
    _configured(h)
    assert h.change(Transition.TRANSITION_ACTIVATE)
    for _ in range(3):
        h.send()
    assert h.change(Transition.TRANSITION_DEACTIVATE)
    assert h.change(Transition.TRANSITION_CLEANUP)
    assert h.state() == 'unconfigured'
    assert h.spin_until(lambda: h.pub_odom.get_subscription_count() == 0
                        and h.node.count_publishers('wrench') == 0)
    assert h.ctrl.out.wrench is None and h.ctrl._io == []
    assert np.all(h.ctrl.controller.W == 0.0)
    _configured(h)                          # and it configures again
    assert h.change(Transition.TRANSITION_ACTIVATE)
    assert np.any(h.send(t=0.0) != 0.0)
    assert h.change(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert h.state() == 'finalized'
    assert h.spin_until(lambda: h.pub_odom.get_subscription_count() == 0)
    assert h.available() == set()
    assert h.diag()[1]['lifecycle'] == 'finalized'


def test_invalid_transition_refused(managed):
    """A transition the state lacks is refused; the node stays in its state and answers."""
    h = managed
    assert not h.change(Transition.TRANSITION_ACTIVATE)
    assert not h.change(Transition.TRANSITION_CLEANUP)
    assert not h.change(label='fly')
    assert not h.change(200)
    assert h.state() == 'unconfigured'
    _configured(h)
    assert not h.change(Transition.TRANSITION_CONFIGURE)
    assert h.state() == 'inactive'
    assert np.all(h.send() == 0.0)


def test_configure_fails_cleanly_on_a_bad_weight_file(tmp_path):
    """Configure validates: a missing warm-start file is refused and it stays unconfigured."""
    h = Managed(tmp_path, load_weights_on_start=True)
    try:
        assert not h.change(Transition.TRANSITION_CONFIGURE)
        assert h.state() == 'unconfigured'
        h.settle()
        assert h.node.count_publishers('wrench') == 0 and h.ctrl._io == []
        with pytest.raises(ValueError, match='w.npz'):
            ControllerNode(node_name='autostarted', context=h.context, parameter_overrides=[
                Parameter('load_weights_on_start', value=True),
                Parameter('weights_file', value=h.weights_file)])
    finally:
        h.close()


def test_lockstep_plant_runs_on_zero_wrench_while_inactive():
    """The loop: the plant waits for the configured controller, steps on zeros, then on the law."""
    run = LockstepRun(load_scenario('paper'), duration=0.3,
                      extra={'controller': {'autostart': False}})
    wrenches = []
    probe = Node('probe', context=run.context)
    probe.create_subscription(WrenchStamped, 'wrench',
                              lambda m: wrenches.append(m.wrench.force.x), LOOP_QOS)
    run.add_node(probe)
    try:
        for _ in range(50):
            run.executor.spin_once(timeout_sec=0.01)
        assert run.plant.k == 0 and not wrenches     # unconfigured: no odom subscription yet
        assert run.controller.trigger_configure() == TransitionCallbackReturn.SUCCESS
        deadline = time.monotonic() + 30.0
        while run.plant.k < 100 and time.monotonic() < deadline:
            run.executor.spin_once(timeout_sec=0.01)
        assert run.plant.k >= 100
        assert run.controller.trigger_activate() == TransitionCallbackReturn.SUCCESS
        n_inactive = run.controller.counts['inactive_answers']
        assert n_inactive >= 100
        assert run.spin(timeout=60.0)
        assert run.plant.counts['timeouts'] == 0    # never left waiting
        deadline = time.monotonic() + 10.0
        while len(wrenches) < run.plant.n_steps and time.monotonic() < deadline:
            run.executor.spin_once(timeout_sec=0.01)
        assert len(wrenches) == run.plant.n_steps
        assert wrenches[:n_inactive] == [0.0] * n_inactive
        assert run.controller.counts['steps'] == run.plant.n_steps - n_inactive
        assert any(f != 0.0 for f in wrenches[n_inactive:])
    finally:
        run.close()


def test_recorder_wildcard_leaves_out_transition_events(tmp_path):
    """controller/* records the telemetry, not the autostart's racy transition_event."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    rec = ctrl = None
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[
            Parameter('bag_path', value=str(tmp_path / 'bag'))])
        ctrl = ControllerNode(context=ctx)
        ex = make_executor(ctx, 'single')
        ex.add_node(rec)
        ex.add_node(ctrl)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (
                '/controller/weights' in rec.subscribed()
                and '/controller/transition_event' in dict(rec.get_topic_names_and_types())):
            ex.spin_once(timeout_sec=0.01)
        for _ in range(100):                    # a few more discovery rounds
            ex.spin_once(timeout_sec=0.01)
        assert '/controller/weights' in rec.subscribed()
        assert '/controller/transition_event' not in rec.subscribed()
        ex.shutdown()
    finally:
        if rec is not None:
            rec.close_bag()
        for n in (rec, ctrl):
            if n is not None:
                n.destroy_node()
        rclpy.shutdown(context=ctx)


def _stop(proc: subprocess.Popen) -> int:
    """SIGINT to the process group, wait, SIGKILL only at the end."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            return proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            return proc.wait()
    return proc.returncode


@pytest.mark.parametrize('last', ['cleanup', 'shutdown'])
def test_process_transitions_leave_no_traceback(tmp_path, ros_env, last):
    """The installed node, driven to unconfigured or finalized and stopped, exits 0, quietly."""
    log = tmp_path / 'controller.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen(
            [str(BIN / 'controller_node'), '--ros-args', '-p', 'autostart:=false'],
            env=ros_env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('lifecycle_tester', context=ctx)
    ex = make_executor(ctx, 'single')
    ex.add_node(node)
    try:
        change = node.create_client(ChangeState, 'controller/change_state')
        get = node.create_client(GetState, 'controller/get_state')

        def call(client, req, attempts=1):
            # The first request of a client can be lost while discovery still matches the
            # reply path; the first calls below are idempotent and repeated until answered.
            for _ in range(attempts):
                future = client.call_async(req)
                deadline = time.monotonic() + 5.0
                while not future.done() and time.monotonic() < deadline:
                    ex.spin_once(timeout_sec=0.05)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
            raise AssertionError(f'no answer from {client.srv_name}:\n{log.read_text()}')

        # Generous: discovery on a machine that runs other tests can take long.
        deadline = time.monotonic() + 60.0
        while not (change.service_is_ready() and get.service_is_ready()):
            assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
            ex.spin_once(timeout_sec=0.1)

        def to(tid, attempts=1):
            req = ChangeState.Request(transition=Transition(id=tid))
            return call(change, req, attempts).success

        assert call(get, GetState.Request(), 4).current_state.label == 'unconfigured'
        assert not to(Transition.TRANSITION_ACTIVATE, 4)       # refused, the node goes on
        for tid in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE,
                    Transition.TRANSITION_DEACTIVATE):
            assert to(tid), log.read_text()
        if last == 'cleanup':
            assert to(Transition.TRANSITION_CLEANUP)
            expected = State.PRIMARY_STATE_UNCONFIGURED
        else:
            assert to(Transition.TRANSITION_INACTIVE_SHUTDOWN)
            expected = State.PRIMARY_STATE_FINALIZED
        assert call(get, GetState.Request()).current_state.id == expected
    finally:
        rc = _stop(proc)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    text = log.read_text()
    assert rc == 0, text
    assert 'Traceback' not in text and 'Exception' not in text, text
