"""MCAP bags, ROS 2 profile, CDR encoding, ros2msg schemas from the Jazzy type store.

Schemas come from a maintained source -- the ``rosbags`` Jazzy type store -- never from text
copied by hand. Bags are written in small chunks straight to an unbuffered file, so a crash
loses at most the chunk being filled; the reader is non-seeking and returns every complete
message of a truncated file.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from robot_control.errors import BagError

DEFAULT_CHUNK_SIZE = 16 * 1024


def message_definition(msgtype: str) -> str:
    """ros2msg text of ``msgtype`` (e.g. 'sensor_msgs/msg/JointState'), dependencies included."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text


def schema_name(msgtype: str) -> str:
    """The schema name ROS 2 uses in MCAP: 'pkg/msg/Type'."""
    return msgtype


class _FlushingFile:
    """A buffered file that hands every write (the writer writes whole chunks) to the OS."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, 'wb')

    def write(self, data: bytes) -> int:
        count = self._file.write(data)
        self._file.flush()
        return count

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class BagWriter:
    """Write ROS 2 messages given as dicts (see ``robot_control.messages``)."""

    def __init__(self, path: str | Path, chunk_size: int = DEFAULT_CHUNK_SIZE) -> None:
        from mcap_ros2.writer import Writer
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = _FlushingFile(self.path)
        self._writer = Writer(self._file, chunk_size=chunk_size)
        self._schemas: dict[str, Any] = {}
        self._topics: dict[str, str] = {}
        self._sequence = 0
        self.closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` with its message type (once)."""
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._writer.register_msgdef(schema_name(msgtype),
                                                                  message_definition(msgtype))
        self._topics[topic] = msgtype

    def write(self, topic: str, message: dict[str, Any], log_time_ns: int) -> None:
        """Append one message stamped with sim time (log and publish time alike)."""
        schema = self._schemas[self._topics[topic]]
        self._sequence += 1
        self._writer.write_message(topic, schema, message, log_time=log_time_ns,
                                   publish_time=log_time_ns, sequence=self._sequence)

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        if not self.closed:
            self._writer.finish()
            self._file.close()
            self.closed = True

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One decoded message."""

    topic: str
    msgtype: str
    log_time_ns: int
    message: Any


@dataclass
class BagContents:
    """Every complete message of a bag, by topic, in file order; ``truncated`` if cut short."""

    messages: dict[str, list[BagMessage]]
    truncated: bool
    problem: str = ''

    def topic(self, name: str) -> list[BagMessage]:
        """Messages on ``name`` ([] when absent)."""
        return self.messages.get(name, [])


def read_bag(path: str | Path) -> BagContents:
    """Decode a bag with the non-seeking reader, keeping whatever precedes a truncation."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}
    result: dict[str, list[BagMessage]] = {}
    truncated, problem = False, ''
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, skip_magic=False, emit_chunks=False)
        records: Iterator[Any] = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, EOFError, ValueError, IndexError, OSError, struct.error) as error:
                truncated, problem = True, f'{type(error).__name__}: {error}'
                break
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                schema = schemas[channel.schema_id]
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                message = decoders[channel.id](record.data)
                result.setdefault(channel.topic, []).append(
                    BagMessage(channel.topic, schema.name, record.log_time, message))
            elif isinstance(record, Chunk):  # pragma: no cover - emit_chunks=False
                continue
    if not result and not channels:
        if truncated:
            raise BagError(f'{path}: not a readable MCAP file ({problem})')
    return BagContents(result, truncated, problem)


def iter_topics(contents: BagContents) -> list[str]:
    """Topic names present."""
    return sorted(contents.messages)
