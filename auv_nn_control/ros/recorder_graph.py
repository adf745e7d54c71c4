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


"""The recorder's view of the ROS graph: message classes, QoS, publishers taken in process."""

import importlib
from typing import Callable, List, Optional

from auv_nn_control.bags.recorder_core import stamp_reader, tap, TopicBook
from auv_nn_control.bags.recording import BagError, qos_profile
from auv_nn_control.ros.interfaces import DIAGNOSTICS, type_name
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)
from rclpy.serialization import serialize_message

__all__ = ['incompatible_publishers', 'message_class', 'offered_qos', 'subscription_qos',
           'take_publishers', 'taker', 'typed']


def message_class(typestore, msgtype: str) -> tuple:
    """Return ``(class, '')`` of ``pkg/msg/Type``, or ``(None, why)`` if it cannot be recorded."""
    if msgtype not in typestore.types:
        return None, f'type {msgtype} has no message definition in the rosbags typestore'
    pkg, _, cls = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), cls), ''
    except (ImportError, AttributeError, ValueError) as exc:
        return None, f'cannot import {msgtype} ({exc})'


def taker(sub):
    """Return a function taking the next raw message of a subscription, None when empty."""
    def take():
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except Exception:  # a destroyed handle: nothing more to take
            return None
        return None if taken is None else taken[0]
    return take


def _offered(info) -> object:
    """Convert the QoS of an rclpy TopicEndpointInfo into rosbag2's offered profile."""
    q = info.qos_profile
    return qos_profile(
        history=HistoryPolicy(int(q.history)).name, depth=int(q.depth),
        reliability=ReliabilityPolicy(int(q.reliability)).name,
        durability=DurabilityPolicy(int(q.durability)).name,
        deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
        liveliness=LivelinessPolicy(int(q.liveliness)).name,
        liveliness_lease_duration_ns=q.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def offered_qos(node, topic: TopicBook) -> list:
    """Return the QoS profiles of the topic's publishers, as rosbag2 stores them."""
    try:
        infos = node.get_publishers_info_by_topic(topic.name)
    except RuntimeError:    # the context is shut down (draining): the last graph poll
        infos = topic.offered
    profiles = []
    for info in infos:
        try:
            profiles.append(_offered(info))
        except (BagError, ValueError):   # a policy this rosbags does not name
            continue
    return profiles


def subscription_qos(node, name: str, depth: int) -> QoSProfile:
    """Reliable KEEP_LAST(depth), unless every known publisher offers only best effort."""
    reliability = ReliabilityPolicy.RELIABLE
    infos = node.get_publishers_info_by_topic(name)
    if infos and all(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
        reliability = ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=DurabilityPolicy.VOLATILE)


def incompatible_publishers(node, topics, warn_once) -> int:
    """Count publishers the reliable subscriptions cannot match (best effort offered)."""
    total = 0
    for topic in topics:
        if topic.subscription is None or not topic.reliable:
            continue
        infos = node.get_publishers_info_by_topic(topic.name)
        topic.incompatible = sum(
            1 for i in infos if i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT)
        if topic.incompatible:
            warn_once(f'{topic.name}: {topic.incompatible} publishers offer best effort; '
                      'their messages are not recorded')
        total += topic.incompatible
    return total


def typed(typestore, topic: TopicBook, msgtype: str, source: str,
          warn: Callable[[str], None]) -> Optional[type]:
    """Give ``topic`` its type and stamp reader; return the class, None if unrecordable."""
    msg_class, why = message_class(typestore, msgtype)
    if msg_class is None:
        warn(f'{topic.name}: {why}; not recorded')
        topic.msgtype, topic.source = msgtype, 'unrecordable'
        return None
    topic.msgtype, topic.source = msgtype, source
    topic.stamp = None if msgtype == DIAGNOSTICS.type_name else stamp_reader(msg_class)
    return msg_class


def _always() -> bool:
    return True


def take_publishers(node, rec, publishers, prefixes: List[str], book: Callable,
                    set_type: Callable, receive: Callable, warn: Callable) -> List[str]:
    """
    Record what ``publishers`` (of nodes in this process) publish, at the publish call.

    What rclcpp's intra-process communication does for a composed process: each message is
    handed to ``receive(topic, data)`` (`Recording.receive`) by the publisher's ``publish``
    (the bytes it sends, or the message serialized), instead of a DDS delivery and an executor
    callback per message. A publisher is taken if the recording ``rec`` records its topic
    (`Recording.book_of`: listed, or under one of ``prefixes``); the topic's subscription of
    ``node`` is dropped, so each message is recorded once and the topic takes nothing from
    other processes. The publisher is marked ``in_process``
    (`auv_nn_control.ros.common.publish_if_read`); a lifecycle publisher is recorded while
    active only, as it sends; an error of the recording is ``warn``-ed. Returns the topics.
    """
    taken = []
    for pub in publishers:
        name = pub.topic_name
        topic = rec.book_of(name, prefixes, book)
        if topic is None or rec.closed or rec.stopped:
            continue
        if topic.subscription is not None:
            node.destroy_subscription(topic.subscription)
            topic.subscription = None
        if not topic.local and set_type(topic, type_name(pub.msg_type), 'in-process') is None:
            continue
        topic.local = pub.in_process = True
        active = (lambda p=pub: p.is_activated) if hasattr(pub, 'is_activated') else _always
        pub.publish = tap(pub.publish, topic, receive, active, serialize_message, warn)
        taken.append(name)
    return taken
