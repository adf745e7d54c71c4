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
The plant node: integrates one vehicle and publishes what its sensors would.

Publishes ``odom`` (nav_msgs/Odometry: world NED pose, body velocities; ``odom_noise`` adds
the errors of a DVL-aided INS, `auv_sim.sensors.NAV_SPECS`), ``accel`` (AccelStamped, body
acceleration), ``imu`` (sensor_msgs/Imu, body frame: specific force, body rate, attitude;
``imu_noise``, `auv_sim.sensors.IMU_SPECS`; measured only while it has a subscriber), all
stamped alike, and ``/clock`` in lock-step;
subscribes ``wrench`` (body frame) and applies the vehicle's actuation mask and limits.

Lock-step (deterministic, simulated time): wait for the peers (``wait_for_*``), publish
``/clock`` t_k, odom and accel stamped t_k, and advance only when the wrench stamped t_k
arrives, however long it takes. A step slower than ``lockstep_timeout`` is a WARN; after
``lockstep_give_up`` s (0 = never) the plant exits 1. Real time: integrate on a wall timer with
the latest wrench; below 90 % of ``rate`` over the recent window is a WARN with the lag.
``use_sim_time`` is refused (the plant is the clock) unless in real time without ``/clock``.
After ``duration`` the plant logs the end, publishes a last status ("finished") and exits 0.
"""

import time
from typing import Optional

from auv_nn_control.ros.common import Diagnostics, run_node
from auv_nn_control.ros.conversions import (
    accel_codec, clock_codec, encode_odom, header_codec, ns_to_sec, odom_codec, wrench_codec)
from auv_nn_control.ros.guard import GuardCounter, guarded
from auv_nn_control.ros.interfaces import (
    ACCEL, CLOCK, IMU, LOOP_QOS, ODOM, SENSOR_DROPOUT, WRENCH)
from auv_nn_control.ros.node_params import PLANT_PARAMS, RECORDER_TOPICS
from auv_nn_control.ros.parameters import declare_all
from auv_nn_control.ros.plant_io import (
    decode_wrench, EventLog, imu_message, make_plant, PlantHealth, Rejected, wait_acked)
from auv_sim.disturbances import SensorNoise
from auv_sim.sensors import IMU_SPECS, ImuModel, NAV_SPECS, NavModel
from auv_sim.stepping import RateMonitor, StepClock
from auv_sim.vehicle import GRAVITY
import numpy as np
from rclpy.node import Node
from rclpy.task import Future

__all__ = ['PlantNode', 'PLANT_PARAMS', 'RECORDER_TOPICS', 'main']

_TIMERS = ('_timer', '_rt_timer', '_timeout_timer', '_start_timer')


class PlantNode(PlantHealth, Node):
    """The simulated vehicle as a ROS 2 node (``node_name`` default ``plant``)."""

    k = property(lambda self: self.clock.k, doc='Steps done.')
    t_ns = property(lambda self: self.clock.t_ns, doc='Simulated time, ns.')
    dt_ns = property(lambda self: self.clock.dt_ns, doc='Step, ns.')
    n_steps = property(lambda self: self.clock.n_steps, doc='Steps of duration (0: no end).')
    sim_time = property(lambda self: ns_to_sec(self.clock.t_ns), doc='Simulated time, s.')

    def __init__(self, node_name: str = 'plant', **kwargs):
        super().__init__(node_name, **kwargs)
        self.p = p = declare_all(self, PLANT_PARAMS)
        if self.get_parameter('use_sim_time').value and (
                p['mode'] == 'lockstep' or p['publish_clock']):
            raise ValueError(
                'parameter use_sim_time: must be false: the plant is the clock source (it '
                'publishes /clock); only mode:=realtime with publish_clock:=false may follow '
                'another clock')
        self.plant = make_plant(p)
        self.add_post_set_parameters_callback(self._post_set)
        self.clock = StepClock(p['rate'], p['duration'])
        self.dt = self.clock.dt
        self.lockstep = p['mode'] == 'lockstep'
        self.body_frame = p['body_frame']
        self._sensors(p)
        self.tau_cmd = np.zeros(6)
        self.started = self.done = self._in_dropout = False
        self._peers_seen = self.monitor = None
        self._created = self._last_publish = time.monotonic()
        self.missing = []
        self.done_future = Future()
        self.exit_status = 0   # of main(): 1 when lock-step gave up waiting for a wrench
        # 'timeouts': steps whose wrench took longer than lockstep_timeout (still waited for);
        # 'dropout_steps' no longer happens (kept for the readers of the counters).
        self.events = EventLog(self.get_logger(), {
            'wrench_ok': 0, 'rejected_nonfinite': 0, 'rejected_frame': 0, 'rejected_stale': 0,
            'rejected_malformed': 0, 'timeouts': 0, 'dropout_steps': 0,
            'sensor_dropout_steps': 0})
        self.counts = self.events.counts
        self._slow_step = -1
        self._endpoints(p)
        self.diagnostics = Diagnostics(self, report=self._report, topic=ODOM.name,
                                       hardware_id=self.plant.vehicle.name,
                                       stamp=lambda: self.clock.t_ns)
        if self.lockstep:
            self._start_timer = self.create_timer(0.02, self._try_start)
            self._timeout_timer = self.create_timer(
                min(0.1, p['lockstep_timeout'] / 4), self._check_timeout)
        else:
            self._timer = self.create_timer(self.dt, self._realtime_step)
            self._rt_timer = self.create_timer(0.25, self._check_realtime)
            self.started = True
            self.monitor = RateMonitor(p['rate'], time.monotonic())
            self._publish()

    def _sensors(self, p: dict) -> None:
        noise = np.array(p['noise_std'])
        self._noisy = bool(np.any(noise > 0.0))
        self._sensor_noise = SensorNoise(np.repeat(noise, (3, 3, 6, 6)), p['noise_seed'])
        self._imu = ImuModel(IMU_SPECS[p['imu_noise']], g=GRAVITY, seed=p['noise_seed'])
        self._nav = NavModel(NAV_SPECS[p['odom_noise']], seed=p['noise_seed'])
        s = self._imu.spec
        self._imu_cov = (s.accel_noise_density ** 2 / self.dt + s.accel_bias_instability ** 2,
                         s.gyro_noise_density ** 2 / self.dt + s.gyro_bias_instability ** 2)

    def _endpoints(self, p: dict) -> None:
        # Messages go out as CDR bytes from templates (`auv_nn_control.ros.conversions`).
        self._odom_codec = odom_codec(p['world_frame'], self.body_frame)
        self._accel_codec = accel_codec(self.body_frame)
        self._clock_codec = clock_codec()
        self._wrench_codec = wrench_codec(self.body_frame)
        self._dropout_codec = header_codec(self.body_frame)
        pub = self.create_publisher
        self.pub_odom = pub(ODOM.msg_type, ODOM.name, LOOP_QOS)
        self.pub_accel = pub(ACCEL.msg_type, ACCEL.name, LOOP_QOS)
        self.pub_imu = pub(IMU.msg_type, IMU.name, LOOP_QOS)
        self.pub_clock = (pub(CLOCK.msg_type, CLOCK.name, LOOP_QOS)
                          if p['publish_clock'] else None)
        # Lock-step announces each tick without odom: the controller answers it by its
        # dropout policy without a wall-clock guess.
        self.pub_dropout = (pub(SENSOR_DROPOUT.msg_type, SENSOR_DROPOUT.name, LOOP_QOS)
                            if self.lockstep else None)
        self.guard = GuardCounter(self.get_logger())   # failed callbacks, counted
        self.create_subscription(WRENCH.msg_type, WRENCH.name, guarded(
            self._on_wrench, self.guard, WRENCH.name), LOOP_QOS, raw=True)

    def _post_set(self, params) -> None:
        for prm in params:
            if prm.name == 'substeps':
                self.plant.substeps = int(prm.value)
            if prm.name in ('lockstep_timeout', 'lockstep_give_up', 'diagnostics_window'):
                self.p[prm.name] = float(prm.value)

    def _publish(self) -> None:
        x, nu_dot, t_ns = self.plant.x, self.plant.nu_dot, self.clock.t_ns
        eta, nu = self._nav.measure(x[:6], x[6:], self.dt if self.clock.k else 0.0)
        if self._noisy:
            z = self._sensor_noise.sample()
            eta, nu, nu_dot = eta + z[:6], nu + z[6:12], nu_dot + z[12:]
        if self.pub_clock is not None:
            self.pub_clock.publish(self._clock_codec.encode(t_ns, ()))
        if self.pub_imu.get_subscription_count():     # the IMU is measured for a reader only
            f, omega = self._imu.measure(x[:6], x[6:], self.plant.nu_dot, self.dt)
            self.pub_imu.publish(imu_message(t_ns, self.body_frame, x, f, omega, self._imu_cov))
        self._in_dropout = not self.plant.sensor_ok()
        if self._in_dropout:
            self.counts['sensor_dropout_steps'] += 1
            if self.pub_dropout is not None:
                self.pub_dropout.publish(self._dropout_codec.encode(t_ns, ()))
        else:
            self.pub_odom.publish(encode_odom(self._odom_codec, t_ns, eta, nu))
            self.pub_accel.publish(self._accel_codec.encode(t_ns, nu_dot))
        self._last_publish = time.monotonic()

    def _advance(self) -> None:
        self.plant.step(self.tau_cmd, self.dt)
        if self.clock.advance():
            self._finish()
        else:
            self._publish()

    def _finish(self, status: int = 0) -> None:
        if self.done:
            return
        self.done, self.exit_status = True, status
        for timer in filter(None, (getattr(self, name, None) for name in _TIMERS)):
            timer.cancel()
        if status == 0:
            self.get_logger().info(
                f'finished: {self.k} steps, {self.sim_time:g} s simulated (duration); '
                'no more /clock, odom or accel from the plant')
        self.diagnostics.publish()
        if not self.done_future.done():
            self.done_future.set_result(self.k)

    def _on_wrench(self, data: bytes) -> None:
        try:
            stamp, tau = decode_wrench(self._wrench_codec, data, self.body_frame)
        except Rejected as exc:
            self.events.event(exc.key, str(exc))
            return
        except Exception as exc:  # noqa: B902 malformed: counted and reported, never fatal
            self.events.event('rejected_malformed', f'malformed wrench: '
                              f'{type(exc).__name__}: {exc}')
            self.events.log('malformed', 'warning', self.events.last_reject)
            return
        if self.lockstep and (not self.started or self.done or stamp != self.clock.t_ns):
            self.counts['rejected_stale'] += 1
            return
        self.tau_cmd = tau
        self.counts['wrench_ok'] += 1
        if self.lockstep:
            self._run(self._advance)

    def _run(self, step, *args) -> None:
        """Run a step that publishes; once the context is shut down (SIGINT) it ends quietly."""
        try:
            step(*args)
        except Exception:  # noqa: B902
            if self.context.ok():
                raise

    def _realtime_step(self) -> None:
        if not self.done:
            self._run(self._advance)

    def close(self, timeout: float = 5.0) -> None:
        """Let the loop messages and the last status reach reliable subscribers (timeout s)."""
        wait_acked([self.pub_clock, self.pub_odom, self.pub_accel, self.pub_imu,
                    self.diagnostics.pub], timeout)


def main(args: Optional[list] = None) -> int:
    """Run the plant node (``ros2 run auv_nn_control plant_node``)."""
    return run_node(PlantNode, args, done_attr='done_future', name='plant_node')


if __name__ == '__main__':
    raise SystemExit(main())
