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
ROS rows of ``auv-nn bench``: the lock-step loop against a bare rclpy loop, in one run.

The anchor is a bare three-message loop with the same executor and the loop's own message types:
node A publishes an Odometry, B answers with a MultiDOFJointTrajectory, C answers with a
WrenchStamped, A publishes the next step; reliable QoS as the loop, no computation.
"""

import os
import tempfile
import time
from typing import Dict, Optional

from auv_sim.ros.common import LOOP_QOS, make_executor
from auv_sim.ros.conversions import arrays_to_odom, fill_trajectory, fill_wrench
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

__all__ = ['bare_loop_rate', 'lockstep_loop_rate']


class _Relay(Node):
    """Answer every message on ``sub`` with a prepared message on ``pub``."""

    def __init__(self, name: str, sub, pub, context, on_msg=None):
        super().__init__(name, context=context)
        (sub_name, sub_type), (pub_name, pub_type, self.msg) = sub, pub
        self.pub = self.create_publisher(pub_type, pub_name, LOOP_QOS)
        self.create_subscription(sub_type, sub_name, on_msg or self._relay, LOOP_QOS)

    def _relay(self, msg) -> None:
        self.pub.publish(self.msg)


def bare_loop_rate(steps: int = 3000, executor: str = 'events') -> float:
    """
    Return steps per second of a bare three-message rclpy loop in one process.

    Parameters
    ----------
    steps : int
        Steps to time (after 100 warm-up steps).
    executor : str
        ``events`` or ``single``.

    """
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    state = {'k': 0, 't0': None, 't1': None}
    total = steps + 100
    nodes = []
    try:
        def on_c(msg: WrenchStamped) -> None:
            state['k'] += 1
            if state['k'] == 100:
                state['t0'] = time.perf_counter()
            if state['k'] >= total:
                state['t1'] = time.perf_counter()
                return
            a.pub.publish(a.msg)

        z = np.zeros(6)
        odom = arrays_to_odom(Odometry(), 0.0, z, z)
        traj = fill_trajectory(MultiDOFJointTrajectory(), 0.0, z, z, z)
        wrench = fill_wrench(WrenchStamped(), 0.0, z)
        a = _Relay('bench_a', ('bench/c', WrenchStamped), ('bench/a', Odometry, odom), ctx,
                   on_msg=on_c)
        b = _Relay('bench_b', ('bench/a', Odometry), ('bench/b', MultiDOFJointTrajectory, traj),
                   ctx)
        c = _Relay('bench_c', ('bench/b', MultiDOFJointTrajectory),
                   ('bench/c', WrenchStamped, wrench), ctx)
        nodes = [a, b, c]
        ex = make_executor(ctx, executor)
        for n in nodes:
            ex.add_node(n)
        deadline = time.monotonic() + 10.0
        while (a.pub.get_subscription_count() < 1 or b.pub.get_subscription_count() < 1
               or c.pub.get_subscription_count() < 1) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        a.pub.publish(a.msg)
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
                       bag_dir: Optional[str] = None) -> Dict[str, float]:
    """
    Run the paper scenario through the in-process ROS lock-step loop and time it.

    Parameters
    ----------
    duration : float
        Simulated seconds.
    dt : float
        Control period, s (1 ms = the 1 kHz loop).
    record : bool
        Include the recorder node.
    executor : str
        ``events`` or ``single``.
    kind : str
        Control law.
    bag_dir : str, optional
        Where to write the bag (a temporary directory by default).

    Returns
    -------
    dict
        ``steps``, ``wall_time``, ``steps_per_s`` and, with the recorder, ``messages``
        written.

    """
    from auv_nn_control.ros.demo import LockstepRun
    from auv_nn_control.scenario import load_scenario
    tmp = None
    bag = None
    if record:
        tmp = tempfile.mkdtemp(prefix='auv_nn_bench_') if bag_dir is None else bag_dir
        bag = os.path.join(tmp, 'bag')
    r = LockstepRun(load_scenario('paper'), kind=kind, dt=dt, duration=duration, bag=bag,
                    executor=executor)
    try:
        finished = r.spin(timeout=600.0)
    finally:
        r.close()
    if not finished:
        raise RuntimeError(f'lock-step loop stalled at step {r.plant.k}')
    out = {'steps': r.plant.k, 'wall_time': r.wall_time,
           'steps_per_s': r.plant.k / r.wall_time}
    if r.recorder is not None:
        out['messages'] = float(sum(r.recorder.counts.values()))
    return out


if __name__ == '__main__':
    bare = bare_loop_rate()
    ours = lockstep_loop_rate()
    print(f'bare three-message loop: {bare:.0f} steps/s')
    print(f'lock-step loop (plant RK4 + lpnn + trajectory + recorder, 1 kHz): '
          f'{ours["steps_per_s"]:.0f} steps/s, ratio {ours["steps_per_s"] / bare:.2f}')
