"""Recover a bag whose recorder was killed: ``bag_reindex BAG`` (or :func:`reindex`).

A recorder killed with SIGKILL (or a power cut) leaves an MCAP file without summary and footer
and no metadata.yaml. The mcap library's non-seeking reader still reads such a file record by
record; every chunk that reached the file whole (the recorder closes one every 0.5 s and
every 64 KiB) holds complete messages. :func:`reindex` copies the schemas, channels and the
messages of every complete chunk, byte for byte, into a new MCAP file with a summary, keeps
the original next to it as ``<name>.mcap.unindexed`` (drop it with ``--discard-original``)
and writes the rosbag2 ``metadata.yaml``, so both rosbags and mcap readers open the bag.
"""
from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import yaml

from rlfj_control.bag.reader import BagError, _one_line


@dataclass
class Recovered:
    """What :func:`reindex` recovered: messages per topic, and why reading stopped."""

    path: Path
    counts: dict[str, int]
    stopped: str          # '' when the file ended cleanly, else what the reader met


def _read_records(mcap: Path):
    """Schemas, channels, metadata and messages of the complete chunks, and the stop reason."""
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    schemas, channels, metadata, messages = {}, {}, [], []
    stopped = ''
    with open(mcap, 'rb') as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
        except Exception as exc:   # the end of a killed file: a truncated record, no footer
            stopped = f'{type(exc).__name__}: {_one_line(exc)}'
    return schemas, channels, metadata, messages, stopped


def _type_hash(msgtype: str) -> str:
    """RIHS01 hash of a type the rlfj typestore knows, else ''."""
    try:
        from rlfj_control.bag.writer import make_typestore
        return make_typestore().hash_rihs01(msgtype)
    except Exception:
        return ''


def reindex(bag: str | Path, keep_original: bool = True) -> Recovered:
    """Rewrite the killed bag's MCAP with a summary and write metadata.yaml; see the module
    docstring. Refuses a bag that has metadata.yaml already (it was closed properly)."""
    from mcap.writer import CompressionType, Writer

    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f'bag {bag} is not a folder')
    if (bag / 'metadata.yaml').exists():
        raise BagError(f'bag {bag} has a metadata.yaml: it was closed, nothing to recover')
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'bag {bag} holds {len(files)} .mcap files, expected 1')
    mcap = files[0]
    schemas, channels, metadata, messages, stopped = _read_records(mcap)
    if not channels:
        raise BagError(f'{mcap}: no channel could be read ({stopped or "empty file"})')

    tmp = mcap.with_name(mcap.name + '.reindexing')
    counts: Counter[str] = Counter()
    with open(tmp, 'wb') as out:
        writer = Writer(out, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='rlfj bag_reindex')
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in schemas.items()}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                    schema_ids.get(c.schema_id, 0), c.metadata)
                       for cid, c in channels.items()}
        for m in messages:
            writer.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time,
                               m.sequence)
            counts[channels[m.channel_id].topic] += 1
        for md in metadata:
            writer.add_metadata(md.name, md.metadata)
        writer.finish()
    if keep_original:
        os.replace(mcap, mcap.with_name(mcap.name + '.unindexed'))
    os.replace(tmp, mcap)

    times = [m.log_time for m in messages]
    start, end = (min(times), max(times)) if times else (0, 0)
    topics = []
    for c in channels.values():
        schema = schemas.get(c.schema_id)
        msgtype = schema.name if schema else ''
        try:
            qos = yaml.safe_load(c.metadata.get('offered_qos_profiles', '')) or []
        except yaml.YAMLError:
            qos = []
        topics.append({'message_count': counts[c.topic], 'topic_metadata': {
            'name': c.topic, 'offered_qos_profiles': qos, 'serialization_format': 'cdr',
            'type': msgtype, 'type_description_hash': _type_hash(msgtype)}})
    info = {
        'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': [mcap.name],
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': len(messages), 'topics_with_message_count': topics,
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': mcap.name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': end - start}, 'message_count': len(messages)}],
        'custom_data': {'reindexed_by': 'rlfj_control.bag.reindex',
                        'reindex_stopped_at': stopped or 'end of file'},
        'ros_distro': 'jazzy',
    }
    (bag / 'metadata.yaml').write_text(
        yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    return Recovered(bag, dict(counts), stopped)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='bag_reindex', description=__doc__.splitlines()[0])
    ap.add_argument('bag', type=Path, help='bag folder left by a killed recorder')
    ap.add_argument('--discard-original', action='store_true',
                    help='do not keep the unindexed MCAP file')
    args = ap.parse_args(argv)
    try:
        result = reindex(args.bag, keep_original=not args.discard_original)
    except BagError as exc:
        print(f'bag_reindex: {exc}', file=sys.stderr)
        return 2
    total = sum(result.counts.values())
    print(f'bag_reindex: {result.path}: recovered {total} messages '
          f"({', '.join(f'{t} {n}' for t, n in sorted(result.counts.items()))}); "
          f"reading stopped at: {result.stopped or 'end of file'}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
