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

"""Pieces every node of the package shares: diagnostics, the Jazzy main() and executors."""

from collections import deque
import gc
import os
import re
import signal
import sys
import time
import traceback
from typing import Callable, Deque, List, Optional

from auv_nn_control.ros.interfaces import DIAGNOSTICS, DIAGNOSTICS_QOS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher

__all__ = [
    'is_read', 'log_at', 'publish_if_read',
    'Diagnostics', 'WindowedCounter', 'make_executor', 'run_node',
    'OK', 'WARN', 'ERROR',
]

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def log_at(logger, level: str, text: str) -> None:
    """
    Log ``text`` at a level chosen at run time (``info``, ``warning``, ``error``, ``debug``).

    rclpy keeps one severity per call site and raises ValueError ("Logger severity cannot be
    changed between calls") when one line logs at two levels, so each level has its own line.
    """
    if level == 'error':
        logger.error(text)
    elif level in ('warning', 'warn'):
        logger.warning(text)
    elif level == 'debug':
        logger.debug(text)
    else:
        logger.info(text)


def publish_if_read(pub, data) -> None:
    """
    Publish ``data`` on ``pub`` if anything reads it.

    A reader is a matched subscription, or a recorder of this process that takes the
    publisher's messages (``pub.in_process``, `auv_nn_control.ros.recorder_graph.
    take_publishers`).  A plain publish, without a lifecycle publisher's per-call check (its
    caller looks at the state once).
    """
    if getattr(pub, 'in_process', False):
        pub.publish(data)
    elif pub.get_subscription_count():
        Publisher.publish(pub, data)


def is_read(pub) -> bool:
    """Whether `publish_if_read` would publish on ``pub`` now (build a message only then)."""
    return getattr(pub, 'in_process', False) or pub.get_subscription_count() > 0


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


class WindowedCounter:
    """
    Count events over the last ``window`` seconds, for a WARN that clears when they stop.

    Events are kept in ``buckets`` bins of ``window / buckets`` seconds each, so memory is
    constant at any event rate and ``recent()`` is exact to one bin. The clock is
    ``time.monotonic`` unless given (a lock-step node may pass simulated seconds).

    Parameters
    ----------
    window : float
        Length of the window, s (> 0).
    buckets : int
        Number of bins (>= 1).
    clock : callable, optional
        Returns the current time in seconds.

    Examples
    --------
    >>> c = WindowedCounter(10.0)
    >>> c.add()              # one rejected input
    >>> c.recent(), c.total  # (1, 1); ten seconds later: (0, 1)
    (1, 1)

    """

    def __init__(self, window: float = 10.0, buckets: int = 10,
                 clock: Optional[Callable[[], float]] = None) -> None:
        if not window > 0.0 or int(buckets) < 1:
            raise ValueError(f'WindowedCounter: window must be > 0 and buckets >= 1, got '
                             f'{window!r}, {buckets!r}')
        self.window = float(window)
        self._width = self.window / int(buckets)
        self._clock = clock or time.monotonic
        self._bins: Deque[List[int]] = deque()   # [bin index, count], oldest first
        self.total = 0

    def add(self, n: int = 1) -> None:
        """Count ``n`` events now."""
        if n <= 0:
            return
        index = int(self._clock() // self._width)
        if self._bins and self._bins[-1][0] == index:
            self._bins[-1][1] += n
        else:
            self._bins.append([index, n])
        self.total += n
        self._prune(index)

    def recent(self) -> int:
        """Return the number of events in the last ``window`` seconds."""
        self._prune(int(self._clock() // self._width))
        return sum(count for _, count in self._bins)

    def _prune(self, index: int) -> None:
        oldest = index - int(round(self.window / self._width)) + 1
        while self._bins and self._bins[0][0] < oldest:
            self._bins.popleft()


class Diagnostics:
    """
    Publish a node's health on ``/diagnostics`` at a fixed wall-clock period.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that publishes.
    name : str, optional
        Status name as given; ``'<node name>: <topic>'`` when ``topic`` is given instead.
    report : callable
        Returns ``(level, message, values)`` with ``values`` a dict of strings.
    period : float
        Seconds between reports (wall clock).
    topic : str, optional
        What the status is about (``odom``, ``wrench``, ``bag``...), for the status name.
    stamp : callable, optional
        Returns the time to stamp the array with, ns: the node's latest simulated time, so that
        /diagnostics runs on the same clock as the data in a bag. ``None`` from it means no
        simulated time yet and stamps 0. If omitted, the node clock stamps (wall time, or
        /clock under ``use_sim_time``).
    hardware_id : str, optional
        The vehicle name; if omitted, the node's ``vehicle_name`` parameter if it has one, else
        empty.

    """

    def __init__(self, node: Node, name: Optional[str] = None,
                 report: Optional[Callable[[], tuple]] = None, period: float = 1.0, *,
                 topic: Optional[str] = None, stamp: Optional[Callable[[], Optional[int]]] = None,
                 hardware_id: Optional[str] = None):
        if report is None:
            raise TypeError('Diagnostics: report is required')
        if name is None:
            name = f'{node.get_name()}: {topic or node.get_name()}'
        if hardware_id is None:
            hardware_id = (str(node.get_parameter('vehicle_name').value)
                           if node.has_parameter('vehicle_name') else '')
        self.node = node
        self.name = name
        self.hardware_id = hardware_id
        self.report = report
        self.stamp = stamp
        # No QoS event armed: under the EventsExecutor rmw_fastrtps can deadlock in them.
        self.pub = node.create_publisher(
            DIAGNOSTICS.msg_type, DIAGNOSTICS.name, DIAGNOSTICS_QOS,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))
        self.timer = node.create_timer(period, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.published = 0

    def stamp_ns(self) -> int:
        """Return the stamp the next report gets, ns."""
        if self.stamp is None:
            return self.node.get_clock().now().nanoseconds
        t_ns = self.stamp()
        return 0 if t_ns is None else int(t_ns)

    def publish(self) -> DiagnosticArray:
        """Publish one report now and return it."""
        level, message, values = self.report()
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.stamp_ns(), 1_000_000_000)
        status = DiagnosticStatus(level=level, name=self.name, message=message,
                                  hardware_id=self.hardware_id)
        status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        msg.status = [status]
        self.pub.publish(msg)
        self.published += 1
        return msg


class _Stopped(Exception):
    """A signal asked the spin to end (raised by `_StopOnSignal` outside every callback)."""


class _StopOnSignal:
    """
    The executor a custom ``spin`` gets: ``spin_once`` ends the spin once a signal came.

    The check runs before and after the real ``spin_once``, never inside a callback, so the
    spin ends between callbacks, with the context still valid.
    """

    def __init__(self, executor, stop: list) -> None:
        self._executor = executor
        self._stop = stop

    def spin_once(self, timeout_sec: Optional[float] = None) -> None:
        if self._stop:
            raise _Stopped()
        self._executor.spin_once(timeout_sec=timeout_sec)
        if self._stop:
            raise _Stopped()

    def __getattr__(self, name):
        return getattr(self._executor, name)


def _one_line(text: str, limit: int = 400) -> str:
    text = ' '.join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _rcl_message(exc: BaseException) -> str:
    """Return an rcl argument error without its C source locations."""
    msg = re.sub(r', at [^,]*\.c:\d+', '', str(exc))
    return msg.replace('failed to initialize rcl: ', '')


def _param_exception_message(sources: list, exc: BaseException) -> str:
    """One line for an rclpy ParameterException, naming the parameter and its source."""
    msg = str(exc)
    name = msg.rsplit(': ', 1)[-1]
    # The node is not built yet and runs alone in its process: the last entry that names
    # the parameter is the one rcl applied.
    origins = [s.origin for s in sources if s.name == name]
    where = f'{origins[-1]}: ' if origins else ''
    return f'{where}{name}: {msg}'


def run_node(factory: Callable[..., Node], args: Optional[List[str]] = None,
             executor: str = 'events', done_attr: Optional[str] = None,
             spin: Optional[Callable] = None, name: Optional[str] = None) -> int:
    """
    Run one node in the Jazzy form: init, spin, handle signals, destroy, shut down.

    Bad input (a params file that is missing or not YAML, a malformed ``--ros-args``, a
    parameter of the wrong type or out of range, a name the node does not have, a ValueError
    from ``factory``) is printed as one line ``<name>: error: <source>: <parameter>: <rule>``
    and gives exit status 2 (with ``AUV_NN_DEBUG=1`` also the traceback); ``name`` defaults
    to the executable's name.  SIGINT and SIGTERM
    end the spin between two callbacks: the executor stops, the node is closed (its ``close``
    method, if any) and destroyed while the context is still valid, and the status is 0.
    Once the node is built, the start-up heap is frozen out of the collector (`_freeze_heap`).

    With ``done_attr`` naming a Future of the node, spinning ends when it completes (a plant
    with a finite duration); ``spin(node, executor)`` replaces the spin loop altogether (the
    executor it gets ends the spin from ``spin_once`` once a signal came). A node's
    ``exit_status`` attribute, if set, is the status of a run that ended without an error.
    """
    argv = list(sys.argv if args is None else args)
    prog = name or (os.path.basename(argv[0]) if argv and argv[0] else 'node')

    def fail(msg: str) -> int:
        if os.environ.get('AUV_NN_DEBUG'):
            traceback.print_exc()
        print(f'{prog}: error: {_one_line(msg)}', file=sys.stderr)
        return 2

    # rclpy's own signal handlers shut the context down at once, while a callback may still be
    # publishing ("publisher's context is invalid"); these only ask the spin below to end.
    stop: list = []

    def on_signal(signum, frame):
        stop.append(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.get_default_context()
    node = ex = None
    status = 0
    try:
        node = _start(factory, argv, context)
        if stop:
            return 0
        _freeze_heap()
        ex = make_executor(kind=executor)
        ex.add_node(node)
        if spin is not None:
            spin(node, _StopOnSignal(ex, stop))
        else:
            done = getattr(node, done_attr) if done_attr else None
            while context.ok() and not stop and not (done is not None and done.done()):
                ex.spin_once(timeout_sec=0.1)
    except (_Stopped, KeyboardInterrupt, ExternalShutdownException):
        pass
    except (_StartError, ValueError) as exc:
        status = fail(str(exc))
    finally:
        _teardown(ex, node, previous)
    return status or int(getattr(node, 'exit_status', 0) or 0)


def _freeze_heap() -> None:
    """
    Collect once, then move what start-up built out of the collector's reach (``gc.freeze``).

    The modules, messages and parameters of a node are tens of thousands of objects that live
    as long as it does; a collection of the oldest generation that walks them pauses the spin
    for milliseconds, in the middle of a step.  Frozen, later collections walk only what the
    node allocates while it runs.
    """
    gc.collect()
    gc.freeze()


class _StartError(Exception):
    """Bad input found while the node starts: the one line to print."""


def _start(factory: Callable[..., Node], argv: List[str], context) -> Node:
    """Read where the overrides come from, init rclpy and build the node (`_StartError`)."""
    from auv_nn_control.ros.overrides import check_overrides, override_sources, register_sources
    from rclpy.exceptions import ParameterException
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions
    try:
        sources = override_sources(argv)
    except ValueError as exc:
        raise _StartError(str(exc)) from exc
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.UnknownROSArgsError as exc:
        raise _StartError(f'--ros-args: unknown ROS arguments {exc}') from exc
    except _rclpy.RCLError as exc:
        raise _StartError(_rcl_message(exc)) from exc
    register_sources(context, sources)
    try:
        node = factory()
        check_overrides(node)
    except ParameterException as exc:
        raise _StartError(_param_exception_message(sources, exc)) from exc
    except ValueError as exc:
        pexc = getattr(exc, 'parameter_exception', None)
        raise _StartError(str(exc) if pexc is None
                          else _param_exception_message(sources, pexc)) from exc
    return node


def _teardown(ex, node: Optional[Node], previous: dict) -> None:
    """Stop the executor, close and destroy the node, shut rclpy down, restore the handlers."""
    if ex is not None:
        ex.shutdown()
    if node is not None:
        close = getattr(node, 'close', None)
        if close is not None:
            close()
        node.destroy_node()
    rclpy.try_shutdown()
    for sig, handler in previous.items():
        signal.signal(sig, handler)
