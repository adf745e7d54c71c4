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
Recorder node: writes the loop's topics into a bag laid out as ``ros2 bag record`` writes it.

It subscribes with ``raw=True`` and writes the CDR bytes as received (`BagWriter`: metadata.yaml
version 9 with the publishers' offered QoS, and ``<bag>_0.mcap``); the bag's clock
(``stamp_source``), loss counting and closing are `auv_nn_control.bags.recorder_core`'s.
Start-up: the parameters are checked and the bag directory created first (nothing subscribed
if that fails); then every topic of known type is subscribed before anything else and the log
says ``subscribed to N topics``, so a plant waiting for the recorder starts step 0 only then.
Types come from the graph (polled on a steady timer), else ``topic_types``, else
``DEFAULT_TYPES``. ``ns/*`` records every topic under ``ns`` as it appears, except a lifecycle
``transition_event`` (list it explicitly). No QoS event is armed (they deadlock rmw_fastrtps
under the EventsExecutor). Shutdown (SIGINT, SIGTERM): ``close()`` drains what was received
but not delivered yet (at most ``drain_timeout``) and closes the bag; after SIGKILL see
``auv-nn bag repair``. A write error: one error line, the bag closed, exit 1. Bad parameters:
one line, exit 2. An existing ``bag_path`` is refused unless ``overwrite``, and then only a bag
of ours is replaced.
"""

from datetime import datetime
from functools import partial
import time
from typing import Dict, List, Optional

from auv_nn_control.bags.recorder_core import (
    drain, open_bag, parameter_error, RecorderError, Recording, static_types, topic_entries,
    TopicBook)
from auv_nn_control.bags.recording import default_typestore
from auv_nn_control.ros.common import Diagnostics, ERROR, OK, run_node, WARN, WindowedCounter
from auv_nn_control.ros.node_params import (
    DEFAULT_TOPICS, DEFAULT_TYPES, RECORDER_PARAMS, STAMP_SOURCES)
from auv_nn_control.ros.parameters import declare_all, ParameterError
from auv_nn_control.ros.recorder_graph import (
    incompatible_publishers, offered_qos, subscription_qos, take_publishers, taker, typed)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.task import Future

__all__ = ['DEFAULT_TOPICS', 'DEFAULT_TYPES', 'RECORDER_PARAMS', 'RecorderError', 'RecorderNode',
           'STAMP_SOURCES', 'main']

_NO_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)
_LEVELS = {'ok': OK, 'warn': WARN, 'error': ERROR}


class RecorderNode(Node):
    """Record topics into a rosbag2 MCAP bag; the parameters are `RECORDER_PARAMS`."""

    def __init__(self, node_name: str = 'recorder', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.rec: Optional[Recording] = None
        self._warned = set()
        self._context_down = False
        self.done_future = Future()   # completes when a write error stops the recording
        try:
            self._setup()
        except ParameterError as exc:
            self._abort()
            raise parameter_error(str(exc)) from None
        except ValueError:
            self._abort()
            raise
        except BaseException:
            interrupted = not self.context.ok()
            self._abort()
            if interrupted:     # SIGINT or SIGTERM while starting: what came in is kept
                raise ExternalShutdownException() from None
            raise

    def _abort(self) -> None:
        self.close()
        super().destroy_node()

    def _setup(self) -> None:
        p = declare_all(self, RECORDER_PARAMS)
        self._typestore = default_typestore()
        self._depth, self._drain_timeout = p['qos_depth'], p['drain_timeout']
        self._window, self._stamp_source = p['warn_window'], p['stamp_source']
        self._static_types = static_types(DEFAULT_TYPES, p['topic_types'], self._resolve)
        names, self._prefixes = topic_entries(p['topics'], self._resolve)
        path = p['bag_path'] or datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        bag = open_bag(path, p['overwrite'], self._typestore, p['chunk_size'],
                       p['max_chunk_age'])
        self.rec = Recording(bag, self._stamp_source == 'header', self._log,
                             lambda t: offered_qos(self, t), self._stopped)
        self.rec.topics.update((n, self._book(n)) for n in names)
        # Called at once, with the context's lock held, if the context is already down.
        self.context.on_shutdown(self._on_context_shutdown)
        # Subscriptions first: nothing else exists until every known topic is subscribed.
        self._discover()
        subscribed = sorted(self.subscribed())
        self._log().info(
            f'subscribed to {len(subscribed)} topics ({", ".join(subscribed)})'
            + (f', and to {", ".join(p + "*" for p in self._prefixes)} as they appear'
               if self._prefixes else '')
            + f'; recording to {bag.path} (clock: {self._stamp_source})')
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(p['discovery_period'], self._discover,
                                                  clock=steady)
        self._flush_timer = self.create_timer(min(1.0, p['max_chunk_age']), self.rec.flush,
                                              clock=steady)
        self._started = time.monotonic()
        self.diagnostics = Diagnostics(
            self, report=self._report, topic='bag',
            stamp=(lambda: self.rec.latest) if self._stamp_source == 'header' else None)

    bag_path = property(lambda self: self.rec.bag.path, doc='Bag directory.')
    message_count = property(lambda self: self.rec.message_count, doc='Messages written.')
    counts = property(lambda self: {t.name: t.received for t in self.rec.topics.values()},
                      doc='Messages written per resolved topic name.')
    failed = property(lambda self: self.rec.bag.failed if self.rec is not None else None,
                      doc='Why recording stopped (a write error), or None.')
    exit_status = property(lambda self: 1 if self.failed else 0, doc='Of main(): 1 if failed.')

    def missing(self, recent: bool = True) -> Dict[str, int]:
        """Return topic -> messages missing between grid stamps (in the last warn_window s)."""
        return self.rec.missing(recent)

    def subscribed(self) -> Dict[str, str]:
        """Return resolved topic name -> type of every topic subscribed so far."""
        return {t.name: t.msgtype for t in self.rec.topics.values()
                if t.subscription is not None}

    def record_in_process(self, publishers) -> List[str]:
        """Record what ``publishers`` of this process publish, at the call (`take_publishers`)."""
        kind, rec = partial(typed, self._typestore, warn=self._warn_once), self.rec
        return take_publishers(self, rec, publishers, self._prefixes, self._book, kind,
                               partial(rec.receive, now_ns=self._now_ns), self._warn_once)

    def close(self) -> None:
        """Write what was received but not taken yet (``drain_timeout``), then close the bag."""
        rec = self.rec
        drained = self._drain() if rec is not None and not (rec.closed or rec.stopped) else 0
        if drained:
            self._log().info(f'wrote {drained} messages received before shutdown')
        self.close_bag()

    def close_bag(self) -> None:
        """Stop recording and write the bag's summary and metadata.yaml; idempotent."""
        if self.rec is not None:
            self.rec.close()

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close_bag()
        super().destroy_node()

    def _stopped(self) -> None:
        self.done_future.done() or self.done_future.set_result(True)

    def _log(self):
        # After a signal the context is down and /rosout gone: log to the console only, under
        # a name that is not the node's (the node's name would still try /rosout).
        if not self._context_down and self.context.ok():
            return self.get_logger()
        return get_logger(self.get_logger().name + '.bag')

    def _on_context_shutdown(self) -> None:
        self._context_down = True
        self.close_bag()

    def _resolve(self, name: str, param: str) -> str:
        try:
            return self.resolve_topic_name(name)
        except RuntimeError as exc:  # rclpy's RCLError for an invalid name
            raise RecorderError(f'parameter {param}: invalid topic name {name!r}: {exc}') from None

    def _book(self, name: str) -> TopicBook:
        return TopicBook(name, WindowedCounter(self._window))

    def _discover(self) -> None:
        """Subscribe to topics whose type the graph (or the static table) now tells."""
        rec = self.rec
        if rec.closed or rec.stopped:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic, msgtype, source in rec.discover(graph, self._prefixes, self._static_types,
                                                   self._book, self._warn_once):
            if source == 'graph' and not topic.in_bag:
                topic.offered = self.get_publishers_info_by_topic(topic.name)
            if msgtype is not None and not topic.local:
                self._subscribe(topic, msgtype, source)

    def _warn_once(self, text: str) -> None:
        # rclpy's ``once=True`` is per call site, not per message: keep our own set.
        if text not in self._warned:
            self._warned.add(text)
            self.get_logger().warning(text)

    def _subscribe(self, topic: TopicBook, msgtype: str, source: str) -> None:
        if topic.subscription is not None:
            self.get_logger().warning(
                f'{topic.name}: replacing the {topic.source} type {topic.msgtype} by the '
                f'{source} type {msgtype}')
            self.destroy_subscription(topic.subscription)
            topic.subscription = None
        msg_class = typed(self._typestore, topic, msgtype, source, self._warn_once)
        if msg_class is None:
            return
        qos = subscription_qos(self, topic.name, self._depth)
        topic.reliable = qos.reliability == ReliabilityPolicy.RELIABLE
        topic.subscription = self.create_subscription(
            msg_class, topic.name, partial(self.rec.receive, topic, now_ns=self._now_ns), qos,
            event_callbacks=_NO_EVENTS, raw=True)
        self.get_logger().debug(f'subscribed to {topic.name} [{msgtype}] ({source})')

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _drain(self) -> int:
        """Take and write what the subscriptions hold, until quiet or ``drain_timeout``."""
        takers = [(t, taker(t.subscription)) for t in self.rec.topics.values()
                  if t.subscription is not None]
        return drain(takers, lambda t, data: self.rec.receive(t, data, self._now_ns),
                     self._drain_timeout, lambda: self.rec.stopped)

    def _report(self) -> tuple:
        incompatible = 0 if self.failed else incompatible_publishers(
            self, self.rec.topics.values(), self._warn_once)
        level, message, values = self.rec.report(incompatible, self._window,
                                                 time.monotonic() - self._started)
        return _LEVELS[level], message, values


def main(args=None) -> int:
    """Run the recorder: exit 0, 2 for a bad parameter, 1 after a write error."""
    return run_node(RecorderNode, args, done_attr='done_future', name='recorder_node')


if __name__ == '__main__':
    raise SystemExit(main())
