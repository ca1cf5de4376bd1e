"""Bag writer and readers, without ROS processes: write real serialized messages, read back."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import FAULT_TOPICS, check_step_values, fault_message, step_messages
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Message
from rclpy.serialization import serialize_message

from rlfj_control.bag.reader import (FAILED, RESTORED, BagError, FaultRecord, read_bag,
                                     read_mcap_independent)
from rlfj_control.bag.writer import (BagWriter, make_typestore, package_msg_dir,
                                     register_msg_dir, rlfj_msg_dir)
from rlfj_control.nodes.common import EVENT_QOS, STREAM_QOS
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[1]
TYPES = {'/joint_states': 'sensor_msgs/msg/JointState',
         '/motor_states': 'sensor_msgs/msg/JointState',
         '/motor_commands': 'rlfj_msgs/msg/MotorCommand',
         '/controller_state': 'rlfj_msgs/msg/ControllerState',
         '/clock': 'rosgraph_msgs/msg/Clock',
         '/fault_requests': 'rlfj_msgs/msg/FaultEvent',
         '/fault_events': 'rlfj_msgs/msg/FaultEvent'}
N = 300
T0 = 1_700_000_000_000_000_000


def exact_cdr(typestore, raw: bytes, msgtype: str) -> bytes:
    """The message re-serialized by rosbags: exact size, as DDS delivers it (rclpy's
    serialize_message appends the rest of its size estimate)."""
    msgdef = typestore.get_msgdef(msgtype)
    msg = msgdef.deserialize_cdr_le(memoryview(raw)[4:], 0, msgdef.cls, typestore)[0]
    return bytes(typestore.serialize_cdr(msg, msgtype))


def write_system_bag(path: Path, serializer: str = 'rclpy', n: int = N,
                     topics=tuple(TYPES), chunk_bytes: int = 64 * 1024) -> dict[str, int]:
    """A bag of n samples of every stream topic and 3 requests / 2 events; returns counts."""
    counts = dict.fromkeys(topics, 0)
    with BagWriter(path, chunk_bytes=chunk_bytes) as bag:
        for topic in topics:
            bag.add_topic(topic, TYPES[topic], [EVENT_QOS if topic in FAULT_TOPICS
                                                else STREAM_QOS])

        def put(topic, msg, t):
            raw = serialize_message(msg)
            if serializer == 'rosbags':
                raw = exact_cdr(bag.typestore, raw, TYPES[topic])
            bag.write(topic, raw, t)
            counts[topic] += 1

        for k, topic in enumerate(['/fault_requests'] * 3 + ['/fault_events'] * 2):
            if topic in topics:
                put(topic, fault_message(k if topic == '/fault_requests' else k - 3), T0 + k)
        for i in range(n):
            for topic, msg in step_messages(i):
                if topic in topics:
                    put(topic, msg, T0 + 1000 + i * 1_000_000)
    return counts


@pytest.mark.parametrize('serializer', ['rclpy', 'rosbags'])
def test_roundtrip_both_readers(tmp_path, serializer):
    bag = tmp_path / 'bag'
    counts = write_system_bag(bag, serializer)
    data = read_bag(bag, require=tuple(TYPES))
    assert data.counts == counts
    assert data.topics == TYPES
    check_step_values(data, N)
    np.testing.assert_allclose(data.joint_states.log_time,
                               (T0 + 1000 + np.arange(N) * 1_000_000) * 1e-9)
    assert data.fault_requests == [
        FaultRecord(0.0, 'joint1', 1, FAILED, 'test0'),
        FaultRecord(1.0, 'joint2', 2, RESTORED, 'test1'),
        FaultRecord(2.0, 'joint1', 1, FAILED, 'test2')]
    assert data.fault_events == data.fault_requests[:2]
    assert read_mcap_independent(bag) == counts
    assert read_mcap_independent(bag / 'bag.mcap') == counts


def test_independent_reader_decodes_custom_types(tmp_path):
    bag = tmp_path / 'bag'
    write_system_bag(bag, n=5)
    from mcap_ros2.decoder import DecoderFactory

    seen = {}
    with open(bag / 'bag.mcap', 'rb') as f:
        for schema, channel, _, msg in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen.setdefault(channel.topic, (schema.name, schema.encoding,
                                            channel.message_encoding, msg))
    name, encoding, msg_encoding, cs = seen['/controller_state']
    assert (name, encoding, msg_encoding) == ('rlfj_msgs/msg/ControllerState', 'ros2msg', 'cdr')
    assert cs.law == 'robust' and list(cs.joint_names) == ['joint1', 'joint2']
    assert list(cs.q_d) == [1.0, 2.0] and cs.rho_l == 1.5
    fault = seen['/fault_requests'][3]
    assert (fault.joint, fault.actuator, fault.kind, fault.source) == ('joint1', 1, 1, 'test0')


def test_metadata_yaml_is_rosbag2_v9(tmp_path):
    bag = tmp_path / 'bag'
    counts = write_system_bag(bag)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag.mcap']
    assert info['message_count'] == sum(counts.values())
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 1000 + (N - 1) * 1_000_000
    assert info['files'][0]['path'] == 'bag.mcap'
    assert info['compression_mode'] == '' and info['compression_format'] == ''
    # rosbag2 reads custom_data as a map: 'null' (rosbags' default) would not do.
    assert isinstance(info['custom_data'], dict) and info['custom_data']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(TYPES)
    for name, entry in topics.items():
        meta = entry['topic_metadata']
        assert entry['message_count'] == counts[name]
        assert meta['type'] == TYPES[name] and meta['serialization_format'] == 'cdr'
        [qos] = meta['offered_qos_profiles']     # v9: a list of maps with policy names
        assert qos['reliability'] == 'reliable' and qos['history'] == 'keep_last'
        assert qos['durability'] == ('transient_local' if name in FAULT_TOPICS else 'volatile')
        assert qos['depth'] == (EVENT_QOS if name in FAULT_TOPICS else STREAM_QOS).depth
        assert set(qos['deadline']) == {'sec', 'nsec'}


def test_type_hashes_match_rosidl(tmp_path):
    """The RIHS01 hashes in the bag are those rosidl generated for the built rlfj_msgs."""
    bag = tmp_path / 'bag'
    write_system_bag(bag, n=1)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    share = package_msg_dir('rlfj_msgs')
    assert share is not None, 'rlfj_msgs is not in the ament index: source scripts/env.sh'
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        if meta['type'].startswith('rlfj_msgs/'):
            desc = json.loads((share / (meta['type'].split('/')[-1] + '.json')).read_text())
            rosidl = {h['type_name']: h['hash_string'] for h in desc['type_hashes']}
            assert meta['type_description_hash'] == rosidl[meta['type']]


def test_mcap_channels_carry_qos_and_schemas(tmp_path):
    bag = tmp_path / 'bag'
    write_system_bag(bag, n=2)
    with open(bag / 'bag.mcap', 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == set(TYPES)
    for topic, channel in channels.items():
        assert channel.message_encoding == 'cdr'
        assert summary.schemas[channel.schema_id].name == TYPES[topic]
        assert summary.schemas[channel.schema_id].encoding == 'ros2msg'
        [qos] = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert qos['durability'] == ('transient_local' if topic in FAULT_TOPICS else 'volatile')
    text = summary.schemas[channels['/fault_events'].schema_id].data.decode()
    assert 'uint8 FAILED=1' in text and 'MSG: std_msgs/Header' in text


def messages_on_disk(mcap: Path) -> int:
    """Messages a reader can recover from an MCAP file that was never closed (a kill)."""
    n = 0
    try:
        with open(mcap, 'rb') as f:
            for record in StreamReader(f).records:
                n += isinstance(record, Message)
    except Exception:  # the file ends inside a record or without a footer
        pass
    return n


def test_chunks_reach_the_file_before_close(tmp_path):
    bag = BagWriter(tmp_path / 'bag', chunk_bytes=4096)
    bag.add_topic('/joint_states', TYPES['/joint_states'], [STREAM_QOS])
    raw = serialize_message(step_messages(7)[0][1])
    for i in range(1000):
        bag.write('/joint_states', raw, T0 + i)
    on_disk = messages_on_disk(bag.mcap_path)
    per_chunk = 4096 // len(raw) + 1
    assert 1000 - per_chunk <= on_disk < 1000     # all but the open chunk
    bag.flush()
    assert messages_on_disk(bag.mcap_path) == 1000
    assert not (tmp_path / 'bag' / 'metadata.yaml').exists()
    bag.close()
    assert read_bag(tmp_path / 'bag').joint_states.position.shape == (1000, 2)


def test_absent_topics_are_empty_unless_required(tmp_path):
    bag = tmp_path / 'bag'
    write_system_bag(bag, n=10, topics=('/joint_states', '/fault_events'))
    data = read_bag(bag)
    assert data.joint_states.position.shape == (10, 2)
    assert data.motor_commands.u_m1.shape == (0, 0) and data.motor_commands.stamp.shape == (0,)
    assert data.motor_states.names == [] and data.controller_state.x_norm.shape == (0,)
    assert data.fault_requests == [] and len(data.fault_events) == 2
    with pytest.raises(BagError) as err:
        read_bag(bag, require=('/joint_states', '/motor_commands'))
    assert str(err.value) == (f'bag {bag} has no topic /motor_commands '
                              '(has: /fault_events, /joint_states)')


def assert_one_line(err: pytest.ExceptionInfo, *parts: str) -> None:
    """The error's message is one line, no traceback, and contains every part."""
    text = str(err.value)
    assert '\n' not in text and 'Traceback' not in text, text
    for part in parts:
        assert part in text, text


def test_not_a_bag(tmp_path):
    with pytest.raises(BagError) as err:
        read_bag(tmp_path / 'missing')
    assert_one_line(err, 'does not exist', 'missing')
    (tmp_path / 'file.mcap').write_bytes(b'\x89MCAP0\r\n')
    with pytest.raises(BagError) as err:
        read_bag(tmp_path / 'file.mcap')
    assert_one_line(err, 'is not a bag folder', 'file.mcap')
    (tmp_path / 'folder').mkdir()
    with pytest.raises(BagError) as err:
        read_bag(tmp_path / 'folder')
    assert_one_line(err, 'no metadata.yaml', 'folder')
    with pytest.raises(BagError) as err:
        read_mcap_independent(tmp_path / 'folder')
    assert_one_line(err, 'no .mcap file')


def test_empty_bag(tmp_path):
    with BagWriter(tmp_path / 'bag') as bag:
        bag.add_topic('/joint_states', TYPES['/joint_states'], [STREAM_QOS])
    with pytest.raises(BagError) as err:
        read_bag(tmp_path / 'bag')
    assert_one_line(err, 'is empty', 'no messages', '/joint_states')
    assert read_mcap_independent(tmp_path / 'bag') == {}


@pytest.mark.parametrize('damage', ['truncated', 'garbage', 'end', 'middle'])
def test_corrupt_mcap(tmp_path, damage):
    bag = tmp_path / 'bag'
    write_system_bag(bag, n=50)
    mcap = bag / 'bag.mcap'
    data = mcap.read_bytes()
    if damage == 'truncated':        # a copy cut short
        mcap.write_bytes(data[:len(data) // 2])
    elif damage == 'garbage':        # not an MCAP file at all
        mcap.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif damage == 'end':            # the summary section and the footer overwritten
        mcap.write_bytes(data[:-600] + b'\xff' * 580 + data[-20:])
    else:                            # a run of bytes inside the chunks overwritten
        third = len(data) // 3
        mcap.write_bytes(data[:third] + b'\xff' * 1000 + data[third + 1000:])
    with pytest.raises(BagError) as err:
        read_bag(bag)
    assert_one_line(err, f'cannot read bag {bag}')
    with pytest.raises(BagError) as err:
        read_mcap_independent(bag)
    assert_one_line(err, f'cannot decode {mcap}')


def test_metadata_naming_a_missing_file(tmp_path):
    bag = tmp_path / 'bag'
    write_system_bag(bag, n=3)
    (bag / 'bag.mcap').unlink()
    with pytest.raises(BagError) as err:
        read_bag(bag)
    assert_one_line(err, f'cannot read bag {bag}', 'missing')


def test_wrong_type_on_a_system_topic(tmp_path):
    from std_msgs.msg import String

    with BagWriter(tmp_path / 'bag') as bag:
        bag.add_topic('/joint_states', 'std_msgs/msg/String')
        bag.write('/joint_states', serialize_message(String(data='x')), T0)
    with pytest.raises(BagError) as err:
        read_bag(tmp_path / 'bag')
    assert_one_line(err, '/joint_states is of type std_msgs/msg/String',
                    'expected sensor_msgs/msg/JointState')


def test_joint_names_changing_within_a_topic(tmp_path):
    from sensor_msgs.msg import JointState

    with BagWriter(tmp_path / 'bag') as bag:
        bag.add_topic('/joint_states', TYPES['/joint_states'])
        bag.write('/joint_states', serialize_message(JointState(
            name=['a'], position=[1.0], velocity=[0.0], effort=[0.0])), T0)
        bag.write('/joint_states', serialize_message(JointState(
            name=['a', 'b'], position=[1.0, 2.0], velocity=[0.0, 0.0], effort=[0.0, 0.0])),
            T0 + 1)
    with pytest.raises(BagError) as err:
        read_bag(tmp_path / 'bag')
    assert_one_line(err, '/joint_states message 1', "['a', 'b']")


def test_writer_refuses_an_existing_path_and_unknown_types(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(BagError) as err:
        BagWriter(tmp_path / 'bag')
    assert_one_line(err, 'exists already')
    with BagWriter(tmp_path / 'bag2') as bag:
        with pytest.raises(BagError) as err:
            bag.add_topic('/x', 'no_such_msgs/msg/Thing')
        assert_one_line(err, 'no message definition for type no_such_msgs/msg/Thing')
        bag.add_topic('/chatter', 'std_msgs/msg/String')
        with pytest.raises(BagError):
            bag.add_topic('/chatter', 'std_msgs/msg/String')
    with pytest.raises(BagError):
        BagWriter(tmp_path / 'bag3', msgtypes=['std_msgs/msg/String', 'no_such_msgs/msg/X'])
    assert not (tmp_path / 'bag3').exists()     # checked before anything is created


def test_typestore_from_repository_matches_installed():
    """The fallback (repository .msg files) defines the same types as the installed package."""
    assert rlfj_msg_dir() == package_msg_dir('rlfj_msgs')
    installed = make_typestore()
    repo = get_typestore(Stores.ROS2_JAZZY)
    names = register_msg_dir(repo, ROOT / 'rlfj_msgs' / 'msg')
    assert names == ['rlfj_msgs/msg/ControllerState', 'rlfj_msgs/msg/FaultEvent',
                     'rlfj_msgs/msg/MotorCommand']
    for name in names:
        assert repo.hash_rihs01(name) == installed.hash_rihs01(name)


def test_reader_uses_the_definitions_stored_in_the_bag(tmp_path):
    """A bag from elsewhere (say a robot running a newer rlfj_msgs with an extra field) reads
    with its own stored definitions, not the local ones."""
    from rosbags.typesys import get_types_from_msg

    newer = get_typestore(Stores.ROS2_JAZZY)
    newer.register(get_types_from_msg(
        'std_msgs/Header header\nstring[] joint_names\nfloat64[] u_m1\nfloat64[] u_m2\n'
        'float64[] u_m3\n', 'rlfj_msgs/msg/MotorCommand'))
    MotorCommand = newer.types['rlfj_msgs/msg/MotorCommand']
    Header, Time = newer.types['std_msgs/msg/Header'], newer.types['builtin_interfaces/msg/Time']
    with BagWriter(tmp_path / 'bag') as bag:
        bag.typestore = newer
        bag.add_topic('/motor_commands', 'rlfj_msgs/msg/MotorCommand')
        for i in range(3):
            msg = MotorCommand(Header(Time(i, 0), ''), ['j'], np.array([1.0 * i]),
                               np.array([2.0 * i]), np.array([3.0, 4.0]))
            bag.write('/motor_commands', newer.serialize_cdr(msg, 'rlfj_msgs/msg/MotorCommand'),
                      T0 + i)
    with Reader(tmp_path / 'bag') as reader:
        [conn] = reader.connections
    assert 'float64[] u_m3' in conn.msgdef.data and conn.digest != \
        make_typestore().hash_rihs01('rlfj_msgs/msg/MotorCommand')
    shutil.copytree(tmp_path / 'bag', tmp_path / 'copy')     # the folder is all it needs
    data = read_bag(tmp_path / 'copy', require=('/motor_commands',))
    np.testing.assert_array_equal(data.motor_commands.u_m2[:, 0], [0.0, 2.0, 4.0])
    np.testing.assert_array_equal(data.motor_commands.stamp, [0.0, 1.0, 2.0])
    assert read_mcap_independent(tmp_path / 'copy') == {'/motor_commands': 3}
