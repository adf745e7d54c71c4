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
Writing rosbag2-compatible MCAP bags, without rclpy (reading: `auv_nn_control.bags.reading`).

``BagWriter`` wraps ``rosbags.rosbag2.Writer`` (metadata version 9 and the ``metadata.yaml``
layout of rosbag2 on Jazzy, storage ``<path>/<name>_0.mcap``). It takes serialized CDR bytes and
ROS type names (``'nav_msgs/msg/Odometry'``), so a ROS node, a numpy simulation and a replay
record with the same code. Each channel carries its ``ros2msg`` schema and RIHS01 hash, so
``ros2 bag``, Foxglove, ``mcap_ros2`` and rosbags read the bag without the message packages.

Data loss on a crash: the pending MCAP chunk is closed and written once it holds ``chunk_size``
bytes or is ``max_chunk_age`` s (wall clock) old, so at most that much is only in memory; a
process killed with SIGKILL leaves a ``.mcap`` without summary and ``metadata.yaml``
(`auv_nn_control.bags.repair`). On a write error (ENOSPC, EFBIG) the file is cut back to the
last complete chunk, ``write`` raises ``BagError`` (``failed`` says why) and ``close()`` still
writes the summary and ``metadata.yaml`` for what is on disk, dropping the last chunks until
they fit.
"""

from collections import defaultdict
from io import BytesIO
import os
from pathlib import Path
import struct
import time
from typing import Dict, List, Optional, Sequence, Union

from auv_nn_control.bags.reading import bag_topics, BagError, default_typestore, read_bag
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk
from rosbags.typesys.store import Typestore
import yaml

# BagError, default_typestore, bag_topics and read_bag (from reading) are named here too, for the
# callers that write and read back.
__all__ = [
    'BAG_VERSION', 'DEFAULT_CHUNK_SIZE', 'DEFAULT_MAX_CHUNK_AGE', 'ROS_DISTRO', 'BagError',
    'BagWriter', 'bag_topics', 'default_typestore', 'qos_profile', 'read_bag',
]

PathLike = Union[str, 'os.PathLike[str]']

#: rosbag2 metadata version written (rosbag2 on Jazzy writes 9).
BAG_VERSION = 9
#: Close the pending MCAP chunk once it holds this many bytes (rosbags' own limit is 1 MiB).
#: The 1 kHz loop writes about 1.5 kB per step, so 256 KiB is about 0.17 s of data.
DEFAULT_CHUNK_SIZE = 256 * 1024
#: An MCAP Message record: opcode, length, channel, sequence 0, log and publish time, data.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
#: Close the pending MCAP chunk once its first message is this old (wall clock, s).
DEFAULT_MAX_CHUNK_AGE = 0.5

#: ``ros_distro`` written into ``metadata.yaml`` (rosbags itself writes ``rosbags``).
ROS_DISTRO = 'jazzy'

# rosbag2's key order in metadata.yaml (rosbag2_storage/yaml.hpp).
_INFO_KEYS = ('version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
              'topics_with_message_count', 'compression_format', 'compression_mode',
              'relative_file_paths', 'files', 'custom_data', 'ros_distro')
# Checkpoints kept for close() after a write error (each one chunk back).
_CHECKPOINTS = 16


def _as_rosbag2(info: dict) -> dict:
    """Return the bag information with rosbag2's ``ros_distro`` and key order."""
    info = dict(info, ros_distro=ROS_DISTRO)
    ordered = {k: info[k] for k in _INFO_KEYS if k in info}
    ordered.update((k, v) for k, v in info.items() if k not in ordered)
    return ordered


def _dump_yaml(data: dict) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def qos_profile(history: str = 'keep_last', depth: int = 0, reliability: str = 'reliable',
                durability: str = 'volatile', deadline_ns: int = 2**63 - 1,
                lifespan_ns: int = 2**63 - 1, liveliness: str = 'automatic',
                liveliness_lease_duration_ns: int = 2**63 - 1,
                avoid_ros_namespace_conventions: bool = False) -> Qos:
    """
    Build one offered QoS profile (for ``BagWriter.add_topic``) as rosbag2 stores it.

    Policies are named as in rmw (``keep_last``, ``best_effort``, ``transient_local``...);
    durations are in ns, ``2**63 - 1`` meaning infinite. An unknown policy raises BagError.
    """
    def policy(enum, value: str, what: str):
        try:
            return enum[str(value).upper()]
        except KeyError:
            raise BagError(f'QoS {what}: unknown policy {value!r} (one of '
                           f'{", ".join(m.name.lower() for m in enum)})') from None

    def duration(t_ns: int) -> QosTime:
        return QosTime(*divmod(int(t_ns), 1_000_000_000))

    return Qos(history=policy(QosHistory, history, 'history'), depth=int(depth),
               reliability=policy(QosReliability, reliability, 'reliability'),
               durability=policy(QosDurability, durability, 'durability'),
               deadline=duration(deadline_ns), lifespan=duration(lifespan_ns),
               liveliness=policy(QosLiveliness, liveliness, 'liveliness'),
               liveliness_lease_duration=duration(liveliness_lease_duration_ns),
               avoid_ros_namespace_conventions=bool(avoid_ros_namespace_conventions))


class _StorageFile:
    """
    The ``.mcap`` file under rosbags' MCAP writer: bytes reach the disk only in ``commit()``.

    rosbags writes records with ``write``/``tell`` and ignores short writes; here ``write``
    only buffers, ``commit`` writes the buffer completely or raises ``OSError`` with
    ``on_disk`` telling how far the file got, and ``cut(offset)`` truncates the file back to a
    record boundary. ``close`` commits (and may raise), the descriptor is released by
    ``release``.
    """

    def __init__(self, path: Path) -> None:
        self._f = open(path, 'r+b', buffering=0)
        self.on_disk = self._f.seek(0, os.SEEK_END)
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        return len(self._buf)

    def write(self, data) -> int:
        self._buf += data
        return len(data)

    def tell(self) -> int:
        return self.on_disk + len(self._buf)

    def flush(self) -> None:
        self.commit()

    def commit(self) -> None:
        view = memoryview(self._buf)
        done = 0
        try:
            while done < len(view):
                n = self._f.write(view[done:])
                if not n:
                    raise OSError(0, 'the file accepted no more bytes')
                done += n
                self.on_disk += n
        finally:
            view.release()
            del self._buf[:done]

    def cut(self, offset: int) -> None:
        self._buf.clear()
        os.ftruncate(self._f.fileno(), offset)
        self._f.seek(offset)
        self.on_disk = offset

    def close(self) -> None:
        self.commit()
        self.release()

    def release(self) -> None:
        self._buf.clear()
        self._f.close()


class _McapStorage(McapWriter):
    """rosbags' MCAP storage writing ``<name>_0.mcap`` and rosbag2's metadata record."""

    def __init__(self, path: Path, compression) -> None:
        super().__init__(path, compression)
        # rosbag2's sequential writer names its files <bag>_<index>.mcap
        self.bio.close()
        target = path / f'{path.name}_0.mcap'
        os.rename(self.path, target)
        self.path = target
        self.bio = _StorageFile(target)
        self.bio.commit()

    def write(self, connection, timestamp: int, data) -> None:
        """``McapWriter.write`` in one pack and two writes: the same bytes (test_recording)."""
        if timestamp < self.message_start_time:
            self.message_start_time = timestamp
        if timestamp > self.message_end_time:
            self.message_end_time = timestamp
        cid = connection.id
        self.channel_stats[cid] += 1
        chunk = self.chunk
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        bio = chunk.bio
        chunk.msgs[cid].append((timestamp, bio.tell()))
        bio.write(_MESSAGE_HEAD.pack(0x05, _MESSAGE_FIELDS + len(data), cid, 0, timestamp,
                                     timestamp))
        bio.write(data)
        if bio.tell() > 2**20:
            self.close_chunk()

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _dump_yaml(_as_rosbag2(yaml.safe_load(metadata))).strip())


class _Writer(Writer):
    """rosbags' rosbag2 writer with the storage above and rosbag2's ``metadata.yaml``."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapStorage}

    def write(self, connection, timestamp: int, data) -> None:
        """``Writer.write`` without its search of the connection list: the same bag, faster."""
        self.storage.write(connection, timestamp, data)
        self.counts[connection.id] += 1
        if timestamp < self.min_timestamp:
            self.min_timestamp = timestamp
        if timestamp > self.max_timestamp:
            self.max_timestamp = timestamp

    def close(self) -> None:
        super().close()
        info = yaml.safe_load(self.metapath.read_text('utf8'))['rosbag2_bagfile_information']
        tmp = self.metapath.with_suffix('.yaml.tmp')
        tmp.write_text(_dump_yaml({'rosbag2_bagfile_information': _as_rosbag2(info)}), 'utf8')
        tmp.replace(self.metapath)


class BagWriter:
    """
    Write serialized messages into a new rosbag2 bag directory with MCAP storage.

    Parameters
    ----------
    path : str or os.PathLike
        Bag directory to create; it must not exist (its parent is created if needed).
    typestore : rosbags Typestore, optional
        Source of message definitions and type hashes; ``default_typestore()`` if omitted.
    chunk_size : int
        Close the pending MCAP chunk when it holds this many bytes, B.
    max_chunk_age : float or None
        Close the pending MCAP chunk when its first message was written this long ago (wall
        clock, s); ``None`` disables the age limit (chunking then depends on data only).

    """

    def __init__(self, path: PathLike, *, typestore: Optional[Typestore] = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 max_chunk_age: Optional[float] = DEFAULT_MAX_CHUNK_AGE) -> None:
        self._path = Path(path)
        if chunk_size <= 0:
            raise BagError(f'{self._path}: chunk_size must be > 0, got {chunk_size}')
        if max_chunk_age is not None and not max_chunk_age > 0.0:
            raise BagError(f'{self._path}: max_chunk_age must be > 0 or None, got {max_chunk_age}')
        self._typestore = typestore if typestore is not None else default_typestore()
        self._chunk_size = int(chunk_size)
        self._max_chunk_age = max_chunk_age
        self._connections = {}
        self._counts: Dict[str, int] = {}
        self._chunk_started: Optional[float] = None
        self._closed = False
        self._failed: Optional[str] = None
        self._dropped = 0
        self._checkpoints: List[tuple] = []
        if self._path.exists():
            raise BagError(f'{self._path}: exists already; a bag is never overwritten')
        try:
            self._path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = _Writer(self._path, version=BAG_VERSION,
                                   storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f'{self._path}: cannot create bag: {_reason(exc)}') from None
        self._checkpoint()

    # ----------------------------------------------------------------------------------------

    path = property(lambda self: self._path, doc='Bag directory.')
    mcap_path = property(lambda self: self._path / f'{self._path.name}_0.mcap',
                         doc='The ``<name>_0.mcap`` storage file in the bag directory.')
    closed = property(lambda self: self._closed, doc='Whether ``close()`` has run.')
    failed = property(lambda self: self._failed,
                      doc='Why writing stopped (a write error), or None.')
    dropped = property(lambda self: self._dropped,
                       doc='Messages accepted but not kept because of a write error.')
    counts = property(lambda self: dict(self._counts), doc='Messages kept per topic (a copy).')
    message_count = property(lambda self: sum(self._counts.values()),
                             doc='Messages kept in total.')

    @property
    def topics(self) -> Dict[str, str]:
        """Topic name -> message type of every topic added."""
        return {name: conn.msgtype for name, conn in self._connections.items()}

    # ----------------------------------------------------------------------------------------

    def add_topic(self, name: str, msgtype: str, *, msgdef: Optional[str] = None,
                  rihs01: Optional[str] = None,
                  offered_qos_profiles: Sequence[Qos] = ()) -> None:
        """
        Register a topic ``name`` of type ``msgtype``; the same topic and type again is a no-op.

        ``msgdef`` (rosbag2's concatenated ``.msg`` format) and its ``rihs01`` hash are needed
        for a type the typestore does not know; ``offered_qos_profiles`` (`qos_profile`) go to
        ``metadata.yaml`` and the MCAP channel as rosbag2 writes them. BagError if the bag is
        closed or failed, the topic exists with another type, or the type is unknown.
        """
        self._check_open('add_topic')
        known = self._connections.get(name)
        if known is not None:
            if known.msgtype != msgtype:
                raise BagError(f'{self._path}: topic {name!r} already recorded as '
                               f'{known.msgtype}, cannot add it as {msgtype}')
            return
        if (msgdef is None or rihs01 is None) and msgtype not in self._typestore.types:
            raise BagError(f'{self._path}: message type {msgtype!r} of topic {name!r} is not '
                           'in the typestore; pass msgdef and rihs01')
        try:
            conn = self._writer.add_connection(name, msgtype, typestore=self._typestore,
                                               msgdef=msgdef, rihs01=rihs01,
                                               offered_qos_profiles=list(offered_qos_profiles))
        except WriterError as exc:
            raise BagError(f'{self._path}: cannot add topic {name!r}: {exc}') from None
        self._connections[name] = conn
        self._counts[name] = 0

    def write(self, topic: str, t_ns: int, data: Union[bytes, memoryview]) -> None:
        """
        Write one CDR-serialized message of an added topic at log time ``t_ns`` (ns).

        BagError if the bag is closed, the topic was not added, or writing failed (then the bag
        keeps what was on disk before, and every later call raises too).
        """
        self._check_open('write')
        conn = self._connections.get(topic)
        if conn is None:
            raise BagError(f'{self._path}: topic {topic!r} was not added; call add_topic first')
        if t_ns < 0:
            raise BagError(f'{self._path}: negative timestamp {t_ns} ns on topic {topic!r}')
        self._writer.write(conn, int(t_ns), data)
        self._counts[topic] += 1
        now = time.monotonic()
        if self._chunk_started is None:
            self._chunk_started = now
        storage = self._writer.storage
        if (storage.chunk.bio.tell() >= self._chunk_size
                or storage.bio.pending >= self._chunk_size
                or (self._max_chunk_age is not None
                    and now - self._chunk_started >= self._max_chunk_age)):
            self.flush()

    def flush(self) -> None:
        """
        Close the pending MCAP chunk and write it to the file (from a timer: quiet topics).

        Does nothing on a closed or failed bag. BagError if writing failed: the file is cut back
        to the last complete chunk, the messages since are dropped and the bag accepts no more.
        """
        if self._closed or self._failed:
            return
        storage = self._writer.storage
        if storage.chunk.msgs:
            storage.close_chunk()
        self._chunk_started = None
        try:
            storage.bio.commit()
        except OSError as exc:
            self._fail(exc)
        self._checkpoint()

    def close(self) -> None:
        """
        Write the MCAP summary and ``metadata.yaml`` and close the file; idempotent.

        After a write error they describe the messages on disk; if even they cannot be written,
        the last chunks are dropped until they fit. BagError if that fails too.
        """
        if self._closed:
            return
        self._closed = True
        storage = self._writer.storage
        cut_tail = False
        while True:
            try:
                self._writer.close()
                break
            except (OSError, WriterError) as exc:
                reason = _reason(exc)
                if self._writer.storage is None or isinstance(exc, WriterError):
                    # the .mcap is complete; metadata.yaml could not be written
                    raise BagError(f'{self._path}: closing the bag failed: {reason}') from None
                self._failed = self._failed or reason
                # Drop the chunk that did not fit, then one more chunk per attempt.
                if ((cut_tail and len(self._checkpoints) <= 1)
                        or not self._rollback(keep_last=not cut_tail)):
                    storage.bio.release()
                    raise BagError(f'{self._path}: closing the bag failed: {reason}') from None
                cut_tail = True
        storage.bio.release()

    def __enter__(self) -> 'BagWriter':
        """Return the open writer."""
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Close the bag, also when the block raised (the data written so far is kept)."""
        self.close()

    def __repr__(self) -> str:
        """Describe the bag."""
        state = 'closed' if self._closed else 'failed' if self._failed else 'open'
        return f'BagWriter({str(self._path)!r}, {state}, {self.message_count} messages)'

    # ----------------------------------------------------------------------------------------
    # Checkpoints: the state of the writers at the end of each complete chunk on disk
    # ----------------------------------------------------------------------------------------

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise BagError(f'{self._path}: {what} on a closed bag')
        if self._failed:
            raise BagError(f'{self._path}: {what}: recording stopped after a write error '
                           f'({self._failed}); {self.message_count} messages kept')

    def _checkpoint(self) -> None:
        w = self._writer
        s = w.storage
        if s.bio.pending or s.chunk.msgs:
            return
        counts = dict(self._counts, __sum__=self.message_count)
        self._checkpoints.append((s.bio.on_disk, counts, dict(w.counts), w.min_timestamp,
                                  w.max_timestamp, len(s.chunks), dict(s.channel_stats),
                                  s.message_start_time, s.message_end_time))
        del self._checkpoints[:-_CHECKPOINTS]

    def _rollback(self, keep_last: bool) -> bool:
        """Cut the file back to the last (or, if not ``keep_last``, the one before) checkpoint."""
        if not keep_last:
            self._checkpoints.pop()
        offset, counts, wcounts, tmin, tmax, n_chunks, stats, smin, smax = self._checkpoints[-1]
        w = self._writer
        s = w.storage
        try:
            s.bio.cut(offset)
        except OSError:
            return False
        self._dropped += self.message_count - counts['__sum__']
        self._counts = {k: counts.get(k, 0) for k in self._connections}
        for k in list(w.counts):
            w.counts[k] = wcounts.get(k, 0)
        w.min_timestamp, w.max_timestamp = tmin, tmax
        del s.chunks[n_chunks:]
        for k in list(s.channel_stats):
            s.channel_stats[k] = stats.get(k, 0)
        s.message_start_time, s.message_end_time = smin, smax
        s.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        return True

    def _fail(self, exc: OSError) -> None:
        self._failed = _reason(exc)
        self._rollback(keep_last=True)
        raise BagError(f'{self._path}: write failed ({self._failed}); recording stopped, '
                       f'{self.message_count} messages kept, {self._dropped} dropped')


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f'{exc.strerror} [errno {exc.errno}]' if exc.errno else exc.strerror
    return ' '.join(str(exc).split()) or type(exc).__name__
