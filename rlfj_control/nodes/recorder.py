"""Recorder node: writes the system's topics to a rosbag2 bag (MCAP), bytes exactly as sent.

Subscribes raw (serialized CDR, no deserialization) to every topic of the ``topics``
parameter and stores each message with its receive time as log time (the DDS reception time
of the message info, what ``ros2 bag record`` stores). The subscriptions are read every
``POLL_PERIOD_S`` rather than on every message: at 1 kHz the system's five streams would
wake the recorder 5000 times a second, and each wake-up costs it (and the control loop it
shares two cores with) far more CPU than the message. Their queues (RECORD_STREAM_QOS) hold
ten seconds at 1 kHz, so nothing is lost between two reads; Ctrl-C reads what is left.
A topic of the system (``/joint_states``, ``/motor_commands``, ...) has a known type; any
other topic's type is looked up in the ROS graph at start-up, and the node refuses to start
if it cannot be found. A topic enters the bag with its first message, with the QoS profiles
its publishers offer as the graph reports them (what ``ros2 bag record`` stores); topics that
got no message are added at close. The bag is closed (metadata.yaml written) on Ctrl-C,
SIGTERM or any other stop; MCAP chunks are flushed to the file every 0.5 s and every 64 KiB.
"""
from __future__ import annotations

import atexit
import datetime
import importlib
import sys
import time
from pathlib import Path
from typing import Any

from rclpy._rclpy_pybind11 import InvalidHandle, RCLError
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rlfj_control.bag.reader import EXPECTED_TYPES, BagError
from rlfj_control.bag.writer import BagWriter
from rlfj_control.core.params import RECORDER_PARAMS, ParameterError
from rlfj_control.nodes.common import (DIAGNOSTICS, DIAGNOSTICS_QOS, EVENT_QOS, STREAM_QOS,
                                       declare_parameters, spin_node)

# how long to wait for an unknown topic to appear in the graph (3 s missed a publisher that
# existed already, once in a CI run)
TYPE_LOOKUP_S = 10.0
FLUSH_PERIOD_S = 0.5     # MCAP chunk flush period
MATCH_REPORT_S = 0.1     # how often the matched publishers are checked
POLL_PERIOD_S = 0.01     # how often the subscriptions are read (every message queued is taken)
# Subscriptions keep a deep queue: a recorder that falls behind for a moment drops nothing.
RECORD_STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
# What the system's publishers offer: recorded when the graph does not tell (yet).
SYSTEM_OFFERS = {t: (EVENT_QOS if t.startswith('/fault_') else
                     DIAGNOSTICS_QOS if t == DIAGNOSTICS else STREAM_QOS)
                 for t in EXPECTED_TYPES}


def default_bag_path() -> Path:
    """bags/rlfj_<UTC time>, relative to the current directory."""
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    return Path('bags') / f'rlfj_{stamp}'


def message_class(msgtype: str) -> Any:
    """The Python class of 'pkg/msg/Name'; ParameterError if it is not importable."""
    try:
        package, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise ParameterError(f'cannot import message type {msgtype}: {exc}') from None


def adapt_request(offers: list[QoSProfile]) -> QoSProfile:
    """Subscription QoS matching every publisher, as ros2 bag record adapts it."""
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(
        o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_STREAM_QOS.depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder(Node):
    """Records ``topics`` into the bag at ``bag_path``; :meth:`close` finishes the bag."""

    def __init__(self) -> None:
        super().__init__('recorder')
        params = declare_parameters(self, RECORDER_PARAMS)
        self.bag_path = Path(params['bag_path']) if params['bag_path'] else default_bag_path()
        topics = list(dict.fromkeys(params['topics']))
        self.types = {t: self._topic_type(t) for t in topics}
        classes = {t: message_class(m) for t, m in self.types.items()}
        self._sub_qos = {t: self._request_qos(t) for t in topics}
        if self.bag_path.exists():
            raise ParameterError(f"parameter 'bag_path' = '{self.bag_path}': exists already "
                                 '(a new bag needs a new folder)')
        self.bag_path.parent.mkdir(parents=True, exist_ok=True)
        self.received = dict.fromkeys(topics, 0)
        try:
            self.writer = BagWriter(self.bag_path, custom_data={'recorder': 'rlfj recorder'},
                                    msgtypes=set(self.types.values()))
        except BagError as exc:
            raise ParameterError(f'cannot record: {exc}') from None
        # The bag is closed however the process ends: spin_node calls close(), and this
        # covers a Ctrl-C that lands before spin_node holds the node (end of __init__).
        self._closed = False
        atexit.register(self.close)
        # The subscriptions live on a node no executor spins (the same process and DDS
        # participant): their messages wait in the queue until poll() takes them.
        self._reader = Node(f'{self.get_name()}_reader', context=self.context,
                            start_parameter_services=False)
        self._subs = [self._reader.create_subscription(classes[t], t, _taken_by_poll,
                                                       self._sub_qos[t], raw=True)
                      for t in topics]
        self.create_timer(POLL_PERIOD_S, self.poll)
        self.create_timer(FLUSH_PERIOD_S, self.writer.flush)
        self._matched: set[str] = set()
        self.create_timer(MATCH_REPORT_S, self.report_matched)
        print(f'[recorder] recording {len(topics)} topics to {self.bag_path}', flush=True)
        self.get_logger().info(f'recording {", ".join(topics)} to {self.bag_path}')

    def _topic_type(self, topic: str) -> str:
        """The topic's type: known for system topics, else looked up in the graph."""
        if topic in EXPECTED_TYPES:
            return EXPECTED_TYPES[topic]
        deadline = time.monotonic() + TYPE_LOOKUP_S
        while True:
            found = dict(self.get_topic_names_and_types()).get(topic, [])
            if len(found) == 1:
                return found[0]
            if len(found) > 1:
                raise ParameterError(f"parameter 'topics': {topic} has several types "
                                     f"({', '.join(found)}); cannot record it")
            if time.monotonic() > deadline:
                raise ParameterError(
                    f"parameter 'topics': cannot record {topic}: its type is unknown (not a "
                    f'system topic, and no publisher of it seen within {TYPE_LOOKUP_S:g} s)')
            time.sleep(0.1)

    def _request_qos(self, topic: str) -> QoSProfile:
        """The subscription QoS: events latched, system streams deep, others adapted."""
        if topic.startswith('/fault_'):
            return EVENT_QOS    # reliable, transient local: late events are still caught
        if topic == DIAGNOSTICS:
            return DIAGNOSTICS_QOS      # the same: a node's first reports are still caught
        if topic in EXPECTED_TYPES:
            return RECORD_STREAM_QOS
        return adapt_request([i.qos_profile for i in self.get_publishers_info_by_topic(topic)])

    def _offers(self, topic: str) -> list[Any]:
        """Offered QoS of the topic's publishers from the graph; when it names none (or is
        gone after shutdown), the system's offer, else the subscription's profile."""
        try:
            offers = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        except (RCLError, InvalidHandle):  # the context is shut down (Ctrl-C) or the node
            # destroyed: the graph cannot be asked
            offers = []
        return offers or [SYSTEM_OFFERS.get(topic, self._sub_qos[topic])]

    def poll(self) -> None:
        """Take every queued message of every topic and write them in order of reception."""
        batch = []
        for topic, sub in zip(self.types, self._subs):
            while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                data, info = taken
                batch.append((info['received_timestamp'], topic, data))
        if self._closed:
            return
        batch.sort(key=lambda item: item[0])
        for stamp, topic, data in batch:
            if topic not in self.writer.counts:
                self.writer.add_topic(topic, self.types[topic], self._offers(topic))
            self.writer.write(topic, data, stamp)
            self.received[topic] += 1

    def report_matched(self) -> None:
        """Print the topics whose publishers are matched, each time that set grows.

        Matching is the DDS endpoint match (what must hold before a message can reach the
        bag), not the graph view: bringup waits for this line before starting the plant.
        """
        now = {t for t, sub in zip(self.types, self._subs) if sub.get_publisher_count() > 0}
        if not now <= self._matched:
            self._matched |= now
            print(f"[recorder] matched publishers of: {', '.join(sorted(self._matched))}",
                  flush=True)

    def destroy_node(self) -> None:
        self._reader.destroy_node()
        super().destroy_node()

    def drain_counter(self) -> int:
        """Messages received so far: spin_node keeps spinning after Ctrl-C while it grows."""
        return sum(self.received.values())

    def drain_budget(self) -> int:
        """At most this many messages after Ctrl-C: every topic's queue full."""
        return sum(self._sub_qos[t].depth for t in self.types)

    def close(self) -> None:
        """Add the topics that got no message, close the bag, print a one-line summary.

        Runs once (spin_node's call or at exit, whichever comes first).
        """
        if getattr(self, '_closed', True):
            return
        try:
            self.poll()         # what arrived since the last read
        except (RCLError, InvalidHandle) as exc:   # the node is gone (an exit after destroy)
            print(f'[recorder] could not read the last queued messages: {exc}', flush=True)
        self._closed = True
        atexit.unregister(self.close)
        for topic, msgtype in self.types.items():
            if topic not in self.writer.counts:
                self.writer.add_topic(topic, msgtype, self._offers(topic))
        self.writer.close()
        counts = ', '.join(f'{t} {n}' for t, n in self.received.items())
        print(f'[recorder] closed bag {self.bag_path}: {sum(self.received.values())} '
              f'messages ({counts})', flush=True)


def _taken_by_poll(_data) -> None:
    """The subscriptions' callback, which no executor calls: Recorder.poll takes them."""
    raise RuntimeError('the recorder\'s subscriptions are read by Recorder.poll')


def main(args: list[str] | None = None) -> None:
    """Entry point: ``ros2 run rlfj_control recorder --ros-args -p bag_path:=...``."""
    sys.exit(spin_node(Recorder, args))


if __name__ == '__main__':
    main()
