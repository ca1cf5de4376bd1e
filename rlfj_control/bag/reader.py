"""Reading rlfj bags into numpy arrays, with no ROS installation needed.

:func:`read_bag` reads a rosbag2 bag (MCAP or sqlite3) with rosbags' AnyReader, which builds
its typestore from the message definitions stored in the bag itself, so a bag recorded on a
robot (by rosbag2 or by the rlfj recorder) reads the same way. :func:`read_mcap_independent`
decodes every message again with a second, independent implementation (``mcap`` +
``mcap-ros2-support``) as a check that the bag is readable by other tools.

Every problem with the input raises :class:`BagError` with a one-line message.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, NamedTuple

import numpy as np

from rlfj_control.core.timebase import from_ns, stamp_ns

FAILED = 1      # rlfj_msgs/msg/FaultEvent.FAILED
RESTORED = 2    # rlfj_msgs/msg/FaultEvent.RESTORED

EXPECTED_TYPES = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/motor_states': 'sensor_msgs/msg/JointState',
    '/motor_commands': 'rlfj_msgs/msg/MotorCommand',
    '/controller_state': 'rlfj_msgs/msg/ControllerState',
    '/fault_events': 'rlfj_msgs/msg/FaultEvent',
    '/fault_requests': 'rlfj_msgs/msg/FaultEvent',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}

# ControllerState fields read, paper name -> message field (rosidl allows lower case only);
# all but e_L, r_L, u_m1, u_m2 may be left empty by a controller (read as nan)
CONTROLLER_ARRAYS = {
    'q_d': 'q_d', 'dq_d': 'dq_d', 'e_L': 'e_l', 'de_L': 'de_l', 'r_L': 'r_l', 'u_L': 'u_l',
    'eta_1': 'eta_1', 'eta_2': 'eta_2', 'u_eta_1': 'u_eta_1', 'u_eta_2': 'u_eta_2',
    'Pi_1': 'pi_1', 'Pi_2': 'pi_2', 'u_m1': 'u_m1', 'u_m2': 'u_m2'}
CONTROLLER_SCALARS = {
    'rho_L': 'rho_l', 'rho_eta_1': 'rho_eta_1', 'rho_eta_2': 'rho_eta_2',
    'rho_pi_1': 'rho_pi_1', 'rho_pi_2': 'rho_pi_2', 'gamma_2': 'gamma_2', 'x_norm': 'x_norm'}


class BagError(Exception):
    """A bag that cannot be written or read; the message is one line naming the problem."""


def _one_line(exc: BaseException) -> str:
    """An exception's text on one line, at most 300 characters."""
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + '...'


@dataclass
class JointStates:
    """sensor_msgs/JointState samples: stamp [s] (N,), names (n), arrays (N, n)."""

    stamp: np.ndarray
    log_time: np.ndarray
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass
class MotorCommands:
    """rlfj_msgs/MotorCommand samples: stamp [s] (N,), u_m1 and u_m2 [N m] (N, n)."""

    stamp: np.ndarray
    log_time: np.ndarray
    joint_names: list[str]
    u_m1: np.ndarray
    u_m2: np.ndarray


@dataclass
class ControllerStates:
    """rlfj_msgs/ControllerState samples, named after the paper (units: ControllerState.msg).

    Arrays (N, n): q_d, dq_d, e_L, de_L, r_L, u_L, eta_1, eta_2, u_eta_1, u_eta_2, Pi_1, Pi_2,
    u_m1, u_m2; scalars per sample (N,): rho_L, rho_eta_1, rho_eta_2, rho_pi_1, rho_pi_2,
    gamma_2, x_norm; ``law`` is the first sample's law string ('' when there are none).
    """

    stamp: np.ndarray
    log_time: np.ndarray
    joint_names: list[str]
    q_d: np.ndarray
    dq_d: np.ndarray
    e_L: np.ndarray
    de_L: np.ndarray
    r_L: np.ndarray
    u_L: np.ndarray
    eta_1: np.ndarray
    eta_2: np.ndarray
    u_eta_1: np.ndarray
    u_eta_2: np.ndarray
    Pi_1: np.ndarray
    Pi_2: np.ndarray
    u_m1: np.ndarray
    u_m2: np.ndarray
    rho_L: np.ndarray
    rho_eta_1: np.ndarray
    rho_eta_2: np.ndarray
    rho_pi_1: np.ndarray
    rho_pi_2: np.ndarray
    gamma_2: np.ndarray
    x_norm: np.ndarray
    law: str = ''


class FaultRecord(NamedTuple):
    """One rlfj_msgs/FaultEvent: kind is FAILED (1) or RESTORED (2)."""

    stamp_s: float
    joint: str
    actuator: int
    kind: int
    source: str


@dataclass
class BagData:
    """Everything read from one bag; a topic absent from the bag gives an empty entry."""

    path: Path
    topics: dict[str, str]        # topic -> type, every topic in the bag
    counts: dict[str, int]        # topic -> number of messages in the bag
    joint_states: JointStates
    motor_states: JointStates
    motor_commands: MotorCommands
    controller_state: ControllerStates
    fault_events: list[FaultRecord] = field(default_factory=list)
    fault_requests: list[FaultRecord] = field(default_factory=list)
    clock: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _stamp(msg: Any) -> float:
    """header.stamp in seconds, by the same conversion as every rlfj node."""
    return from_ns(stamp_ns(msg.header.stamp))


def _deserializer(typestore: Any) -> Callable[[bytes, str], Any]:
    """CDR deserialization that ignores bytes after the message.

    rosbags refuses more than 3 bytes after the message's end. rclpy's serialize_message
    (Jazzy) returns the buffer at its estimated size, with up to tens of bytes of junk after
    the message; bags written from it (for example with rosbag2_py) hold them, and every ROS
    2 reader ignores them. The definitions themselves are checked by AnyReader (type hashes).
    """
    def deserialize(raw: bytes, typename: str) -> Any:
        if len(raw) < 4 or bytes(raw[:2]) not in (b'\x00\x00', b'\x00\x01'):
            raise BagError(f'a {typename} message has no CDR encapsulation header')
        msgdef = typestore.get_msgdef(typename)
        func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
        return func(memoryview(raw)[4:], 0, msgdef.cls, typestore)[0]
    return deserialize


class _Stream:
    """Collects samples of one array-valued topic, checking the arrays keep one width."""

    def __init__(self, topic: str, names_field: str, arrays: dict[str, str],
                 optional: Iterable[str] = ()) -> None:
        self.topic, self.names_field, self.arrays = topic, names_field, arrays
        self.optional = set(optional)     # fields that may be empty: nan then
        self.stamps: list[float] = []
        self.log_times: list[float] = []
        self.names: list[str] | None = None
        self.rows: dict[str, list[np.ndarray]] = {k: [] for k in arrays}

    def add(self, msg: Any, log_time_ns: int) -> None:
        """Append one message's stamp, log time and arrays."""
        names = list(getattr(msg, self.names_field))
        if self.names is None:
            self.names = names
        elif names != self.names:
            raise BagError(f'{self.topic} message {len(self.stamps)} names {names}, '
                           f'the first named {self.names}')
        for key, attr in self.arrays.items():
            row = np.asarray(getattr(msg, attr), dtype=float)
            if row.size == 0 and key in self.optional:
                row = np.full(len(names), np.nan)
            if row.shape != (len(names),):
                raise BagError(f'{self.topic} message {len(self.stamps)}: {attr} has '
                               f'{row.size} entries for {len(names)} names')
            self.rows[key].append(row)
        self.stamps.append(_stamp(msg))
        self.log_times.append(log_time_ns * 1e-9)

    def result(self) -> dict[str, Any]:
        """The collected arrays: stamp and log_time (N,), each array field (N, n)."""
        width = len(self.names or [])
        out = {key: np.array(rows, dtype=float).reshape(len(rows), width)
               for key, rows in self.rows.items()}
        out.update(stamp=np.array(self.stamps), log_time=np.array(self.log_times))
        return out


def _fault(msg: Any) -> FaultRecord:
    """A FaultEvent message as a FaultRecord."""
    return FaultRecord(_stamp(msg), msg.joint, int(msg.actuator), int(msg.kind), msg.source)


def _check_folder(path: Path) -> None:
    """BagError unless ``path`` is a folder holding metadata.yaml."""
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    if not path.is_dir():
        raise BagError(f'{path} is not a bag folder (a rosbag2 bag is a folder with '
                       'metadata.yaml)')
    if not (path / 'metadata.yaml').is_file():
        raise BagError(f'{path} is not a rosbag2 bag: it has no metadata.yaml')


def read_bag(path: str | Path, require: Iterable[str] = ()) -> BagData:
    """Read the rlfj topics of the bag at ``path`` into a :class:`BagData`.

    Every topic in ``require`` must be in the bag with at least one message. Raises BagError
    for anything unreadable: not a folder, no metadata.yaml, no messages, a corrupt file, a
    topic of an unexpected type, arrays whose width changes within a topic.
    """
    from rosbags.highlevel import AnyReader

    path = Path(path)
    _check_folder(path)
    js = _Stream('/joint_states', 'name', {'position': 'position', 'velocity': 'velocity',
                                           'effort': 'effort'})
    ms = _Stream('/motor_states', 'name', {'position': 'position', 'velocity': 'velocity',
                                           'effort': 'effort'})
    mc = _Stream('/motor_commands', 'joint_names', {'u_m1': 'u_m1', 'u_m2': 'u_m2'})
    cs = _Stream('/controller_state', 'joint_names', CONTROLLER_ARRAYS,
                 optional=set(CONTROLLER_ARRAYS) - {'e_L', 'r_L', 'u_m1', 'u_m2'})
    cs_scalars: dict[str, list[float]] = {k: [] for k in CONTROLLER_SCALARS}
    laws: list[str] = []
    faults: dict[str, list[FaultRecord]] = {'/fault_events': [], '/fault_requests': []}
    clock: list[float] = []

    def controller(msg: Any, t: int) -> None:
        """A ControllerState: the arrays, the scalars, the law's name (first sample's)."""
        cs.add(msg, t)
        for key, attr in CONTROLLER_SCALARS.items():
            cs_scalars[key].append(float(getattr(msg, attr)))
        if not laws:
            laws.append(str(msg.law))

    handlers: dict[str, Callable[[Any, int], None]] = {
        '/joint_states': js.add, '/motor_states': ms.add, '/motor_commands': mc.add,
        '/controller_state': controller,
        '/fault_events': lambda m, t: faults['/fault_events'].append(_fault(m)),
        '/fault_requests': lambda m, t: faults['/fault_requests'].append(_fault(m)),
        '/clock': lambda m, t: clock.append(from_ns(stamp_ns(m.clock))),
    }
    try:
        with AnyReader([path]) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            counts = dict.fromkeys(topics, 0)
            for c in reader.connections:
                counts[c.topic] += c.msgcount
            if reader.message_count == 0:
                raise BagError(f'bag {path} is empty: no messages'
                               f' (topics: {", ".join(sorted(topics)) or "none"})')
            for topic in require:
                if not counts.get(topic):
                    raise BagError(
                        f'bag {path} has no topic {topic} (has: '
                        f'{", ".join(t for t in sorted(topics) if counts[t]) or "none"})')
            for topic, msgtype in topics.items():
                if topic in EXPECTED_TYPES and msgtype != EXPECTED_TYPES[topic]:
                    raise BagError(f'bag {path}: {topic} is of type {msgtype}, expected '
                                   f'{EXPECTED_TYPES[topic]}')
            wanted = [c for c in reader.connections if c.topic in handlers]
            deserialize = _deserializer(reader.typestore)
            for conn, log_time, raw in reader.messages(connections=wanted):
                handlers[conn.topic](deserialize(raw, conn.msgtype), log_time)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises many kinds on corrupt input: name the cause
        raise BagError(f'cannot read bag {path}: {_one_line(exc)}') from None

    cs_arrays = cs.result()
    return BagData(
        path=path, topics=topics, counts=counts,
        joint_states=JointStates(names=js.names or [], **js.result()),
        motor_states=JointStates(names=ms.names or [], **ms.result()),
        motor_commands=MotorCommands(joint_names=mc.names or [], **mc.result()),
        controller_state=ControllerStates(
            joint_names=cs.names or [], law=laws[0] if laws else '', **cs_arrays,
            **{k: np.array(v, dtype=float) for k, v in cs_scalars.items()}),
        fault_events=faults['/fault_events'], fault_requests=faults['/fault_requests'],
        clock=np.array(clock))


def read_mcap_independent(path: str | Path) -> dict[str, int]:
    """Decode every message of the bag (folder or .mcap file) with mcap-ros2-support.

    Returns the number of messages per topic. This shares no code with rosbags: it checks
    that a second reader decodes every message, custom types included. Raises BagError.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if not files:
            raise BagError(f'{path} holds no .mcap file')
    elif path.is_file():
        files = [path]
    else:
        raise BagError(f'bag {path} does not exist')
    counts: Counter[str] = Counter()
    for file in files:
        try:
            with open(file, 'rb') as f:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                for _, channel, _, _ in reader.iter_decoded_messages():
                    counts[channel.topic] += 1
        except Exception as exc:  # mcap raises many kinds on corrupt input
            raise BagError(f'cannot decode {file} with mcap: {_one_line(exc)}') from None
    return dict(counts)
