"""Writing rosbag2 bags (MCAP storage, metadata version 9, as ROS 2 Jazzy writes them).

:class:`BagWriter` wraps rosbags' ``Writer``: it stores already serialized CDR bytes, with
the message definitions and type hashes of a Jazzy typestore that also knows ``rlfj_msgs``
(registered from the package's ``.msg`` files), and each topic's offered QoS profiles in the
form rosbag2 itself records them (a YAML list in ``metadata.yaml``, a YAML string in the
MCAP channel's ``offered_qos_profiles`` metadata).

rosbags closes an MCAP chunk only once it holds 1 MiB, and keeps the open chunk in memory:
a recorder killed without closing would lose up to that much. rosbags has no option for the
chunk size, so the storage class here also closes a chunk once it holds ``chunk_bytes``
(64 KiB by default) and on :meth:`BagWriter.flush`, and flushes the file after each chunk.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Sequence

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

from rlfj_control.bag.reader import BagError

DEFAULT_CHUNK_BYTES = 64 * 1024
_REPO_MSG_DIR = Path(__file__).resolve().parents[2] / 'rlfj_msgs' / 'msg'


class _SmallChunkMcapWriter(McapWriter):
    """rosbags' MCAP storage, closing chunks at ``chunk_bytes`` and flushing each to the file."""

    chunk_bytes = DEFAULT_CHUNK_BYTES

    def write(self, connection, timestamp, data) -> None:  # noqa: ANN001 (rosbags' signature)
        """Write one message record; close the chunk once it holds ``chunk_bytes``."""
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() > self.chunk_bytes:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and push the file's buffer to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
        self.bio.flush()


class _Writer(Writer):
    """rosbags' Writer with the small-chunk MCAP storage."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _SmallChunkMcapWriter}


def package_msg_dir(package: str) -> Path | None:
    """The installed ``msg`` folder of ``package`` (ament index), or None if not installed."""
    try:
        from ament_index_python.packages import (PackageNotFoundError,
                                                 get_package_share_directory)
    except ImportError:
        return None
    try:
        path = Path(get_package_share_directory(package)) / 'msg'
    except (PackageNotFoundError, ValueError, LookupError):
        return None
    return path if path.is_dir() else None


def rlfj_msg_dir() -> Path:
    """``rlfj_msgs``' msg folder: the installed one, else the repository's ``rlfj_msgs/msg``."""
    return package_msg_dir('rlfj_msgs') or _REPO_MSG_DIR


def register_msg_dir(typestore: Any, msg_dir: Path, package: str | None = None) -> list[str]:
    """Register every ``*.msg`` of ``msg_dir`` in ``typestore`` (package: the parent folder's).

    Returns the type names registered, e.g. ``['rlfj_msgs/msg/FaultEvent', ...]``.
    """
    package = package or msg_dir.parent.name
    types: dict = {}
    for path in sorted(msg_dir.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(encoding='utf-8'),
                                        f'{package}/msg/{path.stem}'))
    if not types:
        raise BagError(f'no .msg files in {msg_dir}')
    typestore.register(types)
    return sorted(types)


def make_typestore() -> Any:
    """A rosbags ROS 2 Jazzy typestore that also holds the ``rlfj_msgs`` types."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    register_msg_dir(typestore, rlfj_msg_dir(), 'rlfj_msgs')
    return typestore


def _time(duration: Any) -> QosTime:
    """An rclpy Duration as rosbags' QosTime (sec, nsec)."""
    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def _enum(cls: type, value: Any) -> Any:
    """The rosbags QoS enum member of an rmw policy value (UNKNOWN if it has none)."""
    try:
        return cls(int(value))
    except ValueError:
        return cls.UNKNOWN


def qos_from_rclpy(profile: Any) -> Qos:
    """Convert an rclpy ``QoSProfile`` (for example a publisher's offer from the graph).

    The rmw enum values of rclpy and of rosbags' Qos are the same; durations become sec/nsec
    (an infinite duration reported by the graph stays 9223372036 s 854775807 ns, as in
    bags recorded by rosbag2).
    """
    return Qos(_enum(QosHistory, profile.history), int(profile.depth),
               _enum(QosReliability, profile.reliability),
               _enum(QosDurability, profile.durability),
               _time(profile.deadline), _time(profile.lifespan),
               _enum(QosLiveliness, profile.liveliness),
               _time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


class BagWriter:
    """A rosbag2 bag (MCAP) being written: add topics, write serialized messages, close.

    ``path`` is the bag folder; it must not exist. The MCAP file is ``<path>/<name>.mcap``;
    ``metadata.yaml`` is written by :meth:`close`. Use as a context manager or call close().
    """

    def __init__(self, path: str | Path, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 custom_data: dict[str, str] | None = None, msgtypes: Iterable[str] = ()
                 ) -> None:
        """Create the bag folder and its MCAP file. Every type of ``msgtypes`` is checked
        first (see :meth:`ensure_type`): a BagError then leaves nothing on disk."""
        self.path = Path(path)
        self.typestore = make_typestore()
        for msgtype in msgtypes:
            self.ensure_type(msgtype)
        self.counts: dict[str, int] = {}
        self._connections: dict[str, Any] = {}
        try:
            self._writer = _Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        except WriterError:
            raise BagError(f'bag path {self.path} exists already (a new bag needs a new path)'
                           ) from None
        # rosbags writes 'custom_data: null' when there is none; rosbag2 reads custom_data
        # as a map, so always write at least one entry.
        for key, value in {'writer': 'rlfj_control.bag.writer', **(custom_data or {})}.items():
            self._writer.set_custom_data(key, str(value))
        try:
            self._writer.open()
        except (WriterError, OSError) as exc:
            raise BagError(f'cannot create bag {self.path}: {exc}') from None
        storage = self._writer.storage
        if not (hasattr(storage, 'chunk') and hasattr(storage, 'close_chunk')):
            self._writer.abort()
            raise BagError('rosbags MCAP storage internals changed: pin rosbags==0.11.9')
        storage.chunk_bytes = int(chunk_bytes)
        self.mcap_path = Path(storage.path)

    def ensure_type(self, msgtype: str) -> None:
        """Make ``msgtype`` known, loading its package's .msg files from the ament index.

        Raises BagError if no definition can be found.
        """
        if msgtype in self.typestore.fielddefs:
            return
        package = msgtype.split('/')[0]
        msg_dir = package_msg_dir(package)
        if msg_dir is not None:
            try:
                register_msg_dir(self.typestore, msg_dir, package)
            except (TypesysError, BagError) as exc:
                raise BagError(f'cannot load the definitions of {package}: {exc}') from None
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f'no message definition for type {msgtype} (not in the Jazzy '
                           f'typestore, no .msg files of {package} installed)')

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] | Iterable[Any] = ()
                  ) -> None:
        """Add a topic of type ``msgtype`` ('pkg/msg/Name') with the offered QoS profiles.

        ``qos`` holds rosbags ``Qos`` objects or rclpy ``QoSProfile`` objects (converted).
        """
        if topic in self._connections:
            raise BagError(f'topic {topic} added twice')
        self.ensure_type(msgtype)
        profiles = [q if isinstance(q, Qos) else qos_from_rclpy(q) for q in qos]
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=profiles)
        self.counts[topic] = 0

    def write(self, topic: str, data: bytes | memoryview, log_time_ns: int) -> None:
        """Store one serialized (CDR) message of ``topic``, logged at ``log_time_ns``."""
        self._writer.write(self._connections[topic], int(log_time_ns), data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Close the open MCAP chunk and push it to the file (a later kill loses nothing
        written before)."""
        if not self.closed:
            self._writer.storage.flush()

    @property
    def closed(self) -> bool:
        """True once the bag is closed."""
        return self._writer.storage is None

    def close(self) -> Path:
        """Finish the MCAP file (summary, footer) and write metadata.yaml; return the bag path.

        Closing twice is harmless.
        """
        if not self.closed:
            self._writer.close()
        return self.path

    def __enter__(self) -> BagWriter:
        """The writer itself; the bag is closed when the block ends."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Close the bag (also after an exception: what was written stays readable)."""
        self.close()
