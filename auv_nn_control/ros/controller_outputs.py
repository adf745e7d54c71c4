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
The controller's publishers: ``wrench`` and the telemetry under ``controller/``.

Telemetry (one message each on the steps `auv_nn_control.core.telemetry.TelemetryGate` lets
through: by default the first step of each 10 ms of the stamps, 100 Hz, ``telemetry_rate``;
every ``telemetry_decimation``-th step of those):

- ``controller/u_ff``, ``controller/u_pd``, ``controller/u_nn`` (geometry_msgs/WrenchStamped,
  frame = world frame): the feed-forward, PD and NN (lpnn) or switching (smc) terms as
  generalised forces in eta coordinates; the body wrench is ``J^T (u_ff + u_pd + u_nn)``;
- ``controller/tau_cmd`` (WrenchStamped, body frame): the wrench before the limits;
- ``controller/error`` (geometry_msgs/TwistStamped): linear = position error e_1..3 (m),
  angular = Euler-angle error e_4..6 (rad);
- ``controller/s`` (TwistStamped): the combined error s (m/s, rad/s);
- ``controller/weights`` (std_msgs/Float64MultiArray): ``[t, ||W[:, x]||, ..., ||W[:, yaw]||,
  saturated, adapted]``.

``wrench`` is an ordinary publisher (inactive, each odom is answered with zero); the
telemetry publishers are lifecycle publishers, silent unless active.  Lock-step: the first
answer waits until ``wrench`` (``wait_for_subscribers``) and each telemetry topic
(``wait_for_telemetry_subscribers``) have their subscribers, so they all get step 0.
"""

import math

from auv_nn_control.core.telemetry import TelemetryGate
from auv_nn_control.ros.common import is_read, publish_if_read
from auv_nn_control.ros.conversions import array_codec, twist_codec, wrench_codec
from auv_nn_control.ros.guard import guarded
from auv_nn_control.ros.interfaces import LOOP_QOS, TELEMETRY, WEIGHTS_LAYOUT, WRENCH
import numpy as np

__all__ = ['Outputs']


class Outputs:
    """
    The publishers of a controller node (parameters in ``node.p``).

    ``loop`` (a `auv_nn_control.core.stepper.Stepper`) gives the step count and counts
    unsent telemetry.
    """

    def __init__(self, node, loop, on_error):
        self.node, self.loop, self.on_error = node, loop, on_error
        p = node.p
        self._body = wrench_codec(p['body_frame'])
        self._world = wrench_codec(p['world_frame'])
        self._twist = twist_codec(p['world_frame'])
        self._weights = array_codec(len(WEIGHTS_LAYOUT))
        self.wrench = None
        self.tele = {}
        self.gate = TelemetryGate()
        self._held = self._timer = self._sent = None
        self._released = not (p['mode'] == 'lockstep' and (
            p['wait_for_subscribers'] or p['wait_for_telemetry_subscribers']))

    def create(self, telemetry: bool) -> list:
        """Create the publishers; return ``(destroy, publisher)`` of each."""
        node = self.node
        self.wrench = node.create_publisher(WRENCH.msg_type, WRENCH.name, LOOP_QOS)
        self.tele = {t.name.rpartition('/')[2]: node.create_lifecycle_publisher(
            t.msg_type, t.name, LOOP_QOS) for t in TELEMETRY} if telemetry else {}
        return [(node.destroy_publisher, self.wrench)] + [
            (node.destroy_lifecycle_publisher, p) for p in self.tele.values()]

    def destroyed(self) -> None:
        """Forget the publishers (destroyed) and a held first answer."""
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
        self._held = self._timer = self._sent = None
        self.wrench = None
        self.tele = {}
        self.gate.reset()

    def send(self, t_ns: int, tau) -> None:
        """Publish a wrench stamped ``t_ns``."""
        self.wrench.publish(self._body.encode(t_ns, tau))

    def early(self, t_ns: int, tau) -> None:
        """Send a step's wrench as soon as it is known (`Stepper.early`), unless held."""
        if self._released and self._held is None and self.wrench is not None:
            self.send(t_ns, tau)
            self._sent = t_ns

    def answer(self, r) -> None:
        """Publish ``(t_ns, tau, output)``, or nothing for None."""
        if r is None:
            return
        if r[2] is None:
            self.send(r[0], r[1])
        elif self._held is not None or not self._released:
            self._held = r
            if self._timer is None:
                self._timer = self.node.create_timer(
                    0.01, guarded(self.release, self.on_error, 'timer:release'))
            self.release()
        else:
            self._emit(r)

    def _emit(self, r) -> None:
        t_ns, tau, out = r
        if self._sent != t_ns:
            self.send(t_ns, tau)
        self._sent = None
        p = self.node.p
        if self.tele and self.gate.due(self.loop.counts['steps'], t_ns, p['telemetry_rate'],
                                       p['telemetry_decimation']):
            self.telemetry(t_ns, out)

    def release(self) -> None:
        """Send the held first answer once wrench and the telemetry have their subscribers."""
        if self.wrench is None:
            return
        p = self.node.p
        if self.wrench.get_subscription_count() < p['wait_for_subscribers'] or any(
                pub.get_subscription_count() < p['wait_for_telemetry_subscribers']
                for pub in self.tele.values()):
            return
        self._released = True
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
            self._timer = None
        if self._held is not None:
            held, self._held = self._held, None
            self._emit(held)

    def telemetry(self, t_ns: int, out) -> None:
        """Publish the telemetry of one step (nothing if any of it is not finite)."""
        # The sum is non-finite if any entry is (or if they overflow: then not sent either).
        if not math.isfinite(np.concatenate((out.u_ff, out.u_pd, out.u_nn, out.tau_cmd, out.e,
                                             out.s, out.weight_norms)).sum()):
            self.loop.reject('rejected_nonfinite',
                             'telemetry of this step is not finite; not sent')
            return
        tele = self.tele
        if not tele['weights'].is_activated:
            return      # lifecycle publishers: silent unless active
        # Only topics something reads: a message no reader matches goes nowhere.
        for name, codec, values in (('u_ff', self._world, out.u_ff),
                                    ('u_pd', self._world, out.u_pd),
                                    ('u_nn', self._world, out.u_nn),
                                    ('tau_cmd', self._body, out.tau_cmd),
                                    ('error', self._twist, out.e), ('s', self._twist, out.s)):
            publish_if_read(tele[name], codec.encode(t_ns, values))
        if is_read(tele['weights']):
            weights = [t_ns / 1_000_000_000] + out.weight_norms.tolist()
            weights += [float(out.saturated), float(out.adapted)]
            publish_if_read(tele['weights'], self._weights.encode(None, weights))
