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
The lock-step loop row: the in-process ROS loop at 1 kHz against a bare rclpy loop.

The loop (plant + lpnn controller + trajectory + recorder, `auv_nn_control.ros.demo.
LockstepRun`) in steps/s, against the bare three-message loop of `bare_loop_rate` (same
executor, the loop's message types, reliable QoS, no computation); goal: ratio >= 0.5.  Both
exclude discovery and a warm-up; both spin as `LockstepRun.spin` does (one ``spin_once`` per
event).
"""

import contextlib
import os
import tempfile
import time
from typing import Dict, List, Optional

from auv_nn_control.bench.ros.procs import domain_ids, ros_env
from auv_nn_control.bench.rows import row
from auv_nn_control.ros.common import make_executor
from auv_nn_control.ros.conversions import arrays_to_odom, fill_trajectory, fill_wrench
from auv_nn_control.ros.interfaces import LOOP_QOS
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['VARIANTS', 'ablation', 'bare_loop_rate', 'bench_lockstep', 'lockstep_loop_rate']

_WARMUP_STEPS = 100


class _Relay(Node):
    """Answer every message on ``sub`` with a prepared message on ``pub``."""

    def __init__(self, name: str, sub, pub, context, on_msg=None):
        super().__init__(name, context=context)
        (sub_name, sub_type), (pub_name, pub_type, self.msg) = sub, pub
        self.pub = self.create_publisher(pub_type, pub_name, LOOP_QOS)
        self.create_subscription(sub_type, sub_name, on_msg or self._relay, LOOP_QOS)

    def _relay(self, msg) -> None:
        self.pub.publish(self.msg)


def _bare_nodes(ctx, on_c) -> List[_Relay]:
    """Return the three relays A -> B -> C -> A of the bare loop (``on_c``: A's callback)."""
    z = np.zeros(6)
    odom = arrays_to_odom(Odometry(), 0.0, z, z)
    traj = fill_trajectory(MultiDOFJointTrajectory(), 0.0, z, z, z)
    wrench = fill_wrench(WrenchStamped(), 0.0, z)
    return [_Relay('bench_a', ('bench/c', WrenchStamped), ('bench/a', Odometry, odom), ctx,
                   on_msg=on_c),
            _Relay('bench_b', ('bench/a', Odometry),
                   ('bench/b', MultiDOFJointTrajectory, traj), ctx),
            _Relay('bench_c', ('bench/b', MultiDOFJointTrajectory),
                   ('bench/c', WrenchStamped, wrench), ctx)]


def bare_loop_rate(steps: int = 3000, executor: str = 'events') -> float:
    """
    Return steps per second of a bare three-message rclpy loop in one process.

    Node A publishes an Odometry, B answers with a MultiDOFJointTrajectory, C answers with a
    WrenchStamped, A publishes the next step: the loop's message types and QoS, no
    computation.  It spins as `LockstepRun.spin` does, one ``spin_once`` per event; ``steps``
    are timed after 100 warm-up steps; ``executor`` is ``events`` or ``single``.
    """
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    state = {'k': 0, 't0': None, 't1': None}
    total = steps + _WARMUP_STEPS
    nodes = []
    try:
        def on_c(msg: WrenchStamped) -> None:
            state['k'] += 1
            if state['k'] == _WARMUP_STEPS:
                state['t0'] = time.perf_counter()
            if state['k'] >= total:
                state['t1'] = time.perf_counter()
                return
            nodes[0].pub.publish(nodes[0].msg)

        nodes = _bare_nodes(ctx, on_c)
        ex = make_executor(ctx, executor)
        for n in nodes:
            ex.add_node(n)
        deadline = time.monotonic() + 30.0
        while (not all(n.pub.get_subscription_count() >= 1 for n in nodes)
               and time.monotonic() < deadline):
            ex.spin_once(timeout_sec=0.01)
        nodes[0].pub.publish(nodes[0].msg)
        deadline = time.monotonic() + 120.0
        while state['t1'] is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown()
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    if state['t1'] is None:
        raise RuntimeError('bare loop did not finish')
    return steps / (state['t1'] - state['t0'])


def lockstep_loop_rate(duration: float = 3.0, dt: float = 0.001, record: bool = True,
                       executor: str = 'events', kind: str = 'lpnn',
                       bag_dir: Optional[str] = None, warmup: int = _WARMUP_STEPS,
                       extra: Optional[Dict[str, dict]] = None) -> Dict[str, float]:
    """
    Run the paper scenario through the in-process ROS lock-step loop and time it.

    The first ``warmup`` steps (and the discovery before them) are spun untimed; the rest
    runs in `LockstepRun.spin`, whose wall time is the measurement.

    Parameters
    ----------
    duration, dt : float
        Simulated seconds and control period, s (1 ms = the 1 kHz loop).
    record : bool
        Include the recorder node.
    executor, kind : str
        ``events`` or ``single``; the control law.
    bag_dir : str, optional
        Directory to write the bag into and keep; by default a temporary one, removed.
    warmup : int
        Untimed steps at the start.
    extra : dict, optional
        Parameter values per node name (`LockstepRun`), e.g. the telemetry rate.

    Returns
    -------
    dict
        ``steps`` (timed), ``wall_time``, ``steps_per_s`` and, with the recorder,
        ``messages`` written in the whole run and ``messages_per_step``.

    """
    from auv_nn_control.ros.demo import LockstepRun
    from auv_nn_control.sim.scenario import load_scenario
    with contextlib.ExitStack() as stack:
        bag = None
        if record:
            base = bag_dir or stack.enter_context(
                tempfile.TemporaryDirectory(prefix='auv_nn_bench_'))
            bag = os.path.join(base, 'bag')
        r = LockstepRun(load_scenario('paper'), kind=kind, dt=dt, duration=duration, bag=bag,
                        executor=executor, extra=extra)
        try:
            deadline = time.monotonic() + 60.0
            while r.plant.k < warmup and not r.plant.done and time.monotonic() < deadline:
                r.executor.spin_once(timeout_sec=0.1)
            k0 = r.plant.k
            finished = r.spin(timeout=600.0)
        finally:
            r.close()
        if not finished:
            raise RuntimeError(f'lock-step loop stalled at step {r.plant.k}')
        steps = r.plant.k - k0
        out = {'steps': steps, 'wall_time': r.wall_time, 'steps_per_s': steps / r.wall_time}
        if r.recorder is not None:
            out['messages'] = float(sum(r.recorder.counts.values()))
            out['messages_per_step'] = out['messages'] / max(1, r.plant.k)
    return out


def bench_lockstep(quick: bool = False, repeats: Optional[int] = None,
                   duration: Optional[float] = None) -> List[dict]:
    """
    Measure the one-process ROS lock-step loop at 1 kHz against the bare rclpy loop.

    Parameters
    ----------
    quick : bool
        Fewer repeats and a shorter run.
    repeats : int, optional
        Override the number of (anchor, subject) pairs.
    duration : float, optional
        Override the simulated seconds per run (the bare loop runs as many steps).

    Returns
    -------
    list of dict
        One row, steps/s; goal: >= 0.5x the bare loop.

    """
    repeats = repeats or (3 if quick else 5)
    duration = duration or (1.5 if quick else 5.0)
    steps = max(200, int(round(duration * 1000)) - _WARMUP_STEPS)
    vals, anch, per_step = [], [], []
    with ros_env(domain_ids(1)[0]):
        for _ in range(repeats):
            anch.append(bare_loop_rate(steps))
            r = lockstep_loop_rate(duration)
            vals.append(r['steps_per_s'])
            per_step.append(r['messages_per_step'])
    ratio = float(np.median(vals) / np.median(anch))
    return [row('ROS lock-step loop, 1 process, 1 kHz (plant, lpnn, trajectory, recorder)',
                'steps/s', vals, anch, '>= 0.5x bare loop', ratio >= 0.5,
                messages_per_step=float(np.median(per_step)),
                anchor_note='bare 3-message rclpy loop, same executor')]


#: The loop variants of `ablation`: recorder on or off, and the controller's parameters (as
#: shipped: telemetry at 100 Hz of simulated time, every 10th step at 1 kHz).
VARIANTS = {'as shipped': (True, None), 'no recorder': (False, None),
            'telemetry every step': (True, {'controller': {'telemetry_rate': 0.0}}),
            'no telemetry': (True, {'controller': {'telemetry': False}})}


def ablation(repeats: int = 3, duration: float = 1.5) -> List[dict]:
    """Return a row per `VARIANTS` entry, against the bare loop, alternating in each repeat."""
    steps = max(200, int(round(duration * 1000)) - _WARMUP_STEPS)
    vals = {k: [] for k in VARIANTS}
    per_step = {k: [] for k in VARIANTS}
    anch = []
    with ros_env(domain_ids(1)[0]):
        for _ in range(repeats):
            anch.append(bare_loop_rate(steps))
            for name, (record, extra) in VARIANTS.items():
                r = lockstep_loop_rate(duration, record=record, extra=extra)
                vals[name].append(r['steps_per_s'])
                per_step[name].append(r.get('messages_per_step', 0.0))
    return [row(f'lock-step loop, {name}', 'steps/s', vals[name], anch,
                messages_per_step=float(np.median(per_step[name]))) for name in VARIANTS]
