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
The one conversion API between the loop's ROS messages, their CDR bytes and numpy arrays.

Message objects, in the style of ``sensor_msgs_py.point_cloud2``: ``*_to_array(s)`` read a
message into float64 arrays, ``fill_*`` write arrays into a preallocated message in place and
return it (no new sub-messages where the message already has them), so a node can reuse one
message object per topic at 1 kHz.

CDR bytes, the nodes' fast path: ``*_codec`` (or `codec_for` a topic of
`auv_nn_control.ros.interfaces`) builds a codec once per node for its frame ids; its
``encode(t_ns, values)``, ``decode(data)``, ``peek_stamp(data)`` and ``deserialize(data)`` and
the ``encode_*`` / ``decode_*`` functions here turn arrays into bytes and back with the same
packing as the message-object path (positions and ZYX Euler angles via the same quaternion
functions), so both give identical values.  A ``decode_*`` returns None when the bytes do not
have the expected layout (another frame id...): the caller then deserializes and uses the
checked message-object path.  The layout engine is private to this API (``ros/cdr.py``).

There is no math here beyond frame packing; the quaternion <-> ZYX Euler conversion is
``auv_sim.kinematics``.  Conventions (docs/design.md section 4): ``eta = [x, y, z, phi, theta,
psi]`` is the pose in the world NED frame (m, rad), ``nu = [u, v, w, p, q, r]`` the body FRD
twist (m/s, rad/s), ``nu_dot`` the body acceleration (m/s^2, rad/s^2) and ``tau = [X, Y, Z, K,
M, N]`` the body wrench (N, N m).

Time is kept as integer nanoseconds: ``sec_to_ns`` rounds once to the nearest nanosecond, and
stamps are built from that integer, so ``t = k * dt`` gives exactly ``k * dt_ns`` and
stamp -> seconds -> stamp round trips are exact for times below about 1e6 s (float64 holds
integer nanoseconds exactly up to 2**53 ns, about 104 days). Use the ``*_ns`` functions for
wall-clock stamps.

Every reader rejects a non-finite value or a malformed stamp (``nanosec`` >= 10**9) with a
``MessageError`` naming the field; every writer rejects a non-finite input or a wrong shape
naming the argument, so a NaN never leaves a node.
"""

import math
from typing import Optional, Tuple

from auv_nn_control.ros.cdr import (
    accel_codec, array_codec, clock_codec, codec_for, header_codec, MessageError, odom_codec,
    RawCodec, trajectory_codec, twist_codec, wrench_codec)
from auv_nn_control.ros.interfaces import BODY_FRAME, WORLD_FRAME
from auv_sim.kinematics import euler_to_quat, KinematicsError, quat_angles, quat_to_euler
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import AccelStamped, Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import ArrayLike
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

__all__ = [
    'MessageError', 'RawCodec',
    'accel_to_array', 'arrays_to_odom', 'check_finite', 'checked_stamp_to_ns', 'fill_accel',
    'fill_trajectory', 'fill_wrench', 'ns_to_sec', 'ns_to_stamp', 'odom_to_arrays',
    'sec_to_ns', 'sec_to_stamp', 'stamp_to_ns', 'stamp_to_sec', 'trajectory_to_arrays',
    'wrench_to_array',
    'accel_codec', 'array_codec', 'clock_codec', 'codec_for', 'header_codec', 'odom_codec',
    'trajectory_codec', 'twist_codec', 'wrench_codec',
    'decode_odom', 'decode_trajectory', 'decode_vec6', 'encode_odom', 'encode_trajectory',
]

_NS_PER_S = 1_000_000_000
_INT32_MIN = -2**31
_INT32_MAX = 2**31 - 1
_TRAJECTORY = 'trajectory_msgs/MultiDOFJointTrajectory'


# --------------------------------------------------------------------------------------------
# Time
# --------------------------------------------------------------------------------------------

def sec_to_ns(t: float) -> int:
    """Round a finite time in seconds to integer nanoseconds (``round(t * 1e9)``)."""
    t = float(t)
    if not math.isfinite(t):
        raise MessageError(f'time t = {t!r} s is not finite')
    return int(round(t * _NS_PER_S))


def ns_to_sec(t_ns: int) -> float:
    """Convert integer nanoseconds to float seconds (nearest float64)."""
    return int(t_ns) / _NS_PER_S


def stamp_to_ns(stamp: Time) -> int:
    """Read a ``builtin_interfaces/Time`` (or ``Duration``) as ``sec * 10**9 + nanosec``."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def checked_stamp_to_ns(stamp: Time, name: str = 'header.stamp') -> int:
    """Read a stamp as integer nanoseconds; MessageError naming ``name`` if nanosec >= 1e9."""
    nanosec = int(stamp.nanosec)
    if not 0 <= nanosec < _NS_PER_S:
        raise MessageError(f'{name}.nanosec = {nanosec}: must be in [0, 1e9)')
    return int(stamp.sec) * _NS_PER_S + nanosec


def ns_to_stamp(t_ns: int, stamp: Optional[Time] = None) -> Time:
    """
    Write integer nanoseconds into a ``builtin_interfaces/Time`` (a new one if None).

    ``sec = t_ns // 10**9`` must fit in int32; ``nanosec`` is in [0, 10**9).
    """
    sec, nanosec = divmod(int(t_ns), _NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise MessageError(f'time {t_ns} ns does not fit in a builtin_interfaces/Time (int32 s)')
    if stamp is None:
        stamp = Time()
    stamp.sec = sec
    stamp.nanosec = nanosec
    return stamp


def stamp_to_sec(stamp: Time) -> float:
    """Read a ``builtin_interfaces/Time`` as float seconds (nearest to the integer ns)."""
    return ns_to_sec(stamp_to_ns(stamp))


def sec_to_stamp(t: float, stamp: Optional[Time] = None) -> Time:
    """Write finite float seconds into a ``builtin_interfaces/Time``, rounded to the ns."""
    return ns_to_stamp(sec_to_ns(t), stamp)


# --------------------------------------------------------------------------------------------
# Validation and packing helpers
# --------------------------------------------------------------------------------------------

def check_finite(name: str, *arrays: ArrayLike) -> None:
    """
    Raise ``MessageError`` if any element of ``arrays`` is NaN or infinite.

    The message names ``name`` (the field or argument, for example
    ``'nav_msgs/Odometry.pose.pose.position'``), the array and the index of the first bad value.
    """
    for j, a in enumerate(arrays):
        a = np.asarray(a, dtype=np.float64)
        finite = np.isfinite(a)
        if not finite.all():
            i = int(np.flatnonzero(~finite.ravel())[0])
            which = f'{name}' if len(arrays) == 1 else f'{name} (array {j})'
            raise MessageError(
                f'{which} has a non-finite value {float(a.ravel()[i])!r} at index {i}')


def _vector(name: str, value: ArrayLike, size: int) -> np.ndarray:
    """Return ``value`` as a finite float64 array of shape (size,), or raise MessageError."""
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (size,):
        raise MessageError(f'{name} must have shape ({size},), got {a.shape}')
    check_finite(name, a)
    return a


def _xyz(v) -> np.ndarray:
    """Pack a Vector3/Point into an array of shape (3,)."""
    return np.array((v.x, v.y, v.z), dtype=np.float64)


def _set_xyz(v, a: np.ndarray, offset: int = 0) -> None:
    """Write ``a[offset:offset + 3]`` into a Vector3/Point."""
    v.x = float(a[offset])
    v.y = float(a[offset + 1])
    v.z = float(a[offset + 2])


def _pair(name: str, msg, first: str, second: str) -> np.ndarray:
    """Pack two Vector3 fields of ``msg`` into shape (6,), checking finiteness."""
    a = np.concatenate((_xyz(getattr(msg, first)), _xyz(getattr(msg, second))))
    check_finite(name, a)
    return a


def _set_pair(msg, first: str, second: str, a: np.ndarray) -> None:
    """Write ``a`` (shape (6,)) into two Vector3 fields of ``msg``."""
    _set_xyz(getattr(msg, first), a, 0)
    _set_xyz(getattr(msg, second), a, 3)


def _euler(name: str, q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles of a quaternion ``[x, y, z, w]``, naming ``name`` on failure."""
    try:
        return quat_to_euler(q)
    except KinematicsError as exc:
        raise MessageError(f'{name}: {exc}') from None


def _quat(eta: np.ndarray) -> list:
    """Return the quaternion ``[x, y, z, w]`` of the ZYX Euler angles ``eta[3:6]``."""
    return [float(x) for x in euler_to_quat(float(eta[3]), float(eta[4]), float(eta[5]))]


def _read_pose(name: str, msg, position: str, orientation: str) -> np.ndarray:
    """Read ``eta`` from a position and an orientation field of ``msg``, naming them."""
    p = _xyz(getattr(msg, position))
    check_finite(f'{name}.{position}', p)
    o = getattr(msg, orientation)
    q = np.array((o.x, o.y, o.z, o.w), dtype=np.float64)
    check_finite(f'{name}.{orientation}', q)
    return np.concatenate((p, _euler(f'{name}.{orientation}', q)))


def _set_pose(position, orientation, eta: np.ndarray) -> None:
    """Write ``eta`` into a Point/Vector3 and a Quaternion."""
    _set_xyz(position, eta, 0)
    orientation.x, orientation.y, orientation.z, orientation.w = _quat(eta)


def _stamp_sec(msg, name: str) -> float:
    """``msg.header.stamp`` in s, checked, naming the ``name`` message."""
    return ns_to_sec(checked_stamp_to_ns(msg.header.stamp, f'{name}.header.stamp'))


def _set_header(msg, t: float, frame_id: str) -> None:
    sec_to_stamp(t, msg.header.stamp)
    msg.header.frame_id = frame_id


# --------------------------------------------------------------------------------------------
# Message objects
# --------------------------------------------------------------------------------------------

def odom_to_arrays(msg: Odometry) -> Tuple[float, np.ndarray, np.ndarray]:
    """
    Read an Odometry message as ``(t, eta, nu)``: stamp (s), pose (world), twist (body).

    Raises MessageError naming the field if a value is non-finite or the quaternion is zero.
    """
    name = 'nav_msgs/Odometry'
    eta = _read_pose(f'{name}.pose.pose', msg.pose.pose, 'position', 'orientation')
    nu = _pair(f'{name}.twist.twist', msg.twist.twist, 'linear', 'angular')
    return _stamp_sec(msg, name), eta, nu


def arrays_to_odom(msg: Odometry, t: float, eta: ArrayLike, nu: ArrayLike,
                   frame_id: str = WORLD_FRAME,
                   child_frame_id: str = BODY_FRAME) -> Odometry:
    """
    Fill an Odometry message in place (covariances untouched) and return it.

    ``eta`` (6,) is the pose in ``frame_id``, ``nu`` (6,) the twist in ``child_frame_id``;
    MessageError for a wrong shape or a non-finite value.
    """
    eta = _vector('arrays_to_odom: eta', eta, 6)
    nu = _vector('arrays_to_odom: nu', nu, 6)
    _set_header(msg, t, frame_id)
    msg.child_frame_id = child_frame_id
    _set_pose(msg.pose.pose.position, msg.pose.pose.orientation, eta)
    _set_pair(msg.twist.twist, 'linear', 'angular', nu)
    return msg


def _vec6_to_array(msg, name: str, field: str, first: str, second: str):
    values = _pair(f'{name}.{field}', getattr(msg, field), first, second)
    return _stamp_sec(msg, name), values


def _fill_vec6(msg, arg: str, t: float, values: ArrayLike, frame_id: str, field: str,
               first: str, second: str):
    values = _vector(arg, values, 6)
    _set_header(msg, t, frame_id)
    _set_pair(getattr(msg, field), first, second, values)
    return msg


def accel_to_array(msg: AccelStamped) -> Tuple[float, np.ndarray]:
    """Read an AccelStamped as ``(t, nu_dot)``: stamp (s), ``[linear, angular]``."""
    return _vec6_to_array(msg, 'geometry_msgs/AccelStamped', 'accel', 'linear', 'angular')


def fill_accel(msg: AccelStamped, t: float, nu_dot: ArrayLike,
               frame_id: str = BODY_FRAME) -> AccelStamped:
    """Fill an AccelStamped in place with the body acceleration ``nu_dot`` (6,)."""
    return _fill_vec6(msg, 'fill_accel: nu_dot', t, nu_dot, frame_id, 'accel', 'linear',
                      'angular')


def wrench_to_array(msg: WrenchStamped) -> Tuple[float, np.ndarray]:
    """Read a WrenchStamped as ``(t, tau)``: stamp (s), ``[force, torque]``."""
    return _vec6_to_array(msg, 'geometry_msgs/WrenchStamped', 'wrench', 'force', 'torque')


def fill_wrench(msg: WrenchStamped, t: float, tau: ArrayLike,
                frame_id: str = BODY_FRAME) -> WrenchStamped:
    """Fill a WrenchStamped in place with the body wrench ``tau`` (6,)."""
    return _fill_vec6(msg, 'fill_wrench: tau', t, tau, frame_id, 'wrench', 'force', 'torque')


def fill_trajectory(msg: MultiDOFJointTrajectory, t: float, eta_d: ArrayLike,
                    nu_d: ArrayLike, nu_dot_d: ArrayLike,
                    frame_id: str = WORLD_FRAME,
                    child_frame_id: str = BODY_FRAME) -> MultiDOFJointTrajectory:
    """
    Fill a one-point MultiDOFJointTrajectory with the desired motion, in place.

    ``points[0].transforms[0]`` is the desired pose ``eta_d`` (world NED), ``velocities[0]`` the
    desired body twist ``nu_d``, ``accelerations[0]`` the desired body acceleration
    ``nu_dot_d`` and ``time_from_start`` is zero; ``joint_names == [child_frame_id]``. An
    existing one-point structure is reused; anything else is replaced.
    """
    eta_d = _vector('fill_trajectory: eta_d', eta_d, 6)
    nu_d = _vector('fill_trajectory: nu_d', nu_d, 6)
    nu_dot_d = _vector('fill_trajectory: nu_dot_d', nu_dot_d, 6)
    _set_header(msg, t, frame_id)
    if len(msg.joint_names) != 1 or msg.joint_names[0] != child_frame_id:
        msg.joint_names = [child_frame_id]
    points = msg.points
    if (len(points) != 1 or len(points[0].transforms) != 1
            or len(points[0].velocities) != 1 or len(points[0].accelerations) != 1):
        msg.points = [MultiDOFJointTrajectoryPoint(
            transforms=[Transform()], velocities=[Twist()], accelerations=[Twist()],
            time_from_start=Duration())]
    point = msg.points[0]
    transform = point.transforms[0]
    _set_pose(transform.translation, transform.rotation, eta_d)
    _set_pair(point.velocities[0], 'linear', 'angular', nu_d)
    _set_pair(point.accelerations[0], 'linear', 'angular', nu_dot_d)
    point.time_from_start.sec = 0
    point.time_from_start.nanosec = 0
    return msg


def trajectory_to_arrays(
        msg: MultiDOFJointTrajectory) -> Tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """
    Read a one-point MultiDOFJointTrajectory as ``(t, eta_d, nu_d, nu_dot_d)``.

    MessageError if there is not exactly one point with one transform, one velocity and one
    acceleration, or a value is non-finite.
    """
    name = _TRAJECTORY
    if len(msg.points) != 1:
        raise MessageError(f'{name}.points must hold exactly one point, got {len(msg.points)}')
    point = msg.points[0]
    for field in ('transforms', 'velocities', 'accelerations'):
        n = len(getattr(point, field))
        if n != 1:
            raise MessageError(
                f'{name}.points[0].{field} must hold exactly one entry, got {n}')
    p = f'{name}.points[0]'
    eta_d = _read_pose(f'{p}.transforms[0]', point.transforms[0], 'translation', 'rotation')
    nu_d = _pair(f'{p}.velocities[0]', point.velocities[0], 'linear', 'angular')
    nu_dot_d = _pair(f'{p}.accelerations[0]', point.accelerations[0], 'linear', 'angular')
    return _stamp_sec(msg, name), eta_d, nu_d, nu_dot_d


# --------------------------------------------------------------------------------------------
# CDR bytes (the fast path)
# --------------------------------------------------------------------------------------------

def _pose_values(eta: np.ndarray) -> list:
    return [float(eta[0]), float(eta[1]), float(eta[2])] + _quat(eta)


def _finite(name: str, v: tuple) -> None:
    """Raise MessageError naming ``name`` unless every float of ``v`` is finite."""
    # A finite sum has finite terms; a non-finite one may be an overflow: look at each.
    if not math.isfinite(sum(v)) and not all(map(math.isfinite, v)):
        raise MessageError(f'{name}: non-finite value in {list(v)}')


def _raw_pose(name: str, v: tuple) -> np.ndarray:
    """``eta`` from raw values starting with position and quaternion; all of ``v`` checked."""
    _finite(name, v)
    try:
        phi, theta, psi = quat_angles(v[3], v[4], v[5], v[6])
    except KinematicsError as exc:
        raise MessageError(f'{name}: {exc}') from None
    return np.array((v[0], v[1], v[2], phi, theta, psi))


def encode_odom(codec: RawCodec, t_ns: int, eta: np.ndarray, nu: np.ndarray) -> bytes:
    """Return the CDR bytes of an Odometry for pose eta and body twist nu."""
    return codec.encode(t_ns, _pose_values(eta) + [float(x) for x in nu])


def decode_odom(codec: RawCodec, data: bytes) -> Optional[Tuple[int, np.ndarray, np.ndarray]]:
    """Return ``(t_ns, eta, nu)`` from Odometry bytes, or None for another layout."""
    r = codec.values(data)
    if r is None:
        return None
    t_ns, v = r
    return t_ns, _raw_pose('nav_msgs/Odometry.pose', v), np.array(v[7:13])


def decode_vec6(codec: RawCodec, data: bytes, name: str) -> Optional[Tuple[int, np.ndarray]]:
    """Return ``(t_ns, vec)`` from Accel/Wrench/TwistStamped bytes, or None."""
    r = codec.values(data)
    if r is None:
        return None
    _finite(name, r[1])
    return r[0], np.array(r[1])


def encode_trajectory(codec: RawCodec, t_ns: int, eta_d, nu_d, nu_dot_d) -> bytes:
    """Return the CDR bytes of a one-point trajectory."""
    return codec.encode(t_ns, _pose_values(eta_d) + [float(x) for x in nu_d]
                        + [float(x) for x in nu_dot_d])


def decode_trajectory(codec: RawCodec, data: bytes):
    """Return ``(t_ns, eta_d, nu_d, nu_dot_d)`` from trajectory bytes, or None."""
    r = codec.values(data)
    if r is None:
        return None
    t_ns, v = r
    # Every value is checked with the pose (velocity and acceleration included).
    return (t_ns, _raw_pose(f'{_TRAJECTORY}.points[0].transforms[0]', v), np.array(v[7:13]),
            np.array(v[13:19]))
