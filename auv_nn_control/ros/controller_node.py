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
The controller node: runs ``lpnn``, ``smc`` or ``pd`` on odom + accel + trajectory.

Subscribes ``odom``, ``accel`` (or ``imu``, see ``accel_source``) and ``trajectory``;
publishes ``wrench`` stamped with the odom it answers, telemetry under ``controller/``
(`auv_nn_control.ros.controller_outputs`) and its health on ``/diagnostics``; services in
`auv_nn_control.ros.weight_services`.  The step and its safety rules are
`auv_nn_control.core.stepper` (no ROS); input decoding `auv_nn_control.ros.controller_inputs`.
The wrench leaves as soon as the law has it (`Stepper.early`); the step's adaptation, output
and telemetry follow in the same callback, before any other step.

Lifecycle (a managed node, `auv_nn_control.ros.lifecycle`):

- ``unconfigured``: parameters and services only; no subscriptions, no ``wrench``.
- configure -> ``inactive``: the parameters validated together, ``load_weights_on_start``
  done, subscriptions, timers and publishers created.  Every accepted odom is answered with a
  zero wrench stamped with it (in lock-step the plant waits for one per tick).  No law output,
  no adaptation, the weights stay as they are.
- activate -> ``active``: the law computes; the first step after an activation does not adapt
  (no dt across the pause) and starts from the kept weights.
- deactivate -> ``inactive``: a tick still waiting for its inputs is answered with zero (real
  time: a zero wrench at once, as the plant holds the latest command).
- cleanup -> ``unconfigured``: subscriptions, timers and publishers destroyed, the step state
  and the weights cleared (save them first); shutdown -> ``finalized`` from any state: the same
  and a zero wrench first if it was active.
- ``autostart`` (default true): configure and activate at start; a failing configure then
  ends the start-up with the one-line error (exit status 2).

Every subscription, timer and service callback runs through the one guarded entry
(`auv_nn_control.ros.guard.guarded`): a failure is counted (``callback_errors``), reported on
/diagnostics and answered like a dropout (no step from that sample; the held command stays).
Lock-step: the controller waits for odom, accel and trajectory of a tick however long they take
(a WARN after ``dropout_grace``); a sensor dropout is answered only when the plant announces it
on ``sensor_dropout`` (std_msgs/Header stamped with the tick).
"""

import time
from typing import Any, Dict, Optional

from auv_nn_control.core.stepper import Stepper
from auv_nn_control.ros.common import Diagnostics, ERROR, log_at, OK, run_node, WARN
from auv_nn_control.ros.controller_inputs import InputDecoder, Rejected
from auv_nn_control.ros.controller_outputs import Outputs
from auv_nn_control.ros.controller_params import config_from_params, CONTROLLER_PARAMS
from auv_nn_control.ros.guard import guarded
from auv_nn_control.ros.interfaces import (
    ACCEL, IMU, LOOP_QOS, ODOM, SENSOR_DROPOUT, TRAJECTORY, WRENCH)
from auv_nn_control.ros.lifecycle import ManagedNode
from auv_nn_control.ros.parameters import declare_all
from auv_nn_control.ros.weight_services import one_line, WeightServices
import numpy as np

__all__ = ['ControllerNode', 'main']

#: /diagnostics message of each lifecycle state but active.
_STATE_TEXT = {
    'unconfigured': 'unconfigured: not subscribed, no wrench (configure, then activate)',
    'inactive': 'inactive: zero wrench for each odom, adaptation frozen, weights kept',
    'finalized': 'finalized: shut down',
}
_LEVELS = {'ok': OK, 'warn': WARN, 'error': ERROR}


class ControllerNode(ManagedNode):
    """The adaptive controller as a ROS 2 managed node (``node_name`` default ``controller``)."""

    def __init__(self, node_name: str = 'controller', **kwargs):
        super().__init__(node_name, **kwargs)
        self.p = declare_all(self, CONTROLLER_PARAMS, cross_check=config_from_params,
                             on_change=self._on_params)
        self.loop = Stepper(self.p, config_from_params(self.p), log=self._log)
        self.inputs = InputDecoder(self.p['world_frame'], self.p['body_frame'])
        self.out = Outputs(self, self.loop, self._on_error)
        self.loop.early = self.out.early    # the wrench first, then adaptation and telemetry
        self.weights = WeightServices(self, self.loop, self._on_error)
        self._io = []                   # (destroy, entity) of what configure created
        self.callbacks = {}             # topic -> the guarded subscription callback
        self.diagnostics = Diagnostics(self, report=self._report, topic=WRENCH.name,
                                       stamp=lambda: self.loop.time.last)
        if self.p['autostart']:
            self.autostart()

    @property
    def controller(self):
        """The law (`auv_nn_control.core.controllers`)."""
        return self.loop.controller

    @property
    def counts(self) -> Dict[str, int]:
        """Lifetime counts of steps, rejections, failures and answers."""
        return self.loop.counts

    def _log(self, level: str, text: str) -> None:
        log_at(self.get_logger(), level, text)

    def _on_params(self, values: Dict[str, Any]) -> None:
        config = config_from_params(values)
        imu = values['accel_source'] == 'imu' and self._io and IMU.name not in self.callbacks
        if imu and self.loop.lockstep:
            # The plant measures Imu only for a reader: one matched mid-run misses ticks.
            raise ValueError('accel_source: lock-step switches to imu only if configured with '
                             'it (the Imu subscription exists from configure on)')
        self.p = values
        self.loop.set_params(values, config)
        if imu:
            self._subscribe(IMU, self.inputs.imu, self.loop.accept_imu)

    # -- lifecycle hooks ----------------------------------------------------------------

    def _configure(self) -> None:
        config_from_params(self.p)      # the values together, as a change is checked
        if self.loop.pending is not None:
            self.loop.apply_pending()
        if self.p['load_weights_on_start']:
            # Before the first step (lock-step stays deterministic); a refused file is a
            # start-up error: one line naming the file and the reason, exit 2.
            try:
                self.weights.load_file()
            except Exception as exc:
                raise ValueError(f'load_weights_on_start: {one_line(exc)}') from None
        loop, inputs = self.loop, self.inputs
        self._io += self.out.create(self.p['telemetry'])
        self._subscribe(ODOM, inputs.odom, loop.accept_odom)
        self._subscribe(ACCEL, inputs.accel, loop.accept_accel)
        self._subscribe(TRAJECTORY, inputs.traj, loop.accept_traj)
        if self.p['accel_source'] == 'imu':     # the plant measures Imu only for a reader
            self._subscribe(IMU, inputs.imu, loop.accept_imu)
        loop.tick = None
        if loop.lockstep:
            # Late inputs are only reported (`_check_tick`, no /clock: the inputs step the
            # node); announced dropouts are answered.
            name = SENSOR_DROPOUT.name
            self._subscribe(SENSOR_DROPOUT, lambda d: inputs.dropout(d, name),
                            lambda t_ns: loop.dropout(t_ns, name))
            self._timer(self.p['dropout_grace'] / 4.0, self._check_tick, 'timer:tick')
        self._timer(self.p['watchdog_timeout'] / 4.0, self._check_watchdog, 'timer:watchdog')

    def _activated(self) -> None:
        self.loop.active = self.loop.resume_next = True

    def _deactivate(self) -> None:
        self.out.answer(self.loop.deactivate())

    def _cleanup(self) -> None:
        self._teardown()
        self.loop.cleanup()

    def _shutdown(self) -> None:
        if self.loop.active:
            self._deactivate()
        self._cleanup()

    def _teardown(self) -> None:
        self.loop.active = False
        io, self._io = self._io, []
        for destroy, entity in reversed(io):
            destroy(entity)
        self.callbacks = {}
        self.out.destroyed()
        self.loop.tick = None

    # -- callbacks ----------------------------------------------------------------------

    def _subscribe(self, topic, decode, take) -> None:
        """Subscribe raw bytes of a topic: ``decode`` them, ``take`` the result, answer."""
        loop, answer = self.loop, self.out.answer

        def callback(data: bytes) -> None:
            try:
                r = decode(data)
            except Rejected as exc:
                loop.reject(*exc.args)
                return
            answer(take(r))
        self.callbacks[topic.name] = cb = guarded(callback, self._on_error, topic.name)
        self._io.append((self.destroy_subscription, self.create_subscription(
            topic.msg_type, topic.name, cb, LOOP_QOS, raw=True)))

    def _timer(self, period: float, fn, name: str) -> None:
        self._io.append((self.destroy_timer, self.create_timer(
            period, guarded(fn, self._on_error, name))))

    def _on_error(self, name: str, exc: BaseException) -> None:
        """Count a failed callback, report it and answer like a dropout (drop the sample)."""
        self.get_logger().error(f'input or step failed, sample dropped: '
                                f'{self.loop.failed(name, exc)}', throttle_duration_sec=1.0)

    def _check_tick(self) -> None:
        """Report a tick whose inputs have not all come within ``dropout_grace``."""
        loop = self.loop      # the tick: the newest stamp an input came with, seen from here
        held = [r[0] for r in (loop.odom, loop.accel, loop.traj) if r is not None]
        if held and (loop.tick is None or loop.tick[0] < max(held)):
            loop.clock(max(held))
        why = loop.overdue(time.monotonic(), self.p['dropout_grace'])
        if why is not None:
            self.get_logger().warning(why, throttle_duration_sec=5.0)

    def _check_watchdog(self) -> None:
        why = self.loop.watchdog(time.monotonic())
        if why is not None:
            self.get_logger().error(why)
            self.out.send(self.loop.time.last or 0, np.zeros(6))
            self.diagnostics.publish()

    def _report(self):
        state = self.lifecycle_state
        level, message, values = self.loop.health(time.monotonic(), state,
                                                  _STATE_TEXT.get(state, state))
        return _LEVELS[level], message, values


def main(args: Optional[list] = None) -> int:
    """Run the controller node (``ros2 run auv_nn_control controller_node``)."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
