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

"""Pieces every node of the package shares: QoS, diagnostics, the Jazzy main() and executors."""

import signal
import sys
from typing import Callable, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    'LOOP_QOS', 'CLOCK_QOS', 'Diagnostics', 'make_executor', 'run_node', 'OK', 'WARN',
    'ERROR',
]

# Reliable, keep-last with room for a second of the 1 kHz loop: nothing is dropped when a
# subscriber falls briefly behind.
LOOP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      depth=1000, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = LOOP_QOS
OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def make_executor(context=None, kind: str = 'events'):
    """
    Return an executor: ``events`` (rclpy.experimental.EventsExecutor) or ``single``.

    MultiThreadedExecutor is never used: in the Jazzy wheels it drops and delays messages.
    """
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor: must be events or single, got {kind!r}')


class Diagnostics:
    """
    Publish a node's health on ``/diagnostics`` at a fixed wall-clock period.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that publishes.
    name : str
        Status name (``auv_nn_control/<node>``).
    report : callable
        Returns ``(level, message, values)`` with ``values`` a dict of strings.
    period : float
        Seconds between reports.

    """

    def __init__(self, node: Node, name: str,
                 report: Callable[[], tuple], period: float = 1.0):
        self.node = node
        self.name = name
        self.report = report
        self.pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.timer = node.create_timer(period, self.publish)
        self.published = 0

    def publish(self) -> DiagnosticArray:
        """Publish one report now and return it."""
        level, message, values = self.report()
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        status = DiagnosticStatus(level=level, name=self.name, message=message,
                                  hardware_id=self.node.get_fully_qualified_name())
        status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        msg.status = [status]
        self.pub.publish(msg)
        self.published += 1
        return msg


def run_node(factory: Callable[..., Node], args: Optional[List[str]] = None,
             executor: str = 'events', done_attr: Optional[str] = None,
             spin: Optional[Callable] = None, name: str = 'node') -> int:
    """
    Run one node in the Jazzy form: init, spin, handle interrupts, destroy, shut down.

    ``factory`` builds the node; a ValueError from it (a bad parameter) is printed as one
    line naming ``name`` and gives exit status 2.  With ``done_attr`` naming a Future of the
    node, spinning ends when it completes (a plant with a finite duration); ``spin(node,
    executor)`` replaces the spin loop altogether (it must return when the context shuts down).
    """
    # SIGINT ends the loop below through rclpy's own handler (the context shuts down);
    # EventsExecutor.spin() would not return after that, so the loop polls the context.
    # Python's own SIGINT handler is replaced by a no-op first: a KeyboardInterrupt raised
    # inside a callback that C++ code is running aborts the process.
    previous_sigint = signal.signal(signal.SIGINT, lambda signum, frame: None)
    rclpy.init(args=args)
    context = rclpy.get_default_context()
    node = ex = None
    status = 0
    try:
        node = factory()
        ex = make_executor(kind=executor)
        ex.add_node(node)
        if spin is not None:
            spin(node, ex)
        else:
            done = getattr(node, done_attr) if done_attr else None
            while context.ok() and not (done is not None and done.done()):
                ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f'[{name}] error: {exc}', file=sys.stderr)
        status = 2
    finally:
        if ex is not None:
            ex.shutdown()
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGINT, previous_sigint)
    return status
