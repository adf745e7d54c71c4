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
Fast CDR encoding and decoding of the loop's fixed-layout messages, behind `conversions`.

Only `auv_nn_control.ros.conversions` imports this module (test_layering checks it); nodes get
codecs and the encode/decode functions from there.  Converting a Python message to CDR and back
costs tens of microseconds per message in rclpy; at 1 kHz with a dozen messages per step that
dominates the loop.  A `RawCodec` learns the CDR layout of one message type with given frame
ids once, by serializing a message filled with sentinel values and finding where each lands,
and then encodes by writing doubles and the stamp into a template buffer (published with
``Publisher.publish(bytes)``) and decodes raw subscription bytes by reading them back.

Decoding checks the size, the encapsulation header and every string (length and content:
the frame ids) against the template; a message laid out differently (another frame id, another
point count) is reported as ``None`` so the caller falls back to rclpy's deserializer and the
normal, checked conversion.  CDR padding bytes are not compared: serializers leave them
uninitialised.  Values are bit-for-bit those of the regular path.  A stamp whose
``nanosec`` is not below 10**9 is malformed: decoding raises ``MessageError``.  Bytes of any
other length or content are returned as None, never read out of bounds; the slow path
(``deserialize``) raises on bytes the deserializer refuses, so callers run it under
`auv_nn_control.ros.guard.guarded`.
"""

import struct
from typing import Callable, Optional, Sequence, Tuple

from auv_nn_control.ros.interfaces import (
    BODY, BODY_FRAME, Topic, type_name, WEIGHTS_LAYOUT, WORLD, WORLD_FRAME)
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import AccelStamped, Transform, Twist, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

__all__ = [
    'MessageError', 'RawCodec', 'accel_codec', 'array_codec', 'clock_codec', 'codec_for',
    'header_codec', 'odom_codec', 'trajectory_codec', 'twist_codec', 'wrench_codec',
]

_SEC_SENTINEL = 0x5A5A5A5A
_NSEC_SENTINEL = 0x3B5A5A5B
_NS_PER_S = 1_000_000_000


class MessageError(ValueError):
    """A message or an array bound for a message is malformed (non-finite, wrong shape...)."""


def _sentinels(n: int) -> np.ndarray:
    # Distinct, finite doubles with distinctive bit patterns.
    bits = np.array([0x41C3_5A5A_0000_0000 + 0x1_0001 * (i + 1) for i in range(n)],
                    dtype=np.uint64)
    return bits.view(np.float64)


def _zero_padding(raw: bytes, msg_type) -> bytes:
    """
    Return the CDR bytes with zeroed alignment padding.

    rclpy's serializer leaves padding bytes uninitialised, so two processes would publish the
    same message with different bytes; the pure-Python rosbags serializer writes zeros.
    """
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY if hasattr(Stores, 'ROS2_JAZZY')
                          else Stores.LATEST)
    name = type_name(msg_type)
    out = store.serialize_cdr(store.deserialize_cdr(raw, name), name)
    if len(out) != len(raw):
        raise ValueError(f'{name}: CDR round trip changed the size')
    return bytes(out)


_STAMP_IN = struct.Struct('<iI')
_STAMP_OUT = struct.Struct('<II')


def _structs(offsets: Sequence[int], stamp: Optional[int]):
    """
    Return the packers and the unpacker of doubles at byte ``offsets`` after a ``stamp``.

    The packers, ``(Struct, offset, first, stop)``, write each run of adjacent doubles
    ``values[first:stop]``; the unpacker reads the stamp (if not None) and every double in
    one call, skipping the bytes between them.
    """
    put, i = [], 0
    while i < len(offsets):
        j = i + 1
        while j < len(offsets) and offsets[j] == offsets[j - 1] + 8:
            j += 1
        put.append((struct.Struct(f'<{j - i}d'), offsets[i], i, j))
        i = j
    fields = ([] if stamp is None else [(stamp, 'iI', 8)]) + [(o, 'd', 8) for o in offsets]
    fmt, pos = '<', 0
    for off, code, size in fields:
        fmt += (f'{off - pos}x' if off > pos else '') + code
        pos = off + size
    return put, struct.Struct(fmt)


class RawCodec:
    """
    Encode and decode one message type whose layout is fixed by its frame ids.

    Parameters
    ----------
    msg_type : type
        The ROS message class.
    prepare : callable
        ``prepare(msg)`` fills the fixed parts (frame ids, sequence sizes) of a new message.
    setter : callable
        ``setter(msg, values)`` writes the ``n`` double values into the message, in order.
    n : int
        Number of double values.
    stamp : callable, optional
        ``stamp(msg)`` returns the builtin_interfaces/Time to carry the time; None for none.
    strings : sequence of str
        Every string ``prepare`` sets (frame ids, joint names), checked when decoding.

    """

    def __init__(self, msg_type, prepare: Callable, setter: Callable, n: int,
                 stamp: Optional[Callable] = None, strings: Sequence[str] = ()):
        self.msg_type = msg_type
        self.n = n
        msg = msg_type()
        prepare(msg)
        sent = _sentinels(n)
        setter(msg, sent.tolist())
        if stamp is not None:
            st = stamp(msg)
            st.sec, st.nanosec = _SEC_SENTINEL, _NSEC_SENTINEL
        raw = _zero_padding(serialize_message(msg), msg_type)
        if raw[:2] != b'\x00\x01':
            raise ValueError(f'{msg_type.__name__}: expected little-endian CDR')
        offsets = []
        for i, s in enumerate(struct.pack('<d', v) for v in sent):
            off = raw.find(s)
            if off < 0 or raw.find(s, off + 1) >= 0 or (off - 4) % 8:
                raise ValueError(f'{msg_type.__name__}: cannot locate value {i} in the CDR')
            offsets.append(off)
        if offsets != sorted(offsets):
            raise ValueError(f'{msg_type.__name__}: values out of order in the CDR')
        self._stamp = None
        if stamp is not None:
            off = raw.find(struct.pack('<iI', _SEC_SENTINEL, _NSEC_SENTINEL))
            if off < 0 or (off - 4) % 4 or (offsets and off > offsets[0]):
                raise ValueError(f'{msg_type.__name__}: cannot locate the stamp in the CDR')
            self._stamp = off
        self.size = len(raw)
        # Byte runs compared when decoding: the encapsulation header and each string.
        self._runs = [(0, 4, raw[:4])]
        start = 4
        for text in strings:
            enc = text.encode('utf-8') + b'\x00'
            pat = struct.pack('<I', len(enc)) + enc
            off = raw.find(pat, start)
            if off < 0:
                raise ValueError(f'{msg_type.__name__}: cannot locate string {text!r}')
            self._runs.append((off, off + len(pat), pat))
            start = off + len(pat)
        self._put, self._get = _structs(offsets, self._stamp)
        self.template = bytearray(raw)
        for s, off, a, b in self._put:
            s.pack_into(self.template, off, *([0.0] * (b - a)))

    def encode(self, t_ns: Optional[int], values: Sequence[float]) -> bytes:
        """Return the CDR bytes of a message with these ``n`` values and stamp (ns)."""
        buf = self.template
        if self._stamp is not None:
            sec, nsec = divmod(int(t_ns), _NS_PER_S)
            _STAMP_OUT.pack_into(buf, self._stamp, sec & 0xFFFFFFFF, nsec)
        put = self._put
        if len(put) == 1:
            put[0][0].pack_into(buf, put[0][1], *values)
        else:
            for s, off, a, b in put:
                s.pack_into(buf, off, *values[a:b])
        return bytes(buf)

    def values(self, data: bytes) -> Optional[Tuple[Optional[int], tuple]]:
        """
        Return ``(t_ns, values)`` of raw bytes, values a tuple of floats; None for another layout.

        ``t_ns`` is None for a codec without stamp.  Values are not checked for finiteness;
        a ``nanosec`` >= 10**9 raises MessageError.
        """
        if len(data) != self.size:
            return None
        for a, b, ref in self._runs:
            if data[a:b] != ref:
                return None
        v = self._get.unpack_from(data)
        if self._stamp is None:
            return None, v
        nsec = v[1]
        if nsec >= _NS_PER_S:
            raise MessageError(f'{self.msg_type.__name__}: stamp nanosec = {nsec}: must be '
                               'in [0, 1e9)')
        return v[0] * _NS_PER_S + nsec, v[2:]

    def decode(self, data: bytes) -> Optional[Tuple[Optional[int], np.ndarray]]:
        """Return ``(t_ns, values)`` of raw bytes as `values` does, values an array (n,)."""
        r = self.values(data)
        return None if r is None else (r[0], np.array(r[1], dtype=np.float64))

    def peek_stamp(self, data: bytes) -> Optional[int]:
        """Return the stamp (ns) of raw bytes of this size without decoding them; else None."""
        if self._stamp is None or len(data) != self.size:
            return None
        sec, nsec = _STAMP_IN.unpack_from(data, self._stamp)
        return sec * _NS_PER_S + nsec

    def deserialize(self, data: bytes):
        """Return the message object of raw bytes (the slow, general path)."""
        return deserialize_message(data, self.msg_type)


def _xyz(v, a, i):
    v.x, v.y, v.z = a[i], a[i + 1], a[i + 2]


def _header(frame):
    def prepare(m):
        m.header.frame_id = frame
    return prepare


def odom_codec(frame: str = WORLD_FRAME, child: str = BODY_FRAME) -> RawCodec:
    """Odometry: position (3), orientation quaternion (4), twist linear (3), angular (3)."""
    def prepare(m):
        m.header.frame_id = frame
        m.child_frame_id = child

    def setter(m, v):
        _xyz(m.pose.pose.position, v, 0)
        o = m.pose.pose.orientation
        o.x, o.y, o.z, o.w = v[3:7]
        _xyz(m.twist.twist.linear, v, 7)
        _xyz(m.twist.twist.angular, v, 10)
    return RawCodec(Odometry, prepare, setter, 13, lambda m: m.header.stamp, (frame, child))


def _vec6_codec(msg_type, frame: str, field: Callable) -> RawCodec:
    """Return the codec of a stamped message of two Vector3, ``field(msg)``, in order."""
    def setter(m, v):
        a, b = field(m)
        _xyz(a, v, 0)
        _xyz(b, v, 3)
    return RawCodec(msg_type, _header(frame), setter, 6, lambda m: m.header.stamp, (frame,))


def accel_codec(frame: str = BODY_FRAME) -> RawCodec:
    """AccelStamped: linear (3), angular (3)."""
    return _vec6_codec(AccelStamped, frame, lambda m: (m.accel.linear, m.accel.angular))


def wrench_codec(frame: str = BODY_FRAME) -> RawCodec:
    """WrenchStamped: force (3), torque (3)."""
    return _vec6_codec(WrenchStamped, frame, lambda m: (m.wrench.force, m.wrench.torque))


def twist_codec(frame: str = WORLD_FRAME) -> RawCodec:
    """TwistStamped: linear (3), angular (3)."""
    return _vec6_codec(TwistStamped, frame, lambda m: (m.twist.linear, m.twist.angular))


def clock_codec() -> RawCodec:
    """Clock: the stamp only."""
    return RawCodec(Clock, lambda m: None, lambda m, v: None, 0, lambda m: m.clock)


def header_codec(frame: str = BODY_FRAME) -> RawCodec:
    """std_msgs/Header: the stamp and the frame id (the plant's lock-step dropout notice)."""
    def prepare(m):
        m.frame_id = frame
    return RawCodec(Header, prepare, lambda m, v: None, 0, lambda m: m.stamp, (frame,))


def array_codec(n: int = len(WEIGHTS_LAYOUT)) -> RawCodec:
    """Float64MultiArray with ``n`` data values (default: the weights row) and no layout."""
    def setter(m, v):
        m.data = list(v)
    return RawCodec(Float64MultiArray, lambda m: None, setter, n)


def trajectory_codec(frame: str = WORLD_FRAME, child: str = BODY_FRAME) -> RawCodec:
    """One-point MultiDOFJointTrajectory: translation (3), rotation (4), velocity, accel (6+6)."""
    def prepare(m):
        m.header.frame_id = frame
        m.joint_names = [child]
        m.points = [MultiDOFJointTrajectoryPoint(
            transforms=[Transform()], velocities=[Twist()], accelerations=[Twist()],
            time_from_start=Duration())]

    def setter(m, v):
        p = m.points[0]
        _xyz(p.transforms[0].translation, v, 0)
        r = p.transforms[0].rotation
        r.x, r.y, r.z, r.w = v[3:7]
        _xyz(p.velocities[0].linear, v, 7)
        _xyz(p.velocities[0].angular, v, 10)
        _xyz(p.accelerations[0].linear, v, 13)
        _xyz(p.accelerations[0].angular, v, 16)
    return RawCodec(MultiDOFJointTrajectory, prepare, setter, 19, lambda m: m.header.stamp,
                    (frame, child))


_FACTORIES = {Odometry: odom_codec, AccelStamped: accel_codec, WrenchStamped: wrench_codec,
              TwistStamped: twist_codec, Clock: clock_codec, Header: header_codec,
              Float64MultiArray: array_codec, MultiDOFJointTrajectory: trajectory_codec}


def codec_for(topic: Topic, world: str = WORLD_FRAME, body: str = BODY_FRAME) -> RawCodec:
    """Return the codec of an `interfaces` topic, with its frames taken from world and body."""
    frames = {WORLD: world, BODY: body}
    return _FACTORIES[topic.msg_type](
        *(frames[f] for f in (topic.frame, topic.child_frame) if f is not None))
