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
What the plant node does besides stepping.

Decoding wrenches, building the Imu message, counting events over a recent window, throttled
logs, the lock-step start conditions read from the graph, health on /diagnostics, and letting
what it published reach its subscribers before it goes away.
"""

import time
from typing import Dict, List, Tuple

from auv_nn_control.ros.common import ERROR, log_at, OK, WARN
from auv_nn_control.ros.conversions import decode_vec6, MessageError, stamp_to_ns, wrench_to_array
from auv_nn_control.ros.interfaces import ACCEL, CLOCK, IMU, ODOM, TRAJECTORY, WRENCH
from auv_sim.disturbances import OceanCurrent, parse_events
from auv_sim.kinematics import euler_to_quat
from auv_sim.simulator import Plant, PlantError
from auv_sim.vehicle import load_vehicle, read_yaml
from auv_sim.yamlio import resolve
import numpy as np
from rclpy.duration import Duration
from sensor_msgs.msg import Imu

__all__ = ['EventLog', 'PlantHealth', 'Rejected', 'decode_wrench', 'imu_message', 'load_events',
           'make_plant', 'start_conditions', 'wait_acked', 'LOG_THROTTLE']

#: Seconds between two log lines of the same warning.
LOG_THROTTLE = 5.0


class Rejected(Exception):
    """An input refused: ``key`` names its counter, the message says why."""

    def __init__(self, key: str, why: str) -> None:
        super().__init__(why)
        self.key = key


class EventLog:
    """Counters, the wall time each last happened, and log lines throttled per kind."""

    def __init__(self, logger, counts: Dict[str, int]) -> None:
        self.logger = logger
        self.counts = counts
        self.last_reject = ''
        self._last_event: Dict[str, float] = {}
        self._last_log: Dict[str, float] = {}

    def event(self, key: str, why: str = '', count: bool = True) -> None:
        """Count one ``key`` event now (``count=False``: only mark the time)."""
        if count:
            self.counts[key] += 1
        self._last_event[key] = time.monotonic()
        if why:
            self.last_reject = why

    def recent(self, key: str, window: float) -> bool:
        """Return whether a ``key`` event happened within the last ``window`` s."""
        t = self._last_event.get(key)
        return t is not None and time.monotonic() - t <= window

    def log(self, key: str, level: str, text: str) -> None:
        """Log ``text`` unless the same kind of line went out within LOG_THROTTLE seconds."""
        now = time.monotonic()
        if now - self._last_log.get(key, -LOG_THROTTLE) < LOG_THROTTLE:
            return
        self._last_log[key] = now
        log_at(self.logger, level, text)


def load_events(name: str):
    """Read the scheduled disturbances of a scenario name or file ('' for none)."""
    if not name:
        return ()
    path = resolve(name, 'scenarios', 'scenario of disturbances')
    return parse_events(read_yaml(path).get('disturbances'), f'{path}: disturbances')


def make_plant(p: dict) -> Plant:
    """Return the plant of the node parameters; ValueError names what is wrong."""
    try:
        current = OceanCurrent(p['current'], p['current_sigma'], p['current_time_constant'],
                               p['current_seed'])
        # Plain Python by default spares a plant process numba's import; both give the same
        # results to the bit (`auv_sim.simulator.Plant`).
        return Plant(load_vehicle(p['vehicle']), p['eta0'], p['nu0'], current=current,
                     substeps=p['substeps'], events=load_events(p['disturbances']),
                     compiled=p['compiled'])
    except (ValueError, PlantError) as exc:
        raise ValueError(f'parameter vehicle / initial state / disturbances: {exc}') from exc


def decode_wrench(codec, data: bytes, body_frame: str) -> Tuple[int, np.ndarray]:
    """Return ``(stamp_ns, tau)`` of WrenchStamped bytes; raise `Rejected` if refused."""
    try:
        r = decode_vec6(codec, data, 'geometry_msgs/WrenchStamped.wrench')
    except MessageError as exc:
        raise Rejected('rejected_nonfinite', f'wrench: {exc}') from None
    if r is not None:
        return r
    msg = codec.deserialize(data)
    if msg.header.frame_id != body_frame:
        raise Rejected('rejected_frame', f'wrench frame {msg.header.frame_id!r}, expected '
                       f'{body_frame!r}')
    try:
        _, tau = wrench_to_array(msg)
    except MessageError as exc:
        raise Rejected('rejected_nonfinite', f'wrench: {exc}') from None
    return stamp_to_ns(msg.header.stamp), tau


def imu_message(t_ns: int, frame: str, eta, f, omega, cov: Tuple[float, float]) -> Imu:
    """Return the Imu message of a measured specific force and body rate."""
    msg = Imu()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.header.frame_id = frame
    o = msg.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in euler_to_quat(*(float(v) for v in eta[3:6])))
    a, w = msg.linear_acceleration, msg.angular_velocity
    a.x, a.y, a.z = (float(v) for v in f)
    w.x, w.y, w.z = (float(v) for v in omega)
    ca, cw = cov
    msg.linear_acceleration_covariance = [ca, 0.0, 0.0, 0.0, ca, 0.0, 0.0, 0.0, ca]
    msg.angular_velocity_covariance = [cw, 0.0, 0.0, 0.0, cw, 0.0, 0.0, 0.0, cw]
    return msg


def _count(have: int, need: int, what: str, missing: List[str], where: str = '') -> None:
    if have < need:
        missing.append(f'{what}: {have} of {need} subscriptions{where}')


def start_conditions(node, p: dict) -> List[str]:
    """Return what the plant's lock-step start still waits for (empty when all is there)."""
    missing: List[str] = []
    need = p['wait_for_subscribers']
    _count(node.pub_odom.get_subscription_count(), need, ODOM.name, missing)
    if need > 0 and node.pub_accel.get_subscription_count() < 1:
        missing.append('accel: no subscription')
    _count(node.pub_imu.get_subscription_count(), p['wait_for_imu_subscribers'], IMU.name, missing)
    if node.pub_clock is not None:
        _count(node.pub_clock.get_subscription_count(), p['wait_for_clock_subscribers'],
               CLOCK.name, missing)
    _count(node.count_subscribers(WRENCH.name), p['wait_for_wrench_subscribers'],
           WRENCH.name, missing, ' in the graph')
    roles = [r for r in ('controller', 'trajectory', 'recorder') if p[f'wait_for_{r}']]
    if roles:
        missing += _peers_missing(node, roles, p['recorder_topics'])
    return missing


def _nodes(node, topic: str, publishers: bool = False) -> set:
    """Return the (namespace, name) of the nodes the graph shows on a topic."""
    name = node.resolve_topic_name(topic)
    infos = (node.get_publishers_info_by_topic(name) if publishers
             else node.get_subscriptions_info_by_topic(name))
    return {(i.node_namespace, i.node_name) for i in infos}


def _peers_missing(node, roles: List[str], recorder_topics: List[str]) -> List[str]:
    """
    Return the peers (by role, from the graph) the lock-step start still waits for.

    A peer is a node with the role's endpoints; once every peer is seen, every subscription the
    graph shows on odom, accel and /clock must also be matched by the plant's publishers, so
    that each peer receives step 0.
    """
    missing = []
    if 'controller' in roles and not (
            _nodes(node, ODOM.name) & _nodes(node, ACCEL.name) & _nodes(node, WRENCH.name, True)):
        missing.append('a controller (subscribes odom and accel, publishes wrench)')
    if 'trajectory' in roles and not (
            _nodes(node, CLOCK.name) & _nodes(node, TRAJECTORY.name, True)):
        missing.append('a trajectory node (subscribes /clock, publishes trajectory)')
    if 'recorder' in roles:
        holders = None
        for topic in recorder_topics:
            nodes = _nodes(node, topic)
            holders = nodes if holders is None else holders & nodes
        if not holders:
            missing.append('a recorder (subscribes ' + ', '.join(recorder_topics) + ')')
    for pub in (node.pub_odom, node.pub_accel, node.pub_clock):
        if pub is None:
            continue
        seen = node.count_subscribers(pub.topic_name)
        matched = pub.get_subscription_count()
        if matched < seen:
            missing.append(f'{pub.topic_name}: {matched} of the {seen} subscriptions in the '
                           'graph matched')
    return missing


def wait_acked(pubs, timeout: float) -> None:
    """Wait (at most ``timeout`` wall seconds in all) until reliable subscribers acked all."""
    end = time.monotonic() + timeout
    for pub in pubs:
        if pub is None:
            continue
        left = max(0.0, end - time.monotonic())
        try:
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: B902 the context may already be shut down
            return


class PlantHealth:
    """The plant node's lock-step start and timeouts, real-time account and /diagnostics."""

    def _recent(self, key: str) -> bool:
        return self.events.recent(key, self.p['diagnostics_window'])

    def _try_start(self) -> None:
        if self.started:
            return
        now = time.monotonic()
        self.missing = start_conditions(self, self.p)
        if self.missing:
            self._peers_seen = None
            if now - self._created > self.p['wait_timeout']:
                self.events.log('start', 'warning', f'lock-step start: still waiting after '
                                f'{now - self._created:.0f} s for ' + '; '.join(self.missing)
                                + ' (the plant keeps waiting)')
            return
        if self._peers_seen is None:
            self._peers_seen = now
        if now - self._peers_seen < self.p['start_delay']:
            return
        self.started = True
        self._start_timer.cancel()
        self.get_logger().info('the peers are there: publishing step 0')
        self._run(self._publish)

    def _check_timeout(self) -> None:
        waited = time.monotonic() - self._last_publish
        if not self.started or self.done or waited <= self.p['lockstep_timeout']:
            return
        what = (f'the wrench stamped {self.sim_time:.6f} s (step {self.k}'
                + (', sensor dropout' if self._in_dropout else '') + ')')
        give_up = self.p['lockstep_give_up']
        if give_up > 0.0 and waited > give_up:
            self.get_logger().error(
                f'no {what} within lockstep_give_up = {give_up:g} s: giving up, exit 1')
            self._run(self._finish, 1)
            return
        self.events.event('timeouts', count=self._slow_step != self.k)
        self._slow_step = self.k
        self.events.log('timeout', 'warning',
                        f'waiting {waited:.1f} s for {what}; lock-step keeps waiting')

    def _check_realtime(self) -> None:
        m = self.monitor
        if m.sample(time.monotonic(), self.k, self.sim_time, self.p['diagnostics_window']):
            self.events.event('behind', count=False)
            self.events.log('behind', 'warning', f'falling behind real time: '
                            f'{m.achieved_rate:.0f} steps/s of {m.rate:g} over the last '
                            f'{m.span:.1f} s; the simulated time lags the wall clock by '
                            f'{m.lag:.3f} s')

    def _report(self):
        level, message, window, m = OK, 'running', self.p['diagnostics_window'], self.monitor
        if self.lockstep and not self.started:
            level, message = WARN, 'waiting for ' + ('; '.join(self.missing) or 'peers')
        elif self._recent('timeouts'):
            level, message = WARN, (f'lock-step steps slower than lockstep_timeout '
                                    f'{self.p["lockstep_timeout"]:g} s within the last '
                                    f'{window:g} s (the plant waits for each wrench)')
        elif self._recent('behind'):
            level, message = WARN, (f'behind real time: {m.achieved_rate:.0f} steps/s of '
                                    f'{m.rate:g}, lag {m.lag:.3f} s')
        if self._recent('rejected_frame') or self._recent('rejected_malformed'):
            level, message = WARN, (f'rejected inputs within the last {window:g} s: '
                                    f'{self.events.last_reject}')
        if self._recent('rejected_nonfinite'):
            level, message = ERROR, f'non-finite wrench within the last {window:g} s'
        if self.done:
            level, message = (OK, 'finished') if self.exit_status == 0 else (
                ERROR, 'gave up waiting for a wrench (lockstep_give_up)')
        values = {'mode': self.p['mode'], 'step': self.k, 'sim_time': self.sim_time,
                  'vehicle': self.plant.vehicle.name, **self.counts,
                  'last_reject': self.events.last_reject,
                  'callback_errors': self.guard.total, 'last_error': self.guard.last}
        if m is not None:
            values.update(rate=self.p['rate'], achieved_rate=f'{m.achieved_rate:.1f}',
                          lag_s=f'{m.lag:.3f}')
        return level, message, values
