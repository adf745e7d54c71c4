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
Integration tests of bag replay, open-loop re-evaluation and the repair of a killed recorder.

One lock-step run of the paper scenario (lpnn, 100 Hz, 1.5 s) is recorded with its controller
telemetry. It is re-evaluated with the recorded parameters (the wrench and the telemetry must
come out bit for bit), replayed by the ``replay_node`` process at rate 1 and in-process at
rate 2 (count, order and timing checked), and a ``recorder_node`` process is killed with
SIGKILL in the middle of a 1 kHz stream and its bag repaired.

Timing tolerance of the replay, stated here: 95 % of the intervals between successive messages
of a topic, and of the messages' times since the first, are within 20 ms of the recorded ones
divided by the rate (the stream is 100 Hz, so 20 ms is two periods; the measured errors are
~1 ms), and none is off by more than 250 ms (a scheduling stall of the 2-core test machine;
the replay catches up after one). In-process at rate 2 the same bounds apply to the replay's
own send times against its schedule (mean and maximum lateness), because a probe in the same
process measures the shared executor's queue.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from auv_nn_control import cli
from auv_nn_control.bags.reading import bag_topics, BagError, default_typestore, iter_raw, read_bag
from auv_nn_control.bags.repair import repair_bag
from auv_nn_control.bench.ros.latency import stamp_of
from auv_nn_control.bench.ros.procs import stop
from auv_nn_control.ros.conversions import decode_odom, odom_codec, odom_to_arrays
from auv_nn_control.ros.demo import LockstepRun, node_parameters
from auv_nn_control.ros.interfaces import TELEMETRY_TOPICS
from auv_nn_control.ros.reeval import controller_values, reeval_bag
from auv_nn_control.ros.replay_node import import_message, ReplayNode, spin_replay
from auv_nn_control.sim.scenario import load_scenario
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
PARAMS = ROOT / 'config' / 'params' / 'paper.yaml'
DT, DURATION, STEPS = 0.01, 1.5, 150
TOLERANCE = 0.020          # s, for 95 % of the messages, see the module docstring
STALL = 0.250              # s, for every message
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Record a lock-step run of the paper scenario, with the controller telemetry."""
    bag = tmp_path_factory.mktemp('replay') / 'lockstep'
    topics = ['odom', 'accel', 'wrench', 'trajectory', '/clock', *TELEMETRY_TOPICS]
    types = [f'{name}={msgtype}' for name, msgtype in TELEMETRY_TOPICS.items()]
    run = LockstepRun(load_scenario('paper'), kind='lpnn', dt=DT, duration=DURATION,
                      bag=str(bag), extra={'recorder': {'topics': topics, 'topic_types': types}})
    try:
        assert run.spin(timeout=60.0)
        # The telemetry of the last step follows its wrench: let the recorder take it too.
        deadline = time.monotonic() + 5.0
        while run.recorder.message_count < 12 * STEPS and time.monotonic() < deadline:
            run.executor.spin_once(timeout_sec=0.01)
    finally:
        run.close()
    return bag


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


class Probe:
    """A node that stores (receipt time, topic, stamp, bytes) of raw subscriptions."""

    def __init__(self, ctx, topics):
        self.node = rclpy.create_node('probe', context=ctx)
        self.received = []
        for name, cls in topics.items():
            self.node.create_subscription(
                cls, name, lambda data, n=name: self.received.append(
                    (time.monotonic(), n, stamp_of(data), data)), QOS, raw=True)

    def of(self, topic):
        return [r for r in self.received if r[1] == topic]


def check_timing(rows, rate: float) -> float:
    """Assert order and timing of one topic's receipts against its stamps; return max error."""
    wall = np.array([r[0] for r in rows])
    bag_t = np.array([r[2] for r in rows], dtype=np.int64)
    assert np.all(np.diff(bag_t) > 0), 'messages out of order'
    expected = (bag_t - bag_t[0]) * 1e-9 / rate
    drift = np.abs((wall - wall[0]) - expected)
    intervals = np.abs(np.diff(wall) - np.diff(expected))
    for name, err in (('drift', drift), ('interval error', intervals)):
        p95 = float(np.percentile(err, 95))
        assert p95 < TOLERANCE, f'{name}: 95th percentile {p95 * 1e3:.1f} ms'
        assert err.max() < STALL, f'{name}: max {err.max() * 1e3:.1f} ms'
    return float(max(np.percentile(drift, 95), np.percentile(intervals, 95)))


def _canonical(bag) -> dict:
    """
    Return topic -> [(log time, CDR bytes re-serialized by rosbags)] of a bag.

    The loop's raw codecs copy a template whose CDR padding bytes are whatever rclpy's
    serializer left there, so equal messages of two processes may differ in padding. rosbags
    writes zero padding: equal canonical bytes mean every field is equal bit for bit.
    """
    store = default_typestore()
    types = {name: msgtype for name, (msgtype, _) in bag_topics(bag).items()}
    out = {}
    for topic, t_ns, data in iter_raw(bag):
        msg = store.deserialize_cdr(data, types[topic])
        out.setdefault(topic, []).append((t_ns, store.serialize_cdr(msg, types[topic])))
    return out


# --------------------------------------------------------------------------------------------
# Open-loop re-evaluation
# --------------------------------------------------------------------------------------------

def test_recorded_bag_has_the_loop_and_telemetry(recorded):
    topics = bag_topics(recorded)
    for name in ['/odom', '/accel', '/wrench', '/trajectory',
                 *('/' + t for t in TELEMETRY_TOPICS)]:
        assert topics[name][1] == STEPS, (name, topics[name])


def test_reeval_reproduces_telemetry_at_100_hz_of_a_1_khz_run(tmp_path):
    """The node and the re-evaluation publish telemetry on the same steps (every 10th here)."""
    from auv_nn_control.ros.demo import run_lockstep
    sc = load_scenario('paper')
    src = tmp_path / 'src'
    run_lockstep(sc, kind='lpnn', dt=0.001, duration=0.1, bag=str(src))
    params = node_parameters(sc, 'lpnn', 0.001, 0.1)['controller']
    res = reeval_bag(str(src), str(tmp_path / 'new'), controller_values(params=params))
    assert res.steps == res.identical == 100
    old, new = _canonical(src), _canonical(tmp_path / 'new')
    for topic in ('/' + t for t in TELEMETRY_TOPICS):
        assert [t for t, _ in old[topic]] == [k * 10_000_000 for k in range(10)], topic
        assert new[topic] == old[topic], f'{topic} differs'


def test_decode_paths_agree(recorded):
    """The raw codec, rclpy + conversions and rosbags + conversions give identical arrays."""
    codec = odom_codec()
    msgs = read_bag(recorded, ['/odom'])['/odom']
    raws = [data for _, _, data in iter_raw(recorded, ['/odom'])]
    assert len(raws) == len(msgs) == STEPS
    for data, (_, rb_msg) in zip(raws, msgs):
        t_ns, eta, nu = decode_odom(codec, data)
        _, eta2, nu2 = odom_to_arrays(deserialize_message(data, Odometry))
        _, eta3, nu3 = odom_to_arrays(rb_msg)
        assert eta.tobytes() == eta2.tobytes() == eta3.tobytes()
        assert nu.tobytes() == nu2.tobytes() == nu3.tobytes()


def test_reeval_reproduces_the_recording_bit_for_bit(recorded, tmp_path):
    params = node_parameters(load_scenario('paper'), 'lpnn', DT, DURATION)['controller']
    res = reeval_bag(str(recorded), str(tmp_path / 'new'), controller_values(params=params))
    assert res.steps == STEPS and res.compared == STEPS and res.identical == STEPS
    assert np.all(res.max_dtau == 0.0)
    old, new = _canonical(recorded), _canonical(tmp_path / 'new')
    for topic in ['/wrench', '/odom', '/accel', '/trajectory',
                  *('/' + t for t in TELEMETRY_TOPICS)]:
        assert len(new[topic]) == STEPS, topic
        assert new[topic] == old[topic], f'{topic} differs'
    assert new['/wrench'][-1][0] == round((STEPS - 1) * DT * 1e9)


def test_reeval_cli_params_file_report_and_changed_gains(recorded, tmp_path, capsys):
    out = tmp_path / 'same'
    assert cli.main(['reeval', str(recorded), '--out', str(out), '--params', str(PARAMS),
                     '--quiet', '--report', str(tmp_path / 'report')]) == 0
    text = capsys.readouterr().out
    assert f'{STEPS} of {STEPS} steps identical' in text, text
    assert (tmp_path / 'report' / 'report.md').is_file()
    k_pd = '[100.0, 0.0, 0.0, 0.0, 300.0, 300.0]'
    assert cli.main(['reeval', str(recorded), '--out', str(tmp_path / 'k'), '--params',
                     str(PARAMS), '--set', f'k_pd={k_pd}', '--set', 'adaptation.alpha=0.5',
                     '--no-report', '--quiet']) == 0
    text = capsys.readouterr().out
    assert f'{STEPS} of {STEPS} steps identical' not in text
    new = read_bag(tmp_path / 'k', ['/wrench'])['/wrench']
    old = read_bag(recorded, ['/wrench'])['/wrench']
    d = [abs(a.wrench.force.x - b.wrench.force.x) for (_, a), (_, b) in zip(new, old)]
    assert len(d) == STEPS and max(d) > 1.0
    # The open loop keeps the recorded errors.
    e_new = read_bag(tmp_path / 'k', ['/controller/error'])['/controller/error']
    e_old = read_bag(recorded, ['/controller/error'])['/controller/error']
    assert [m.twist.linear.x for _, m in e_new] == [m.twist.linear.x for _, m in e_old]


@pytest.mark.parametrize('args, words', [
    (['--set', 'k_pd=[1.0, 2.0]'], 'k_pd: must have exactly 6 entries'),
    (['--set', 'nonsense=1.0'], "unknown controller parameter 'nonsense'"),
    (['--set', 'adaptation.alpha=-1.0'], 'adaptation.alpha: must be >= 0'),
    (['--params', 'missing.yaml'], 'missing.yaml: cannot read params file'),
])
def test_reeval_bad_options_one_line(recorded, tmp_path, capsys, args, words):
    assert cli.main(['reeval', str(recorded), '--out', str(tmp_path / 'x'), '--no-report',
                     '--quiet', *args]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and '\n' not in err, err
    assert not (tmp_path / 'x').exists()


# --------------------------------------------------------------------------------------------
# Replay
# --------------------------------------------------------------------------------------------

def test_replay_node_process_rate_1(recorded, context, ros_env):
    """The console script replays every message in order at the recorded timing, then exits."""
    probe = Probe(context, {'/odom': Odometry, '/wrench': WrenchStamped, '/clock': Clock})
    ex = EventsExecutor(context=context)
    ex.add_node(probe.node)
    proc = subprocess.Popen(
        [str(BIN / 'replay_node'), '--ros-args', '-p', f'bag_path:={recorded}',
         '-p', 'topics:=[odom, wrench, /clock]', '-p', 'wait_for_subscribers:=1',
         '-p', 'delay:=0.3'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while proc.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.001)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        assert stop(proc) == 0, proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        ex.shutdown()
        probe.node.destroy_node()
    errors = []
    for topic in ('/odom', '/wrench', '/clock'):
        rows = probe.of(topic)
        assert len(rows) == STEPS, (topic, len(rows))
        assert [r[2] for r in rows] == [round(k * DT * 1e9) for k in range(STEPS)]
        errors.append(check_timing(rows, 1.0))
    old = [data for _, _, data in iter_raw(recorded, ['/wrench'])]
    assert [r[3] for r in probe.of('/wrench')] == old, 'bytes differ from the recording'
    print(f'replay rate 1: p95 timing error {max(errors) * 1e3:.2f} ms')


def _replay_in_process(ctx, probe, timeout: float = 20.0, **params) -> ReplayNode:
    params.setdefault('wait_for_subscribers', 1)
    params.setdefault('delay', 0.2)
    node = ReplayNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])
    ex = EventsExecutor(context=ctx)
    ex.add_node(probe.node)
    ex.add_node(node)
    try:
        finished = spin_replay(node, ex, timeout=timeout)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.node.destroy_node()
    node.finished = finished
    return node


def test_replay_in_process_rate_2(recorded, context):
    """All 12 topics at rate 2: every message arrives in order, sent at half the recorded times."""
    topics = bag_topics(recorded)
    probe = Probe(context, {name: import_message(t) for name, (t, _) in topics.items()})
    node = _replay_in_process(context, probe, bag_path=str(recorded), rate=2.0)
    assert node.finished and node.stats.count == 12 * STEPS
    for name in topics:
        assert len(probe.of(name)) == STEPS, name
    for name in topics:
        if name != '/controller/weights':               # Float64MultiArray has no stamp
            stamps = [r[2] for r in probe.of(name)]
            assert stamps == sorted(stamps), f'{name}: out of order'
    # The probe shares this process's executor with the replay, so its receipt times measure
    # the executor's queue, not the replay; the timing is judged from the replay's own send
    # times against its schedule (the rate-1 test above measures receipts in another process).
    assert node.stats.late_mean < TOLERANCE, f'mean lateness {node.stats.late_mean * 1e3:.1f} ms'
    assert node.stats.late_max < STALL, f'max lateness {node.stats.late_max * 1e3:.1f} ms'
    print(f'replay rate 2: lateness mean {node.stats.late_mean * 1e3:.2f} ms, '
          f'max {node.stats.late_max * 1e3:.2f} ms')


def test_replay_topics_start_offset_and_clock(recorded, context):
    probe = Probe(context, {'/odom': Odometry, '/wrench': WrenchStamped, '/clock': Clock})
    node = _replay_in_process(context, probe, bag_path=str(recorded), rate=4.0,
                              topics=['odom'], start_offset=1.0, publish_clock=True)
    assert node.finished
    odom = probe.of('/odom')
    stamps = [round(k * DT * 1e9) for k in range(100, STEPS)]
    assert [r[2] for r in odom] == stamps
    assert probe.of('/wrench') == []
    assert [r[2] for r in probe.of('/clock')] == stamps      # the replay's own clock
    assert node.stats.published == {'/odom': STEPS - 100}


def test_replay_loop(recorded, context):
    probe = Probe(context, {'/odom': Odometry})
    node = _replay_in_process(context, probe, bag_path=str(recorded), rate=10.0,
                              topics=['/odom'], loop=True, timeout=1.5)
    assert not node.finished and node.stats.loops >= 2
    stamps = [r[2] for r in probe.of('/odom')]
    assert stamps[:STEPS] == stamps[STEPS:2 * STEPS]


@pytest.mark.parametrize('params, words', [
    ({'rate': 0.0}, 'rate: must be a finite factor > 0'),
    ({'start_offset': 99.0}, 'start_offset: 99 s is past the end'),
    ({'topics': ['nope']}, 'parameter topics: not in'),
    ({'bag_path': '/nonexistent/bag'}, '/nonexistent/bag: no such bag'),
    ({'bag_path': ''}, 'bag_path is empty'),
])
def test_replay_bad_parameters(recorded, context, params, words):
    overrides = dict({'bag_path': str(recorded)}, **params)
    with pytest.raises(ValueError, match=words.replace('(', r'\(')):
        ReplayNode(context=context,
                   parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_replay_cli(recorded, tmp_path, capfd):
    # capfd, not capsys: EventsExecutor enables faulthandler, which needs a real stderr.
    assert cli.main(['replay', str(recorded), '--rate', '20', '--topics', 'odom,wrench']) == 0
    assert f'replayed {2 * STEPS} messages on 2 topics' in capfd.readouterr().out
    assert cli.main(['replay', str(tmp_path / 'none')]) == 2
    err = capfd.readouterr().err.strip()
    assert 'none: no such bag directory or file' in err and '\n' not in err


# --------------------------------------------------------------------------------------------
# A recorder killed with SIGKILL
# --------------------------------------------------------------------------------------------

def test_sigkill_recorder_then_repair(context, tmp_path, ros_env, capsys):
    """Stream 3 s at 1 kHz, SIGKILL the recorder, repair: a prefix, at most 1 s lost."""
    bag = tmp_path / 'killed'
    proc = subprocess.Popen(
        [str(BIN / 'recorder_node'), '--ros-args', '-p', f'bag_path:={bag}',
         '-p', 'topics:=[stream]', '-p', 'stamp_source:=header',
         '-p', 'topic_types:=[stream=geometry_msgs/msg/WrenchStamped]'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = rclpy.create_node('source', context=context)
    pub = node.create_publisher(WrenchStamped, 'stream', QOS)
    n = 3000
    try:
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert pub.get_subscription_count() == 1
        msg = WrenchStamped()
        t0 = time.perf_counter()
        for i in range(n):
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1 + i // 1000, (i % 1000) * 10**6
            msg.wrench.force.x = float(i)
            pub.publish(msg)
            while time.perf_counter() < t0 + (i + 1) * 1e-3:
                pass
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        node.destroy_node()
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='metadata.yaml is missing'):
        read_bag(bag)
    assert cli.main(['bag', 'repair', str(bag), '--in-place']) == 0
    report = capsys.readouterr().out
    assert 'the tail was lost' in report, report
    data = read_bag(bag)['/stream']
    got = [m.wrench.force.x for _, m in data]
    assert got == [float(i) for i in range(len(got))], 'not a prefix of the stream'
    assert [t for t, _ in data] == [10**9 + i * 10**6 for i in range(len(got))]
    lost = n - len(got)
    assert 0 <= lost <= 1000, f'{lost} of {n} messages lost'
    assert f'{len(got)} recovered' in report
    print(f'SIGKILL repair: recovered {len(got)} of {n} (lost {lost} ms of the stream)')
    assert (bag / 'killed_0.mcap.broken').is_file()
    assert os.path.getsize(bag / 'killed_0.mcap') > 0
    assert repair_bag(bag).output is None   # now complete: nothing to repair
