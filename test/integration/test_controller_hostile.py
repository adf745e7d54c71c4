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
Hostile input to the controller node: nothing a peer sends can end it or ruin the weights.

Each test feeds the node over DDS in one process (the single-threaded executor of the
``Harness``: an exception escaping a callback would end ``spin_once`` and the test).
"""

import math
import struct
import threading
import time

from auv_nn_control.core import stepper
from auv_nn_control.ros import controller_node
from auv_nn_control.ros.conversions import fill_accel, fill_trajectory
from auv_nn_control.ros.demo import LockstepRun
from auv_nn_control.ros.interfaces import LOOP_QOS
from auv_nn_control.sim.scenario import load_scenario
from auv_sim.kinematics import euler_to_quat
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import AccelStamped
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header
from test_controller_node import _raw_odom, Harness
from trajectory_msgs.msg import MultiDOFJointTrajectory


@pytest.fixture
def harness(tmp_path):
    h = Harness(tmp_path)
    yield h
    h.close()


def _settle(h, n=20):
    for _ in range(n):
        h.ex.spin_once(timeout_sec=0.01)


def _status(h):
    report = h.ctrl.diagnostics.publish().status[0]
    return report.level, report.message, {kv.key: kv.value for kv in report.values}


def _mutations(raw: bytes, rng):
    """Yield malformed variants of one CDR message."""
    yield bytes(rng.integers(0, 256, size=len(raw), dtype=np.uint8))   # random bytes
    yield raw[:len(raw) // 2]                                           # truncated
    yield raw[:3]
    yield b''
    # the first string (the frame id, after the stamp) claims 0x7FFFFFF0 bytes
    yield raw[:12] + struct.pack('<I', 0x7FFFFFF0) + raw[16:]
    flipped = bytearray(raw)
    for i in rng.integers(4, len(raw), size=8):
        flipped[i] ^= 0xFF
    yield bytes(flipped)


def test_malformed_cdr_on_every_input_is_counted_and_the_node_lives(harness):
    """Random, truncated and oversized-string CDR on odom, accel, trajectory, /clock."""
    h = harness
    h.send()
    h.send()
    rng = np.random.default_rng(1)
    t = h.k * 0.01
    odom = _raw_odom(h, t)
    accel = fill_accel(AccelStamped(), t, np.zeros(6))
    traj = fill_trajectory(MultiDOFJointTrajectory(), t, np.zeros(6), np.zeros(6), np.zeros(6))
    clock = Clock()
    clock.clock.sec = 5
    dropout = Header(frame_id='base_link_frd')
    pubs = {'odom': (h.pub_odom, odom), 'accel': (h.pub_accel, accel),
            'trajectory': (h.pub_traj, traj),
            '/clock': (h.node.create_publisher(Clock, '/clock', LOOP_QOS), clock),
            'sensor_dropout': (h.node.create_publisher(Header, 'sensor_dropout', LOOP_QOS),
                               dropout)}
    assert h.spin_until(lambda: all(pubs[n][0].get_subscription_count() > 0
                                    for n in ('odom', 'accel', 'trajectory')))
    sent = 0
    for topic, (pub, msg) in pubs.items():
        for data in _mutations(serialize_message(msg), rng):
            try:
                pub.publish(data)
            except Exception:   # the middleware refuses to send some (fewer than 4 bytes)
                continue
            sent += 1
            h.ex.spin_once(timeout_sec=0.01)
    _settle(h, 50)
    assert sent >= 20
    c = h.ctrl.counts
    handled = c['callback_errors'] + c['rejected_nonfinite'] + c['rejected_frame']
    assert c['callback_errors'] >= 10, c
    assert handled >= 20, c
    level, message, values = _status(h)
    assert level == DiagnosticStatus.WARN and int(values['callback_errors']) >= 10
    assert values['last_error']
    # the node goes on with good data
    tau = h.send()
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(h.ctrl.controller.W))


@pytest.mark.parametrize('where', ['odom', 'trajectory'])
def test_pitch_of_90_degrees_is_rejected_not_fatal(harness, where):
    """Pitch pi/2 in odom or trajectory: rejected as implausible, counted, the node lives."""
    h = harness
    h.send()
    h.send()
    t = h.k * 0.01
    q = euler_to_quat(0.0, math.pi / 2, 0.0)
    odom = _raw_odom(h, t)
    traj = fill_trajectory(MultiDOFJointTrajectory(), t, np.zeros(6),
                           np.array([2.5, 0, 0, 0, 0, 0.0]), np.zeros(6))
    target = odom.pose.pose.orientation if where == 'odom' else \
        traj.points[0].transforms[0].rotation
    target.x, target.y, target.z, target.w = (float(v) for v in q)
    n = len(h.wrenches)
    h.pub_traj.publish(traj)
    h.pub_accel.publish(fill_accel(AccelStamped(), t, np.zeros(6)))
    h.pub_odom.publish(odom)
    assert h.spin_until(lambda: h.ctrl.counts['rejected_implausible'] == 1, timeout=3.0)
    _settle(h)
    assert len(h.wrenches) == n
    assert 'pitch' in h.ctrl.loop.last_reject
    h.k += 1
    assert np.all(np.isfinite(h.send()))


def test_one_outlier_cannot_blow_up_the_weights(harness):
    """One odom with u = r = 5e4 (under input_limit) is outside the envelope: W unchanged."""
    h = harness
    for _ in range(5):
        h.send()
    W = h.ctrl.controller.W.copy()
    before = h.ctrl.counts['rejected_implausible']
    h.send(nu=np.array([5e4, 0, 0, 0, 0, 5e4]), wait=False)
    assert h.spin_until(lambda: h.ctrl.counts['rejected_implausible'] == before + 1, 3.0)
    assert 'envelope' in h.ctrl.loop.last_reject
    h.send()
    assert np.linalg.norm(h.ctrl.controller.W) < 2.0 * np.linalg.norm(W) + 1.0


def test_weights_are_bounded_by_default_even_inside_a_wide_envelope(tmp_path):
    """The default projection bound is shown as a parameter and holds ||W||_F."""
    h = Harness(tmp_path, **{'envelope.speed_max': 9e4, 'envelope.rate_max': 9e4})
    try:
        w_max = h.ctrl.get_parameter('adaptation.w_max').value
        assert w_max == pytest.approx(2000.0)
        h.send()
        h.send()
        h.send(nu=np.array([5e4, 0, 0, 0, 0, 5e4]))
        h.send(nu=np.array([5e4, 0, 0, 0, 0, 5e4]))
        assert np.linalg.norm(h.ctrl.controller.W) <= w_max * (1 + 1e-12)
        level, message, values = _status(h)
        assert float(values['w_max']) == pytest.approx(w_max)
    finally:
        h.close()


def test_realtime_stale_trajectory_is_not_adapted_on(tmp_path):
    """Real time: odom goes on, the trajectory stopped 0.5 s (odom time) ago: no adaptation."""
    h = Harness(tmp_path, mode='realtime')
    try:
        h.send(t=0.0)
        accel = AccelStamped()
        for k in range(1, 101):
            t = 0.01 * k
            h.pub_accel.publish(fill_accel(accel, t, np.zeros(6)))
            h.pub_odom.publish(_raw_odom(h, t, x=3.0))
            n = h.ctrl.counts['steps']
            assert h.spin_until(lambda: h.ctrl.counts['steps'] > n, timeout=3.0)
            if k == 40:
                W_fresh = h.ctrl.controller.W.copy()
            if k == 55:
                W_stale = h.ctrl.controller.W.copy()
        assert not np.array_equal(W_fresh, np.zeros_like(W_fresh))   # it did adapt at first
        assert np.array_equal(h.ctrl.controller.W, W_stale)          # and not on a stale one
        assert h.ctrl.counts['skipped_adaptation'] >= 40
    finally:
        h.close()


def _odom_stamped(h, sec, nanosec):
    odom = _raw_odom(h, 0.0)
    odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nanosec
    return odom


def _send_stamp(h, sec, nanosec):
    t = sec + nanosec * 1e-9
    traj = fill_trajectory(MultiDOFJointTrajectory(), t, np.zeros(6),
                           np.array([2.5, 0, 0, 0, 0, 0.0]), np.zeros(6))
    accel = fill_accel(AccelStamped(), t, np.zeros(6))
    for m in (traj, accel):
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
    h.pub_traj.publish(traj)
    h.pub_accel.publish(accel)
    h.pub_odom.publish(_odom_stamped(h, sec, nanosec))


@pytest.mark.parametrize('sec, nanosec, key', [
    (1 + 3 * 3600, 20_000_000, 'rejected_time_jump'),   # 3 h ahead
    (1, 4_000_000_000, 'rejected_nonfinite'),           # nanosec >= 1e9: malformed
])
def test_one_stamp_far_ahead_never_locks_the_controller_out(harness, sec, nanosec, key):
    """A message stamped 3 h ahead or with nanosec = 4e9 is rejected; later stamps go on."""
    h = harness
    h.send(t=1.0)
    h.send(t=1.01)
    _send_stamp(h, sec, nanosec)
    _settle(h, 30)
    steps = h.ctrl.counts['steps']
    for k in range(5):
        h.send(t=1.03 + 0.01 * k)   # each waits for its wrench: no lock-out
    assert h.spin_until(lambda: h.ctrl.counts['steps'] == steps + 5, timeout=3.0)
    assert h.ctrl.counts.get(key, 0) >= 1, h.ctrl.counts


def test_time_base_reset_is_an_error_not_a_lock_out(harness):
    """Stamps that restart from 0 (a restarted simulation): after three, a reset with ERROR."""
    h = harness
    for k in range(3):
        h.send(t=20.0 + 0.01 * k)
    steps = h.ctrl.counts['steps']
    for k in range(3):
        h.send(t=0.01 * k, wait=False)
    assert h.spin_until(lambda: h.ctrl.counts['steps'] == steps + 1, timeout=3.0)
    assert h.ctrl.counts.get('time_resets') == 1
    level, message, values = _status(h)
    assert level == DiagnosticStatus.ERROR and 'time-base reset' in message
    for k in range(3, 6):
        h.send(t=0.01 * k)
    assert h.spin_until(lambda: h.ctrl.counts['steps'] == steps + 4, timeout=3.0)


def test_rejected_inputs_warn_for_a_recent_window_only(harness, monkeypatch):
    """One rejected input gives WARN; once the window has passed the node reports OK again."""
    h = harness
    h.send()
    h.send(frame='odom', wait=False)
    assert h.spin_until(lambda: h.ctrl.counts['rejected_frame'] == 1, timeout=3.0)
    h.send()
    level, message, values = _status(h)
    assert level == DiagnosticStatus.WARN, message

    class LaterClock:
        """time as the node sees it, one minute later."""

        def __getattr__(self, name):
            return getattr(time, name)

        @staticmethod
        def monotonic():
            return time.monotonic() + 60.0

    monkeypatch.setattr(controller_node, 'time', LaterClock())
    monkeypatch.setattr(stepper, 'time', LaterClock())
    h.send()
    level, message, values = _status(h)
    assert level == DiagnosticStatus.OK, message
    assert values['rejected_frame'] == '1'      # the lifetime total stays


def _lockstep_bag(bag, delay_ticks=(), delay=0.06):
    """Run 1 s of the paper scenario at 100 Hz in lock-step with a bag; delay some ticks."""
    sc = load_scenario('paper')
    r = LockstepRun(sc, kind='lpnn', dt=0.01, duration=1.0, bag=str(bag),
                    extra={'plant': {'lockstep_timeout': 30.0}})
    timers = []
    if delay_ticks:
        publish = r.trajectory.publish_at

        def late(t_ns):
            if t_ns // 10_000_000 in delay_ticks:
                # Published from another thread while the executor spins on: the controller
                # holds odom and accel of the tick, and wall-clock timers run meanwhile.
                timer = threading.Timer(delay, publish, args=(t_ns,))
                timers.append(timer)
                timer.start()
            else:
                publish(t_ns)
        r.trajectory.publish_at = late
    try:
        assert r.spin(timeout=120.0), f'stalled at step {r.plant.k}'
        counts = dict(r.plant.counts)
        ctrl = dict(r.controller.counts)
    finally:
        for timer in timers:
            timer.join()
        r.close()
    return _raw_messages(bag), counts, ctrl


def _raw_messages(bag):
    """Return topic -> list of (log time, CDR bytes) of every .mcap of a bag."""
    from mcap.reader import make_reader
    out = {}
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as f:
            for _, channel, message in make_reader(f).iter_messages():
                out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def test_lockstep_bag_does_not_depend_on_wall_clock_delays(tmp_path):
    """A trajectory 60 ms late (3x dropout_grace) at ten ticks: the same bag, bit for bit."""
    ref, ref_counts, _ = _lockstep_bag(tmp_path / 'ref')
    got, counts, ctrl = _lockstep_bag(tmp_path / 'late', delay_ticks=set(range(5, 100, 10)))
    assert ref_counts['rejected_stale'] == counts['rejected_stale'] == 0
    assert ctrl['dropout_answers'] == 0
    assert len(ref['/wrench']) == 100
    topics = sorted(set(ref) | set(got))
    assert '/odom' in topics and '/controller/weights' in topics
    for topic in topics:
        if topic == '/diagnostics':      # wall-clock health reports differ by nature
            continue
        a, b = ref.get(topic, []), got.get(topic, [])
        assert len(a) == len(b), (topic, len(a), len(b))
        # the messages in log-time (header stamp) order, byte for byte
        assert [m for _, m in sorted(a)] == [m for _, m in sorted(b)], topic


def test_lockstep_late_inputs_are_reported_without_clock():
    """Lock-step, no /clock: a tick whose trajectory is late is reported, then answered."""
    import rclpy
    from auv_nn_control.ros.controller_node import ControllerNode
    from auv_nn_control.ros.conversions import arrays_to_odom
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ctrl = ControllerNode(context=ctx, parameter_overrides=[
        Parameter('dropout_grace', value=0.02)])
    z = np.zeros(6)

    def send(t, topics):
        msgs = {'odom': arrays_to_odom(Odometry(), t, z, z),
                'accel': fill_accel(AccelStamped(), t, z),
                'trajectory': fill_trajectory(MultiDOFJointTrajectory(), t, z, z, z)}
        for name in topics:
            ctrl.callbacks[name](serialize_message(msgs[name]))

    try:
        assert '/clock' not in ctrl.callbacks
        send(0.0, ('odom', 'accel', 'trajectory'))
        assert ctrl.counts['steps'] == 1
        send(0.01, ('odom', 'accel'))           # the trajectory of t = 10 ms is late
        ctrl._check_tick()
        assert ctrl.loop.tick[0] == 10_000_000 and ctrl.loop.waiting is None
        time.sleep(0.05)
        ctrl._check_tick()
        assert ctrl.loop.waiting is not None and ctrl.loop.waiting[0] == 10_000_000
        send(0.01, ('trajectory',))
        assert ctrl.counts['steps'] == 2
        ctrl._check_tick()
        assert ctrl.loop.tick is None
    finally:
        ctrl.destroy_node()
        rclpy.shutdown(context=ctx)
