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
Unit tests of auv_nn_control.bags.recording: bags written by BagWriter read back by three readers.

Messages are serialized with the rosbags typestore, so the test needs no rclpy.
"""

import errno
import os
from pathlib import Path

from auv_nn_control.bags import recording
from auv_nn_control.bags.recording import (
    bag_topics, BAG_VERSION, BagError, BagWriter, default_typestore, qos_profile, read_bag)
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
import yaml

TS = default_typestore()
N = 300
ODOM = 'nav_msgs/msg/Odometry'
WRENCH = 'geometry_msgs/msg/WrenchStamped'


def _t(t_ns: int):
    Time = TS.types['builtin_interfaces/msg/Time']
    return Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def _v3(x: float, y: float, z: float):
    return TS.types['geometry_msgs/msg/Vector3'](x=x, y=y, z=z)


def odom_cdr(k: int) -> bytes:
    """Serialize an Odometry whose values encode the index ``k``."""
    T = TS.types
    msg = T[ODOM](
        header=T['std_msgs/msg/Header'](stamp=_t(k * 10**6), frame_id='map_ned'),
        child_frame_id='base_link_frd',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=float(k), y=-2.0 * k, z=0.5),
                orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.full(36, 0.25)),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=_v3(1.0 + k, 0.0, 0.0),
                                               angular=_v3(0.0, 0.0, 0.01 * k)),
            covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, ODOM))


def wrench_cdr(k: int) -> bytes:
    """Serialize a WrenchStamped whose values encode the index ``k``."""
    T = TS.types
    msg = T[WRENCH](
        header=T['std_msgs/msg/Header'](stamp=_t(k * 10**6), frame_id='base_link_frd'),
        wrench=T['geometry_msgs/msg/Wrench'](force=_v3(10.0 * k, 0.0, 0.0),
                                             torque=_v3(0.0, -k, 3.0)))
    return bytes(TS.serialize_cdr(msg, WRENCH))


def write_bag(path: Path, n: int = N, **kwargs) -> BagWriter:
    with BagWriter(path, **kwargs) as bag:
        bag.add_topic('/odom', ODOM)
        bag.add_topic('/wrench', WRENCH)
        for k in range(n):
            bag.write('/odom', k * 10**6, odom_cdr(k))
            bag.write('/wrench', k * 10**6 + 500, wrench_cdr(k))
    return bag


@pytest.fixture
def bag(tmp_path) -> Path:
    path = tmp_path / 'run1'
    write_bag(path)
    return path


def test_layout_and_metadata(bag):
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run1_0.mcap']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == BAG_VERSION
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run1_0.mcap']
    assert info['message_count'] == 2 * N
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/odom']['message_count'] == N
    assert topics['/odom']['topic_metadata']['type'] == ODOM
    assert topics['/wrench']['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    assert bag_topics(bag) == {'/odom': (ODOM, N), '/wrench': (WRENCH, N)}


def test_read_bag_values(bag):
    data = read_bag(bag)
    assert set(data) == {'/odom', '/wrench'}
    assert len(data['/odom']) == N and len(data['/wrench']) == N
    for k, (t_ns, msg) in enumerate(data['/odom']):
        assert t_ns == k * 10**6
        assert msg.pose.pose.position.x == float(k)
        assert msg.pose.pose.position.y == -2.0 * k
        assert msg.twist.twist.angular.z == 0.01 * k
        assert msg.header.stamp.nanosec == (k * 10**6) % 10**9
        assert msg.child_frame_id == 'base_link_frd'
        np.testing.assert_array_equal(msg.pose.covariance, np.full(36, 0.25))
    for k, (t_ns, msg) in enumerate(data['/wrench']):
        assert t_ns == k * 10**6 + 500
        assert (msg.wrench.force.x, msg.wrench.torque.y, msg.wrench.torque.z) == (
            10.0 * k, -float(k), 3.0)
    only = read_bag(bag, topics=['/wrench'])
    assert list(only) == ['/wrench'] and len(only['/wrench']) == N


def test_rosbags_reader_sees_definitions_and_counts(bag):
    with Reader(bag) as reader:
        assert reader.message_count == 2 * N
        conns = {c.topic: c for c in reader.connections}
        assert conns['/odom'].msgcount == N
        assert conns['/odom'].digest == TS.hash_rihs01(ODOM)
        assert 'geometry_msgs/PoseWithCovariance pose' in conns['/odom'].msgdef.data
        n = sum(1 for _ in reader.messages())
    assert n == 2 * N


def test_mcap_ros2_reader_decodes(bag):
    mcap_file = bag / 'run1_0.mcap'
    with mcap_file.open('rb') as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    assert schemas[ODOM].encoding == 'ros2msg'
    assert summary.statistics.message_count == 2 * N
    odom = list(read_ros2_messages(str(mcap_file), topics=['/odom']))
    wrench = list(read_ros2_messages(str(mcap_file), topics=['/wrench']))
    assert len(odom) == N and len(wrench) == N
    for k, m in enumerate(odom):
        assert m.channel.topic == '/odom'
        assert m.log_time_ns == k * 10**6
        assert m.ros_msg.pose.pose.position.x == float(k)
        assert m.ros_msg.header.frame_id == 'map_ned'
    assert [m.ros_msg.wrench.force.x for m in wrench] == [10.0 * k for k in range(N)]


def test_chunks_are_flushed_while_writing(tmp_path):
    path = tmp_path / 'live'
    bag = BagWriter(path, chunk_size=16 * 1024, max_chunk_age=None)
    bag.add_topic('/odom', ODOM)
    for k in range(200):
        bag.write('/odom', k * 10**6, odom_cdr(k))
    # Before close (as after a SIGKILL): no metadata.yaml, the flushed chunks are on disk.
    assert not (path / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='metadata.yaml is missing'):
        read_bag(path)
    with bag.mcap_path.open('rb') as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        seen = 0
        try:
            for record in reader.records:
                seen += type(record).__name__ == 'Message'
        except EndOfFile:
            pass  # the file ends inside the summary-less tail, as after a SIGKILL
    assert 200 - 25 <= seen < 200  # at most one 16 KiB chunk (about 21 messages) pending
    bag.flush()
    bag.close()
    bag.close()  # idempotent
    assert len(read_bag(path)['/odom']) == 200


@pytest.mark.parametrize('chunk_size', [16 * 1024, 4 * 2**20])
def test_fast_message_records_are_the_bytes_rosbags_writes(tmp_path, monkeypatch, chunk_size):
    """
    The bag of `BagWriter` equals the one of rosbags' own ``Writer.write``, byte for byte.

    Out-of-order times, two sizes of message and chunks closed both by the bag's size limit
    (16 KiB) and by rosbags' own 1 MiB limit inside ``write`` (a 4 MiB limit).
    """
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.storage_mcap import McapWriter
    rng = np.random.default_rng(3)
    times = rng.integers(0, 10**9, 3000)

    def write(root: Path) -> Path:
        path = root / 'bag'
        with BagWriter(path, chunk_size=chunk_size, max_chunk_age=None) as bag:
            bag.add_topic('/odom', ODOM)
            bag.add_topic('/wrench', WRENCH)
            for k, t in enumerate(times.tolist()):
                if k % 3:
                    bag.write('/wrench', t, wrench_cdr(k))
                else:
                    bag.write('/odom', t, odom_cdr(k))
        return path

    fast = write(tmp_path / 'fast')
    monkeypatch.setattr(recording._McapStorage, 'write', McapWriter.write)
    monkeypatch.setattr(recording._Writer, 'write', Writer.write)
    reference = write(tmp_path / 'reference')
    for name in ('bag_0.mcap', 'metadata.yaml'):
        assert (fast / name).read_bytes() == (reference / name).read_bytes(), name
    assert len(read_bag(fast)['/wrench']) == 2000


def test_writer_errors(tmp_path, bag):
    with pytest.raises(BagError, match='exists already'):
        BagWriter(bag)
    writer = BagWriter(tmp_path / 'b2')
    with pytest.raises(BagError, match='not in the typestore'):
        writer.add_topic('/x', 'no_msgs/msg/Nope')
    writer.add_topic('/odom', ODOM)
    writer.add_topic('/odom', ODOM)  # no-op
    with pytest.raises(BagError, match='already recorded as nav_msgs/msg/Odometry'):
        writer.add_topic('/odom', WRENCH)
    with pytest.raises(BagError, match="topic '/other' was not added"):
        writer.write('/other', 0, b'')
    writer.close()
    with pytest.raises(BagError, match='write on a closed bag'):
        writer.write('/odom', 0, odom_cdr(0))
    assert writer.counts == {'/odom': 0}
    assert issubclass(BagError, ValueError)


def test_missing_path(tmp_path):
    missing = tmp_path / 'nope'
    with pytest.raises(BagError, match=f'^{missing}: no such bag'):
        read_bag(missing)


def test_directory_without_metadata(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='empty: not a rosbag2 bag directory, metadata.yaml'):
        read_bag(tmp_path / 'empty')


def test_missing_topic(bag):
    with pytest.raises(BagError, match=r'run1: topics not in the bag: /accel \(the bag has: '):
        read_bag(bag, topics=['/odom', '/accel'])


@pytest.mark.parametrize('keep', [0.0, 0.5, 0.9, 0.999])
def test_truncated_mcap(bag, tmp_path, keep):
    mcap_file = bag / 'run1_0.mcap'
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(BagError) as info:
        read_bag(bag)
    message = str(info.value)
    assert 'run1' in message and 'cannot read bag' in message
    assert '\n' not in message


@pytest.mark.parametrize('where', ['magic', 'footer', 'chunk'])
def test_corrupt_mcap(bag, where):
    mcap_file = bag / 'run1_0.mcap'
    data = bytearray(mcap_file.read_bytes())
    with mcap_file.open('rb') as f:
        chunk = make_reader(f).get_summary().chunk_indexes[1]
    # chunk records: opcode (1) + length (8) + 40 bytes of chunk header, then the records
    at = {'magic': 0, 'footer': len(data) - 8 - 20, 'chunk': chunk.chunk_start_offset + 49}[where]
    data[at:at + 16] = b'\xee' * 16
    mcap_file.write_bytes(bytes(data))
    with pytest.raises(BagError, match='run1.*cannot read bag'):
        read_bag(bag)


# ------------------------------------------------------------------------------------------
# Bags like ros2 bag's
# ------------------------------------------------------------------------------------------

ROSBAG2_METADATA = Path(__file__).resolve().parents[1] / 'data' / 'rosbag2_jazzy_metadata.yaml'
QOS_KEYS = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}


def _shape(value, path=''):
    """Return {path: type name} of every field of a parsed YAML tree (list items merged)."""
    if isinstance(value, dict):
        out = {path: 'map'}
        for k, v in value.items():
            out.update(_shape(v, f'{path}/{k}'))
        return out
    if isinstance(value, list):
        out = {path: 'list'}
        for v in value:
            out.update(_shape(v, f'{path}[]'))
        return out
    return {path: type(value).__name__}


def test_metadata_has_rosbag2_fields_and_types(tmp_path):
    """metadata.yaml has the fields rosbag2 writes, with the same types (version 9 QoS)."""
    path = tmp_path / 'like_ros2_bag'
    with BagWriter(path) as bag:
        bag.add_topic('/odom', ODOM, offered_qos_profiles=[qos_profile(depth=0)])
        bag.add_topic('/wrench', WRENCH, offered_qos_profiles=[
            qos_profile(reliability='best_effort', durability='transient_local',
                        deadline_ns=1_500_000_000)])
        for k in range(5):
            bag.write('/odom', k * 10**6, odom_cdr(k))
            bag.write('/wrench', k * 10**6, wrench_cdr(k))
    ours = yaml.safe_load((path / 'metadata.yaml').read_text())
    ref = yaml.safe_load(ROSBAG2_METADATA.read_text())
    info, ref_info = ours['rosbag2_bagfile_information'], ref['rosbag2_bagfile_information']
    assert list(ours) == list(ref)
    assert list(info) == list(ref_info), 'rosbag2 key order'
    assert info['version'] == 9 and info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['like_ros2_bag_0.mcap']
    assert info['files'][0]['path'] == 'like_ros2_bag_0.mcap'
    assert sorted(p.name for p in path.iterdir()) == ['like_ros2_bag_0.mcap', 'metadata.yaml']
    # Version 8 stores the QoS list as a YAML string, version 9 as the list itself.
    for t in ref_info['topics_with_message_count']:
        t['topic_metadata']['offered_qos_profiles'] = yaml.safe_load(
            t['topic_metadata']['offered_qos_profiles'])
    shape, ref_shape = _shape(info), _shape(ref_info)
    qos = '/topics_with_message_count[]/topic_metadata/offered_qos_profiles[]'
    for key in ('history', 'reliability', 'durability', 'liveliness'):
        assert (ref_shape.pop(f'{qos}/{key}'), shape.pop(f'{qos}/{key}')) == ('int', 'str')
    assert shape == ref_shape
    profiles = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
                for t in info['topics_with_message_count']}
    assert profiles['/odom'] == [{
        'history': 'keep_last', 'depth': 0, 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': {'sec': 9223372036, 'nsec': 854775807},
        'lifespan': {'sec': 9223372036, 'nsec': 854775807}, 'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False}]
    assert profiles['/wrench'][0]['reliability'] == 'best_effort'
    assert profiles['/wrench'][0]['deadline'] == {'sec': 1, 'nsec': 500_000_000}
    assert set(profiles['/wrench'][0]) == QOS_KEYS
    # The MCAP's own copy of the metadata (rosbag2's "rosbag2" metadata record) agrees.
    with (path / 'like_ros2_bag_0.mcap').open('rb') as f:
        reader = make_reader(f)
        records = list(reader.iter_metadata())
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
    # ... and each channel carries its offered QoS as rosbag2's MCAP storage writes them.
    for name, qos in profiles.items():
        assert yaml.safe_load(channels[name].metadata['offered_qos_profiles']) == qos
    embedded = yaml.safe_load(records[0].metadata['serialized_metadata'])
    assert records[0].name == 'rosbag2' and embedded['ros_distro'] == 'jazzy'
    assert read_bag(path)['/wrench'][4][1].wrench.force.x == 40.0


def test_qos_profile_names_the_bad_policy():
    with pytest.raises(BagError, match="QoS reliability: unknown policy 'sometimes'"):
        qos_profile(reliability='sometimes')


# ------------------------------------------------------------------------------------------
# Write errors (a full disk)
# ------------------------------------------------------------------------------------------

def _limit_file_size(monkeypatch, limit: int) -> None:
    """Make the .mcap behave as on a disk with ``limit`` bytes: a short write, then ENOSPC."""
    real_write = recording._StorageFile.commit

    def commit(self):
        room = limit - self.on_disk
        if len(self._buf) > room:
            if room > 0:
                del self._buf[room:]
                real_write(self)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_write(self)

    monkeypatch.setattr(recording._StorageFile, 'commit', commit)


@pytest.mark.parametrize('limit', range(6000, 40000, 1733))
def test_full_disk_stops_recording_and_closes_what_is_on_disk(tmp_path, monkeypatch, limit):
    """Any point of failure: one BagError, a readable bag of a prefix, counts that agree."""
    _limit_file_size(monkeypatch, limit)
    path = tmp_path / 'full'
    errors = []
    written = 0
    with BagWriter(path, chunk_size=2048) as bag:
        bag.add_topic('/odom', ODOM)
        for k in range(400):
            try:
                bag.write('/odom', k * 10**6, odom_cdr(k))
                written += 1
            except BagError as exc:
                errors.append(str(exc))
        assert bag.failed and 'No space left on device' in bag.failed
    assert len(errors) == 400 - written and errors
    assert 'write failed (No space left on device [errno 28]); recording stopped' in errors[0]
    assert all('recording stopped after a write error' in e for e in errors[1:])
    assert (path / 'full_0.mcap').stat().st_size <= limit
    data = read_bag(path)['/odom']
    assert [m.pose.pose.position.x for _, m in data] == [float(k) for k in range(len(data))]
    # The message of the write that raised is dropped with the rest of its chunk.
    assert len(data) == bag.message_count and bag.dropped == written + 1 - len(data)
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == len(data) > 0
    assert info['duration']['nanoseconds'] == (len(data) - 1) * 10**6
