"""The recorder node as a real process: it records every message published over DDS."""
from __future__ import annotations

import signal
import time

import numpy as np
import pytest
import yaml
from helpers import (FAULT_TOPICS, STREAM_TOPICS, check_step_values, fault_message,
                     step_messages, wait_for_subscribers, wait_until)
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from std_msgs.msg import String
from test_bag import messages_on_disk

from rlfj_control.bag.reader import FaultRecord, read_bag, read_mcap_independent
from rlfj_control.bag.writer import make_typestore
from rlfj_control.core.params import RECORDER_PARAMS
from rlfj_control.nodes.common import EVENT_QOS, STREAM_QOS

RECORDER = 'rlfj_control.nodes.recorder'
N = 300
SYSTEM_TOPICS = STREAM_TOPICS + FAULT_TOPICS

DEFAULT_TOPICS = next(s.default for s in RECORDER_PARAMS if s.name == 'topics')


def start_recorder(node_process, bag, topics=None, **kwargs):
    """The recorder process writing ``bag`` (and recording ``topics`` if given)."""
    args = ['--ros-args', '-p', f'bag_path:={bag}']
    if topics is not None:
        args += ['-p', 'topics:=[' + ', '.join(f"'{t}'" for t in topics) + ']']
    return node_process(RECORDER, args, **kwargs)


def as_record(msg) -> FaultRecord:
    """What read_bag should return for a published FaultEvent."""
    return FaultRecord(float(msg.header.stamp.sec), msg.joint, msg.actuator, msg.kind,
                       msg.source)


def test_records_every_message_published(tmp_path, ros_node, node_process):
    node, spin = ros_node
    bag = tmp_path / 'bag'
    streams = {t: node.create_publisher(type(m), t, STREAM_QOS) for t, m in step_messages(0)}
    faults = {t: node.create_publisher(type(fault_message(0)), t, EVENT_QOS)
              for t in FAULT_TOPICS}
    chatter = node.create_publisher(String, '/chatter', 10)   # not a system topic
    published = {t: [] for t in (*SYSTEM_TOPICS, '/chatter')}

    def fault(topic, k):
        msg = fault_message(k)
        faults[topic].publish(msg)
        published[topic].append(msg)

    # Published before the recorder exists: transient local, so it must still be recorded.
    fault('/fault_requests', 0)
    fault('/fault_events', 0)
    t_start = time.time_ns()
    rec = start_recorder(node_process, bag, [*SYSTEM_TOPICS, '/chatter'])
    rec.wait_for_line(rf'recording 8 topics to {bag}$')
    wait_for_subscribers([*streams.values(), *faults.values(), chatter])

    for i in range(N):
        for topic, msg in step_messages(i):
            streams[topic].publish(msg)
            published[topic].append(msg)
        if i in (100, 200):
            fault('/fault_requests', i // 100)
        if i == 150:
            fault('/fault_events', 1)
        if i % 15 == 0:
            chatter.publish(String(data=f'hello {i}'))
            published['/chatter'].append(String(data=f'hello {i}'))
        time.sleep(0.001)          # about the 1 kHz of the system
    total = sum(len(v) for v in published.values())
    # Flushed every 0.5 s: before any stop, every message is already in the file.
    wait_until(lambda: messages_on_disk(bag / 'bag.mcap') == total, 15.0, spin,
               what=lambda: f'{total} messages in {bag}/bag.mcap (there are '
                            f'{messages_on_disk(bag / "bag.mcap")})')
    rec.signal(signal.SIGINT)
    assert rec.wait() == 0, rec.output()
    t_end = time.time_ns()
    rec.wait_for_line(rf'closed bag {bag}: {total} messages \(/joint_states {N}, ')

    counts = {t: len(v) for t, v in published.items()}
    data = read_bag(bag, require=SYSTEM_TOPICS)
    assert data.counts == counts
    assert data.topics['/chatter'] == 'std_msgs/msg/String'
    check_step_values(data, N)
    assert data.fault_requests == [as_record(m) for m in published['/fault_requests']]
    assert data.fault_events == [as_record(m) for m in published['/fault_events']]
    assert t_start * 1e-9 < data.joint_states.log_time[0] < data.joint_states.log_time[-1] \
        < t_end * 1e-9
    # The log time is each message's reception, not the recorder's read of its queue (every
    # POLL_PERIOD_S, 10 ms): published a millisecond apart, they are logged about as far apart.
    gaps = np.diff(data.joint_states.log_time)
    assert np.median(gaps) > 0.5e-3, np.percentile(gaps, [10, 50, 90])
    assert read_mcap_independent(bag) == counts

    # Stored bytes are DDS's exactly: they parse strictly (no trailing bytes) and equal
    # the published messages.
    typestore = make_typestore()
    with Reader(bag) as reader:
        got = {t: [] for t in counts}
        for conn, _, raw in reader.messages():
            typestore.deserialize_cdr(raw, conn.msgtype)
            got[conn.topic].append(raw)
    for topic, msgs in published.items():
        cls = type(msgs[0])
        assert [deserialize_message(raw, cls) for raw in got[topic]] == msgs, topic


def test_offered_qos_recorded_as_rosbag2_does(tmp_path, ros_node, node_process):
    node, spin = ros_node
    bag = tmp_path / 'bag'
    js = node.create_publisher(type(step_messages(0)[0][1]), '/joint_states', STREAM_QOS)
    fe = node.create_publisher(type(fault_message(0)), '/fault_events', EVENT_QOS)
    rec = start_recorder(node_process, bag)
    rec.wait_for_line(f'recording {len(DEFAULT_TOPICS)} topics')
    wait_for_subscribers([js, fe])
    js.publish(step_messages(0)[0][1])
    fe.publish(fault_message(0))
    wait_until(lambda: messages_on_disk(bag / 'bag.mcap') == 2, 10.0, spin, what='2 messages')
    rec.signal(signal.SIGINT)
    assert rec.wait() == 0, rec.output()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(DEFAULT_TOPICS)      # topics without messages too
    assert {t: e['message_count'] for t, e in topics.items() if e['message_count']} == \
        {'/joint_states': 1, '/fault_events': 1}
    # What the graph reports about the publisher, as ros2 bag record stores it.
    [offer] = topics['/fault_events']['topic_metadata']['offered_qos_profiles']
    assert (offer['reliability'], offer['durability'], offer['history']) == \
        ('reliable', 'transient_local', 'unknown')
    assert offer['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    [offer] = topics['/joint_states']['topic_metadata']['offered_qos_profiles']
    assert (offer['reliability'], offer['durability']) == ('reliable', 'volatile')
    # A topic nobody published: the system's offer.
    [offer] = topics['/motor_commands']['topic_metadata']['offered_qos_profiles']
    assert (offer['reliability'], offer['durability'], offer['depth']) == \
        ('reliable', 'volatile', STREAM_QOS.depth)


def test_sigterm_closes_the_bag(tmp_path, ros_node, node_process):
    node, spin = ros_node
    bag = tmp_path / 'bag'
    pub = node.create_publisher(type(step_messages(0)[0][1]), '/joint_states', STREAM_QOS)
    rec = start_recorder(node_process, bag)
    rec.wait_for_line(f'recording {len(DEFAULT_TOPICS)} topics')
    wait_for_subscribers([pub])
    for i in range(10):
        pub.publish(step_messages(i)[0][1])
    wait_until(lambda: messages_on_disk(bag / 'bag.mcap') == 10, 10.0, spin, what='10 messages')
    rec.signal(signal.SIGTERM)
    assert rec.wait() == 0, rec.output()
    data = read_bag(bag, require=('/joint_states',))
    assert data.counts['/joint_states'] == 10 and data.counts['/motor_states'] == 0
    assert data.joint_states.position.shape == (10, 2)


def test_default_bag_path(tmp_path, node_process):
    rec = node_process(RECORDER, ['--ros-args', '-p', "topics:=['/joint_states']"],
                       cwd=tmp_path)
    name = rec.wait_for_line(r'recording 1 topics to (bags/rlfj_\d{8}T\d{6}Z)$').group(1)
    # Let it reach its spin loop: a Ctrl-C during start-up still closes the bag, but then
    # rclpy.try_shutdown in spin_node can race rclpy's signal handler (exit status 1).
    time.sleep(1.0)
    rec.signal(signal.SIGINT)
    assert rec.wait() == 0, rec.output()
    assert (tmp_path / name / 'metadata.yaml').is_file(), rec.output()


@pytest.mark.parametrize('case', ['unknown_topic', 'existing_path'])
def test_refuses_to_start(tmp_path, node_process, case):
    bag = tmp_path / 'bag'
    if case == 'existing_path':
        bag.mkdir()
        rec = start_recorder(node_process, bag)
        expected = f"parameter 'bag_path' = '{bag}': exists already"
    else:
        rec = start_recorder(node_process, bag, ['/joint_states', '/no_such_topic'])
        expected = "cannot record /no_such_topic: its type is unknown"
    assert rec.wait(30) == 2, rec.output()
    assert rec.stderr == [f'[ERROR] bad parameter: {rec.stderr[0].split(": ", 1)[1]}']
    assert expected in rec.stderr[0], rec.output()
    assert (bag.exists() and not any(bag.iterdir())) if case == 'existing_path' \
        else not bag.exists()
