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
The recorder's bag logic without ROS.

What the recorder node does with the bytes it receives: one clock per bag, loss counted from
the stamps, and the bag written, flushed, drained and closed.

One clock per bag (``stamp_source``):

- ``receipt`` (default, as rosbag2): every message is logged at the node clock at receipt,
  which follows ``/clock`` when ``use_sim_time`` is true (then the whole bag is on simulated
  time) and is wall time otherwise.
- ``header``: the bag is on the clock of the messages' stamps, simulated time in this package.
  A message is logged at its ``header.stamp`` (or the ``Time`` it starts with, as
  ``rosgraph_msgs/Clock``), zero included (lock-step starts at t = 0). Messages without a
  stamp, and every ``diagnostic_msgs/DiagnosticArray`` (its publishers may stamp with any
  clock), are logged at the latest stamp seen so far; those that arrive before the first
  stamp are held (up to ``HOLD_LIMIT``) and logged at the first stamp. In lock-step this makes
  the bag independent of the order in which the executor serves the topics.

Loss is counted without middleware events (under the EventsExecutor the message-lost event
deadlocks rmw_fastrtps, ros2/rmw_implementation PR 278): for each stamped topic whose stamps
lie on a grid (every increment an exact multiple of the smallest, as the loop's steps), a
missing grid point is a missing message; whether the publisher or the recorder lost it, the
bag lacks it.

A write error (a full disk) stops the recording with one error line; the bag is then closed
with what is on disk (summary and ``metadata.yaml`` included).
"""

import re
import struct
import time
from typing import Callable, Dict, List, Optional, Tuple

from auv_nn_control.bags.recording import BagError, BagWriter
from auv_nn_control.outputs import OutputError, prepare_bag_dir

__all__ = ['HOLD_LIMIT', 'QUIET', 'Recording', 'RecorderError', 'TopicBook', 'drain',
           'normalize_type', 'open_bag', 'parameter_error', 'stamp_reader', 'static_types', 'tap',
           'topic_entries']

#: Messages held before the first stamp in ``header`` mode; beyond, they are logged at 0.
HOLD_LIMIT = 10_000
#: Draining at shutdown ends when no message came for this long, s.
QUIET = 0.3

_STAMP_FIELD_TYPES = ('std_msgs/Header', 'builtin_interfaces/Time')


class RecorderError(ValueError):
    """A recorder parameter is invalid; the message names the parameter and the rule."""


def parameter_error(text: str) -> RecorderError:
    """Return ``[<origin>: ]parameter <name>: <rule>`` of ``[<origin>: ]<name>: <rule>``."""
    m = re.match(r'(?:(.+?): )?([A-Za-z_][\w.]*): (.*)$', text, re.S)
    if m is None:
        return RecorderError(f'parameter {text}')
    origin, name, rule = m.groups()
    return RecorderError(f'{origin + ": " if origin else ""}parameter {name}: {rule}')


def normalize_type(name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/msg/Type`` or ``pkg/Type``, else raise ValueError."""
    parts = name.strip().split('/')
    if len(parts) == 2 and all(parts):
        return f'{parts[0]}/msg/{parts[1]}'
    if len(parts) == 3 and all(parts) and parts[1] == 'msg':
        return name.strip()
    raise ValueError(f'{name!r} is not a message type (expected pkg/msg/Type)')


def static_types(defaults: Dict[str, str], entries: List[str],
                 resolve: Callable[[str, str], str]) -> Dict[str, Tuple[str, str]]:
    """Return resolved name -> (type, source) from the defaults and ``topic=pkg/msg/Type``."""
    table = {resolve(k, 'topics'): (v, 'DEFAULT_TYPES') for k, v in defaults.items()}
    for entry in entries:
        name, sep, msgtype = entry.partition('=')
        if not sep or not name.strip():
            raise RecorderError(f'parameter topic_types: entry {entry!r} is not of the form '
                                'topic=pkg/msg/Type')
        try:
            msgtype = normalize_type(msgtype)
        except ValueError as exc:
            raise RecorderError(f'parameter topic_types: entry {entry!r}: {exc}') from None
        table[resolve(name.strip(), 'topic_types')] = (msgtype, 'topic_types')
    return table


def topic_entries(entries: List[str], resolve: Callable[[str, str], str]) -> tuple:
    """Return the resolved topic names and the ``ns/`` prefixes of ``ns/*`` entries."""
    names: List[str] = []
    prefixes: List[str] = []
    for entry in (e.strip() for e in entries):
        if entry.endswith('/*'):
            prefix = resolve(entry[:-2] or '/', 'topics').rstrip('/') + '/'
            if prefix not in prefixes:
                prefixes.append(prefix)
            continue
        name = resolve(entry, 'topics')
        if name not in names:
            names.append(name)
    if not names and not prefixes:
        raise RecorderError('parameter topics is empty: nothing to record')
    return names, prefixes


def open_bag(path: str, overwrite: bool, typestore, chunk_size: int,
             max_chunk_age: float) -> BagWriter:
    """Create the bag directory (`prepare_bag_dir`) and open the bag; RecorderError if not."""
    try:
        prepare_bag_dir(path, overwrite, what='parameter bag_path')
        return BagWriter(path, typestore=typestore, chunk_size=chunk_size,
                         max_chunk_age=max_chunk_age)
    except OutputError as exc:
        raise RecorderError(str(exc).replace('pass --overwrite', 'set overwrite:=true')
                            ) from None
    except BagError as exc:
        raise RecorderError(f'parameter bag_path: {exc}') from None


def stamp_reader(msg_class):
    """
    Return a function reading the leading stamp of a CDR message, or None if it has none.

    Types whose first field is a ``std_msgs/Header`` or a ``builtin_interfaces/Time`` start,
    after the 4-byte CDR encapsulation header, with ``int32 sec, uint32 nanosec``.
    """
    fields = msg_class.get_fields_and_field_types()
    if next(iter(fields.values()), None) not in _STAMP_FIELD_TYPES:
        return None
    little, big = struct.Struct('<iI'), struct.Struct('>iI')

    def read(data: bytes) -> Optional[int]:
        if len(data) < 12:
            return None
        sec, nanosec = (little if data[1] & 1 else big).unpack_from(data, 4)
        t_ns = sec * 1_000_000_000 + nanosec
        return t_ns if t_ns >= 0 else None

    return read


class TopicBook:
    """Book-keeping of one recorded topic; ``missing`` counts lost grid points (``add(n)``)."""

    __slots__ = ('name', 'msgtype', 'source', 'subscription', 'stamp', 'reliable', 'received',
                 'incompatible', 'in_bag', 'offered', 'last_stamp', 'step', 'missing', 'local')

    def __init__(self, name: str, missing) -> None:
        self.name = name
        self.msgtype: Optional[str] = None
        self.source = ''
        self.subscription = None
        self.stamp = None                 # reads the leading stamp, None if the type has none
        self.reliable = True
        self.received = 0
        self.incompatible = 0
        self.in_bag = False
        self.offered: list = []           # publishers' endpoint infos at the last graph poll
        self.last_stamp: Optional[int] = None
        self.step: Optional[int] = None   # smallest stamp increment seen, ns
        self.missing = missing
        self.local = False                # fed by publishers of this process, not subscribed

    def count_gap(self, t_ns: int) -> None:
        """Count the grid points missing between the previous stamp and ``t_ns``."""
        last = self.last_stamp
        if last is not None and t_ns <= last:
            return                        # a repeat or an older stamp: not a gap
        self.last_stamp = t_ns
        if last is None:
            return
        delta = t_ns - last
        if self.step is None or delta < self.step:
            self.step = delta
        elif delta > self.step and delta % self.step == 0:
            self.missing.add(delta // self.step - 1)


class Recording:
    """
    Write what the recorder receives into a bag on one clock.

    Parameters
    ----------
    bag : BagWriter
        The open bag.
    header_clock : bool
        True for ``stamp_source`` header, False for receipt.
    logger : callable
        Returns the logger to use now (``error`` and ``info``).
    offered : callable
        ``offered(topic)`` returns the offered QoS profiles of a topic's publishers.
    on_stop : callable, optional
        Called once when a write error stops the recording.

    """

    def __init__(self, bag: BagWriter, header_clock: bool, logger: Callable,
                 offered: Callable, on_stop: Optional[Callable[[], None]] = None) -> None:
        self.bag = bag
        self.on_stop = on_stop
        self.header_clock = header_clock
        self.logger = logger
        self.offered = offered
        self.topics: Dict[str, TopicBook] = {}
        self.latest: Optional[int] = None
        self.held: List[Tuple[TopicBook, bytes]] = []
        self.stopped = self.closed = False

    @property
    def message_count(self) -> int:
        """Messages written in total."""
        return sum(t.received for t in self.topics.values())

    def receive(self, topic: TopicBook, data: bytes, now_ns: Callable[[], int]) -> None:
        """Log one message on the bag's clock (``now_ns()`` is the receipt time)."""
        if self.closed or self.stopped:
            return
        stamp = topic.stamp(data) if topic.stamp is not None else None
        if stamp is not None:
            topic.count_gap(stamp)
        if not self.header_clock:
            self.write(topic, now_ns(), data)
            return
        if stamp is None:
            if self.latest is None and len(self.held) < HOLD_LIMIT:
                self.held.append((topic, bytes(data)))
                return
            stamp = 0 if self.latest is None else self.latest
        elif self.latest is None or stamp > self.latest:
            self.latest = stamp
            if self.held:
                self.write_held(stamp)
        self.write(topic, stamp, data)

    def write_held(self, t_ns: int) -> None:
        """Write the held messages at ``t_ns``."""
        held, self.held = self.held, []
        for topic, data in held:
            self.write(topic, t_ns, data)

    def write(self, topic: TopicBook, t_ns: int, data: bytes) -> None:
        """Write one message (its topic enters the bag with the first); a write error stops."""
        if self.stopped:
            return
        try:
            if not topic.in_bag:
                self.bag.add_topic(topic.name, topic.msgtype,
                                   offered_qos_profiles=self.offered(topic))
                topic.in_bag = True
            self.bag.write(topic.name, t_ns, data)
        except BagError as exc:
            self.stop(exc)
            return
        topic.received += 1

    def stop(self, exc: BagError) -> None:
        """Stop recording after a write error: one error line."""
        if not self.stopped:
            self.stopped = True
            self.logger().error(str(exc))
            if self.on_stop is not None:
                self.on_stop()

    def flush(self) -> None:
        """Close the pending chunk if due; a write error stops."""
        if self.closed or self.stopped:
            return
        try:
            self.bag.flush()
        except BagError as exc:
            self.stop(exc)

    def close(self) -> None:
        """Stop recording and write the bag's summary and metadata.yaml; idempotent."""
        if self.closed:
            return
        self.closed = True
        self.write_held(0 if self.latest is None else self.latest)
        bag = self.bag
        try:
            bag.close()
        except BagError as exc:
            self.logger().error(str(exc))
            return
        lost = f' ({bag.dropped} dropped after the write error)' if bag.failed else ''
        self.logger().info(f'closed {bag.path}: {bag.message_count} messages{lost}')

    def book_of(self, name: str, prefixes: List[str],
                book: Callable[[str], TopicBook]) -> Optional[TopicBook]:
        """
        Return the book of a recorded topic, None if not recorded.

        A topic under a prefix (``ns/*``) gets its book (``book(name)``) the first time, unless
        it is a lifecycle ``transition_event``.
        """
        topic = self.topics.get(name)
        if (topic is None and any(name.startswith(p) for p in prefixes)
                and not name.endswith('/transition_event')):
            topic = self.topics[name] = book(name)
        return topic

    def discover(self, graph: Dict[str, List[str]], prefixes: List[str],
                 static: Dict[str, Tuple[str, str]], book: Callable[[str], TopicBook],
                 warn: Callable[[str], None]) -> List[Tuple[TopicBook, Optional[str], str]]:
        """
        Return ``(topic, type, source)`` of the topics to subscribe now (type None: none).

        ``graph`` maps topic names to types; a topic under a prefix (``ns/*``) is added as it
        appears, but never a lifecycle ``transition_event``. The graph's type wins over a
        static one (``static``: name -> (type, source)) unless the topic is in the bag already.
        Every topic the graph shows is returned with source ``graph``.
        """
        for name in graph:
            self.book_of(name, prefixes, book)
        out = []
        for topic in list(self.topics.values()):
            types = graph.get(topic.name)
            if types:
                guess = static.get(topic.name, (None, ''))[0]
                msgtype = guess if guess in types else types[0]
                if len(types) > 1:
                    warn(f'{topic.name} has several types {types}; recording {msgtype}')
                keep = topic.msgtype == msgtype or (topic.in_bag and topic.msgtype)
                out.append((topic, None if keep else msgtype, 'graph'))
            elif topic.subscription is None and topic.name in static and not topic.local:
                out.append((topic, *static[topic.name]))
        return out

    def missing(self, recent: bool = True) -> Dict[str, int]:
        """Return topic -> messages missing between grid stamps (recent window or in all)."""
        return {t.name: (t.missing.recent() if recent else t.missing.total)
                for t in self.topics.values() if t.missing.total}

    def report(self, incompatible: int, window: float, waited: float) -> tuple:
        """Return ``(level, message, values)``, level 'ok', 'warn' or 'error'."""
        missing = sum(self.missing().values()) if not self.bag.failed else 0
        values = {'bag_path': str(self.bag.path),
                  'clock': 'header' if self.header_clock else 'receipt',
                  'messages_written': self.message_count, 'messages_missing_recent': missing,
                  'messages_missing_total': sum(self.missing(recent=False).values()),
                  'incompatible_publishers': incompatible if not self.bag.failed else 0}
        values.update((f'count {t.name}', t.received)
                      for t in sorted(self.topics.values(), key=lambda t: t.name))
        if self.bag.failed:
            return 'error', f'recording stopped: {self.bag.failed}', values
        books = self.topics.values()
        waiting = sorted(t.name for t in books if t.msgtype is None)
        unrecordable = sorted(t.name for t in books if t.source == 'unrecordable')
        values.update(topics_waiting=', '.join(waiting),
                      topics_unrecordable=', '.join(unrecordable))
        if missing or incompatible or unrecordable:
            return 'warn', (f'{missing} messages missing in the last {window:g} s, '
                            f'{incompatible} incompatible publishers, {len(unrecordable)} '
                            'topics of unknown definition'), values
        if waiting and waited > 5.0:
            return 'warn', f'{len(waiting)} topics without a known type', values
        return 'ok', f'recording {self.message_count} messages', values


def tap(send: Callable, topic: TopicBook, receive: Callable, active: Callable[[], bool],
        serialize: Callable, warn: Callable[[str], None]) -> Callable:
    """
    Return a ``publish(msg)`` that sends with ``send`` and records what it sent on ``topic``.

    ``receive(topic, data)`` records; nothing is recorded while ``active()`` is False (an
    inactive lifecycle publisher sends nothing); a message object is recorded as
    ``serialize(msg)``; an error of the recording is ``warn``-ed, never raised to the sender.
    """
    def publish(msg) -> None:
        send(msg)
        if not active():
            return
        try:
            receive(topic, msg if isinstance(msg, bytes) else serialize(msg))
        except Exception as exc:  # the publishing node must not fail on the bag
            warn(f'{topic.name}: not recorded: {exc!r}')
    return publish


def drain(takers: List[Tuple[TopicBook, Callable[[], Optional[bytes]]]],
          handle: Callable[[TopicBook, bytes], None], timeout: float,
          stopped: Callable[[], bool]) -> int:
    """
    Take and handle what the subscriptions hold, until quiet (``QUIET`` s) or ``timeout``.

    ``takers`` pairs each topic with a function returning its next message or None.
    """
    start = last = time.monotonic()
    n = 0
    while not stopped():
        got = 0
        for topic, take in takers:
            for _ in range(1000):
                data = take()
                if data is None:
                    break
                handle(topic, data)
                got += 1
        now = time.monotonic()
        n += got
        if got:
            last = now
        elif now - last >= QUIET or now - start >= timeout:
            break
        if now - start >= timeout:
            break
        if not got:
            time.sleep(0.005)
    return n
