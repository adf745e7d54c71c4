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
Latency rows of ``auv-nn bench``: ``controller_node`` against an echo node.

``controller_node`` runs as a separate process in real-time mode, driven at 100 Hz and 1 kHz
by a probe node in this process that publishes odom + accel (and the trajectory once,
zero-order hold) and times odom publish -> wrench receipt with ``time.perf_counter_ns``,
matched by stamp.  The anchor is `EchoNode`, a separate process that answers the same
odom/accel pair with a prepared wrench and computes nothing.  The two targets alternate in
blocks; the row value is the percentile over all samples pooled, the JSON ``values`` hold
the per-block percentiles.  Goal, at both rates: p50 <= `P50_RATIO` times the echo's p50 and
p99 <= the echo's p99 + `P99_MARGIN_US` (pooled values).
"""

import gc
from pathlib import Path
import struct
import sys
import tempfile
import time
from typing import Dict, List, Optional, Sequence, Tuple

from auv_nn_control.bench.ros.procs import (
    child_env, command, domain_ids, ros_env, start, stop, tail)
from auv_nn_control.bench.rows import row
from auv_nn_control.ros.common import make_executor
from auv_nn_control.ros.conversions import (
    accel_codec, encode_odom, encode_trajectory, odom_codec, trajectory_codec, wrench_codec)
from auv_nn_control.ros.interfaces import LOOP_QOS
from geometry_msgs.msg import AccelStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['EchoNode', 'P50_RATIO', 'P99_MARGIN_US', 'bench_latency', 'goal_of', 'stamp_of']

#: Goal: the controller's p50 at most this many times the echo's p50 ...
P50_RATIO = 1.5
#: ... and its p99 at most the echo's p99 plus this, us.
P99_MARGIN_US = 300.0
_STAMP = struct.Struct('<iI')
_NS = {'ctl': '/bench_ctl', 'echo': '/bench_echo'}


def stamp_of(data: bytes) -> int:
    """Return the header stamp (ns) of a little-endian CDR message that starts with one."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


class EchoNode(Node):
    """The latency anchor: answer each odom/accel pair of one stamp with a prepared wrench."""

    def __init__(self, **kwargs):
        super().__init__('bench_echo', **kwargs)
        self._codec = wrench_codec()
        self._zero = [0.0] * 6
        self._odom = self._accel = None
        self.pub = self.create_publisher(WrenchStamped, 'wrench', LOOP_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, LOOP_QOS, raw=True)
        self.create_subscription(AccelStamped, 'accel', self._on_accel, LOOP_QOS, raw=True)
        # Subscribed like the controller's; the zero-order hold needs nothing of it here.
        self.create_subscription(MultiDOFJointTrajectory, 'trajectory', lambda data: None,
                                 LOOP_QOS, raw=True)

    def _on_odom(self, data: bytes) -> None:
        self._odom = stamp_of(data)
        self._answer()

    def _on_accel(self, data: bytes) -> None:
        self._accel = stamp_of(data)
        self._answer()

    def _answer(self) -> None:
        if self._odom is not None and self._odom == self._accel:
            self.pub.publish(self._codec.encode(self._odom, self._zero))
            self._odom = None


class _Probe(Node):
    """Publish odom + accel to each target namespace and time the wrench that answers."""

    def __init__(self, context, targets: Sequence[str]):
        super().__init__('bench_probe', context=context)
        self._odom_c, self._accel_c, self._traj_c = (
            odom_codec(), accel_codec(), trajectory_codec())
        self.eta = np.array([10.0, 2.0, 5.0, 0.01, 0.02, 0.3])
        self.nu = np.array([1.5, 0.05, 0.01, 0.001, 0.002, 0.01])
        self.nu_dot = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.001])
        self.pubs, self.subs = {}, {}
        self.sent: Dict[Tuple[str, int], int] = {}
        self.lat: Dict[str, List[int]] = {ns: [] for ns in targets}
        self.received: Dict[str, int] = dict.fromkeys(targets, 0)
        self.stamp: Dict[str, int] = dict.fromkeys(targets, 1_000_000_000)
        for ns in targets:
            self.pubs[ns] = tuple(self.create_publisher(t, f'{ns}/{name}', LOOP_QOS) for t, name
                                  in ((Odometry, 'odom'), (AccelStamped, 'accel'),
                                      (MultiDOFJointTrajectory, 'trajectory')))
            self.subs[ns] = self.create_subscription(
                WrenchStamped, f'{ns}/wrench', lambda data, ns=ns: self._on_wrench(ns, data),
                LOOP_QOS, raw=True)

    def connected(self, ns: str) -> bool:
        return (all(p.get_subscription_count() >= 1 for p in self.pubs[ns])
                and self.subs[ns].get_publisher_count() >= 1)

    def send_trajectory(self, ns: str) -> None:
        self.pubs[ns][2].publish(encode_trajectory(
            self._traj_c, self.stamp[ns], self.eta, np.zeros(6), np.zeros(6)))

    def send(self, ns: str, period_ns: int) -> None:
        self.stamp[ns] += period_ns
        t_ns = self.stamp[ns]
        odom = encode_odom(self._odom_c, t_ns, self.eta, self.nu)
        accel = self._accel_c.encode(t_ns, self.nu_dot)
        pub_odom, pub_accel, _ = self.pubs[ns]
        self.sent[(ns, t_ns)] = time.perf_counter_ns()
        pub_odom.publish(odom)
        pub_accel.publish(accel)

    def _on_wrench(self, ns: str, data: bytes) -> None:
        t = time.perf_counter_ns()
        t0 = self.sent.pop((ns, stamp_of(data)), None)
        if t0 is not None:
            self.lat[ns].append(t - t0)
            self.received[ns] += 1


def _run_block(ex, probe: _Probe, ns: str, rate: float, n: int, record: bool = True) -> int:
    """Send ``n`` odom/accel pairs to ``ns`` at ``rate``; return the samples not answered."""
    period = 1.0 / rate
    period_ns = int(round(1e9 / rate))
    first = len(probe.lat[ns])
    next_t = time.perf_counter()
    for _ in range(n):
        while True:
            rem = next_t - time.perf_counter()
            if rem <= 0.0:
                break
            ex.spin_once(timeout_sec=rem)
        probe.send(ns, period_ns)
        next_t += period
        now = time.perf_counter()
        if next_t < now - period:   # fell behind: no burst to catch up
            next_t = now
    deadline = time.perf_counter() + 0.25
    while any(k[0] == ns for k in probe.sent) and time.perf_counter() < deadline:
        ex.spin_once(timeout_sec=0.01)
    lost = sum(1 for k in probe.sent if k[0] == ns)
    probe.sent = {k: v for k, v in probe.sent.items() if k[0] != ns}
    if not record:
        del probe.lat[ns][first:]
    return lost


def goal_of(label: str, value: float, anchor: float) -> Tuple[str, Optional[bool]]:
    """Return ``(goal text, met)`` of a row from its pooled value and the echo's (us)."""
    if label == 'p50':
        return f'<= {P50_RATIO:g}x echo', value <= P50_RATIO * anchor
    if label == 'p99':
        return f'<= echo + {P99_MARGIN_US:g}', value <= anchor + P99_MARGIN_US
    return '', None


def _latency_rows(rate: float, blocks: Dict[str, List[List[int]]],
                  lost: Dict[str, int]) -> List[dict]:
    """Return the p50, p99 and max rows of one rate from the per-block samples (ns)."""
    rows = []
    pooled = {k: np.concatenate([np.asarray(b, dtype=float) for b in v]) / 1e3
              for k, v in blocks.items()}
    for label, q in (('p50', 50.0), ('p99', 99.0), ('max', 100.0)):
        vals, anch = ([float(np.percentile(np.asarray(b) / 1e3, q)) for b in blocks[k]]
                      for k in ('ctl', 'echo'))
        value, anchor = (float(np.percentile(pooled[k], q)) for k in ('ctl', 'echo'))
        goal, met = goal_of(label, value, anchor)
        r = row(f'controller node latency, real time {rate:g} Hz, {label}', 'us', vals, anch,
                goal, met, higher_is_better=False, samples=int(pooled['ctl'].size),
                lost=lost['ctl'], anchor_samples=int(pooled['echo'].size),
                anchor_lost=lost['echo'],
                anchor_note='echo node in its own process (no computation)')
        r['value'], r['anchor'], r['ratio'] = value, anchor, anchor / value
        rows.append(r)
    return rows


def _controller_params_file(path: Path) -> Path:
    import yaml
    from auv_nn_control.ros.demo import node_parameters
    from auv_nn_control.sim.scenario import load_scenario
    params = node_parameters(load_scenario('paper'))['controller']
    params.update({'mode': 'realtime', 'watchdog_timeout': 30.0})
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}), encoding='utf-8')
    return path


def _start_targets(tmp: Path, env: Dict[str, str]) -> Tuple[dict, dict]:
    """Start the controller node and the echo node; return (processes, logs)."""
    params = _controller_params_file(tmp / 'controller.yaml')
    cmds = {'ctl': command('controller_node', 'auv_nn_control.ros.controller_node') + [
        '--ros-args', '-r', f'__ns:={_NS["ctl"]}', '--params-file', str(params),
        '-p', 'mode:=realtime', '-p', 'watchdog_timeout:=30.0'],
        'echo': [sys.executable, '-m', 'auv_nn_control.bench.ros', '--echo',
                 '--ros-args', '-r', f'__ns:={_NS["echo"]}']}
    logs = {k: tmp / f'{k}.log' for k in cmds}
    procs = {}
    for k, cmd in cmds.items():
        procs[k] = start(cmd, env, logs[k])
    return procs, logs


def _connect(ex, probe: _Probe, procs: dict, logs: dict) -> None:
    """Wait for both targets to be connected, then until their answers flow."""
    deadline = time.monotonic() + 90.0
    while not all(probe.connected(v) for v in _NS.values()):
        for k, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f'{k} process exited with {p.returncode}:\n'
                                   + tail(logs[k]))
        if time.monotonic() > deadline:
            raise RuntimeError('latency bench: the nodes did not connect in 90 s')
        ex.spin_once(timeout_sec=0.05)
    for k, v in _NS.items():     # warm up: until answers flow (trajectory held)
        deadline = time.monotonic() + 30.0
        while probe.received[v] < 20:
            if time.monotonic() > deadline:
                raise RuntimeError(f'latency bench: no wrench from {k}:\n' + tail(logs[k]))
            probe.send_trajectory(v)
            _run_block(ex, probe, v, 100.0, 5, record=False)


def _measure(ex, probe: _Probe, rate: float, blocks: int, seconds: float) -> List[dict]:
    """
    Alternate blocks of both targets at ``rate``; return the rows of that rate.

    The probe's own garbage collector is off during a block: in the bench process, with the
    objects of the rows before, a full collection pauses the probe for milliseconds, which it
    would charge to the target it times.
    """
    n = max(20, int(round(seconds * rate * (0.25 if rate > 200.0 else 1.0))))
    res = {'ctl': [], 'echo': []}
    lost = {'ctl': 0, 'echo': 0}
    for b in range(blocks):
        for k in (('echo', 'ctl') if b % 2 == 0 else ('ctl', 'echo')):
            _run_block(ex, probe, _NS[k], rate, max(5, int(0.1 * rate)), record=False)
            first = len(probe.lat[_NS[k]])
            gc.collect()
            gc.disable()
            try:
                lost[k] += _run_block(ex, probe, _NS[k], rate, n)
            finally:
                gc.enable()
            res[k].append(probe.lat[_NS[k]][first:])
    return _latency_rows(rate, res, lost)


def bench_latency(quick: bool = False, blocks: Optional[int] = None,
                  seconds: Optional[float] = None,
                  rates: Sequence[float] = (100.0, 1000.0)) -> List[dict]:
    """
    Measure odom-publish -> wrench-receipt latency of ``controller_node`` in its own process.

    Parameters
    ----------
    quick : bool
        Fewer and shorter blocks: 4 blocks of 1.25 s per target and rate, 500 samples at
        100 Hz and 1,250 at 1 kHz, so p99 is the fifth (12th) largest (full: 5 blocks of 6 s).
    blocks : int, optional
        Override the number of blocks per target and rate.
    seconds : float, optional
        Override the seconds per block (the 1 kHz blocks last a quarter of it).
    rates : sequence of float
        Rates to drive the controller at, Hz.

    Returns
    -------
    list of dict
        p50, p99 and max per rate, us; goals per rate: p50 <= 1.5x the echo's, p99 <= the
        echo's + 300 us (`goal_of`).

    """
    blocks = blocks or (4 if quick else 5)
    seconds = seconds or (1.25 if quick else 6.0)
    domain = domain_ids(2)[1]
    with tempfile.TemporaryDirectory(prefix='auv_nn_bench_lat_') as tmp, ros_env(domain):
        procs, logs = _start_targets(Path(tmp), child_env(domain))
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        probe = ex = None
        try:
            probe = _Probe(ctx, list(_NS.values()))
            ex = make_executor(ctx, 'events')
            ex.add_node(probe)
            _connect(ex, probe, procs, logs)
            return [r for rate in rates for r in _measure(ex, probe, rate, blocks, seconds)]
        finally:
            if ex is not None:
                ex.shutdown()
            if probe is not None:
                probe.destroy_node()
            rclpy.try_shutdown(context=ctx)
            for p in procs.values():
                stop(p)
