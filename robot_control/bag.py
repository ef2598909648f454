"""MCAP bags, ROS 2 profile, CDR encoding, ros2msg schemas from the Jazzy type store.

Schemas come from a maintained source -- the ``rosbags`` Jazzy type store -- never from text
copied by hand. Writing is O(1) per message: the mcap writer as designed, each finished chunk
handed to the OS at once (``_ChunkFlushedFile``), the summary written once at close, so a
crash loses at most the chunk being filled. The reader is non-seeking: it reads a file that
ends without a summary (after a crash) or truncated some other way, checks every chunk's CRC
and reports a corrupt chunk with the time range it covered; ``recover_bag`` writes a complete
bag (summary, footer) from such a file.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Generator, Iterator, cast

from robot_control.errors import BagError
from robot_control.outputs import OutputFile, same_file, written
from robot_control.params import ParamSpec, table

DEFAULT_CHUNK_SIZE = 16 * 1024
MCAP_MAGIC = b'\x89MCAP0\r\n'  # how every MCAP file starts (and ends)
ROS_DISTRO = 'jazzy'  # the distro the schemas come from (its type store)
ROSBAG2_METADATA = 'rosbag2'  # the Metadata record rosbag2 reads the bag's metadata from


def rosbag2_metadata(topics: dict[str, tuple[str, int]], start_ns: int, end_ns: int
                     ) -> dict[str, str]:
    """The ``rosbag2`` Metadata record of a bag -- ``serialized_metadata``, the YAML of
    rosbag2's BagMetadata (version 9), as ``ros2 bag record`` writes it at close -- so that
    ``ros2 bag info`` shows the ROS distro. ``topics``: name -> (message type, count). No file
    names (rosbag2 takes them from the file it opens): a bag's bytes do not depend on its
    name."""
    import yaml
    def duration() -> dict[str, int]:  # (a new dict each time: YAML without aliases)
        return {'nanoseconds': max(0, end_ns - start_ns)}

    def start() -> dict[str, int]:
        return {'nanoseconds_since_epoch': start_ns}
    count = sum(n for _, n in topics.values())
    metadata = {
        'version': 9, 'storage_identifier': 'mcap', 'duration': duration(),
        'starting_time': start(), 'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': topic, 'type': msgtype, 'serialization_format': 'cdr',
                                'offered_qos_profiles': [], 'type_description_hash': ''},
             'message_count': n}
            for topic, (msgtype, n) in topics.items()],
        'compression_format': '', 'compression_mode': '', 'relative_file_paths': [],
        'files': [], 'custom_data': {}, 'ros_distro': ROS_DISTRO}
    return {'serialized_metadata': yaml.safe_dump(metadata, sort_keys=False)}


class _TopicCounts:
    """What a bag's rosbag2 metadata says, gathered as its messages are written: each
    topic's message type and count, and the span of their log times."""

    def __init__(self) -> None:
        self.types: dict[str, str] = {}  # topic -> message type
        self.counts: dict[str, int] = {}  # topic -> messages written
        self.first_ns, self.last_ns = 1 << 63, 0

    def add(self, topic: str, log_time_ns: int) -> None:
        """One message of ``topic`` logged at ``log_time_ns``."""
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if log_time_ns < self.first_ns:
            self.first_ns = log_time_ns
        if log_time_ns > self.last_ns:
            self.last_ns = log_time_ns

    def metadata(self) -> dict[str, str]:
        """The ``rosbag2`` Metadata record's content (``rosbag2_metadata``)."""
        return rosbag2_metadata({t: (self.types[t], n) for t, n in self.counts.items()},
                                self.first_ns if self.counts else 0, self.last_ns)

# The recorder node's parameters (declared here so they are known without ROS).
RECORDER_PARAMETERS = table([
    ParamSpec('output', 'out/recording.mcap', '', 'bag file to write', runtime=False),
    ParamSpec('topics', ['/joint_states', '/motor_voltage', '/wrench',
                         '/sim_bridge/applied_voltage', '/tf', '/tf_static',
                         '/robot_description', '/sim_bridge/plant_description',
                         '/sim_bridge/environment', '/sim_bridge/wrench_marker'], '',
              "topics to record (the graph's own -- the scene a viewer draws included -- and "
              '/<controller>/desired|state, at once; others as they appear; every */desired '
              'and */state is added when discovered)', runtime=False),
    ParamSpec('chunk_size', DEFAULT_CHUNK_SIZE, 'bytes', 'MCAP chunk size: what a crash can '
              'lose at most', minimum=512, maximum=1 << 24, runtime=False),
])


def message_definition(msgtype: str) -> str:
    """ros2msg text of ``msgtype`` (e.g. 'sensor_msgs/msg/JointState'), dependencies included:
    the package's own types from ``jazzy_definitions`` (generated from the store, which costs
    ~0.25 s to import: more than a short recorded run), any other from the store itself."""
    from robot_control.jazzy_definitions import DEFINITIONS
    return DEFINITIONS.get(msgtype) or store_definition(msgtype)


def store_definition(msgtype: str) -> str:
    """ros2msg text of ``msgtype`` from the ``rosbags`` Jazzy type store."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text


def definitions_module() -> str:
    """The text of ``robot_control/jazzy_definitions.py``, generated from the type store for
    the types the package writes (test_bag_schemas checks the file equals it)."""
    from robot_control import messages
    types = (messages.JOINT_STATE, messages.WRENCH_STAMPED, messages.JOINT_TRAJECTORY)
    lines = ['"""ros2msg definitions of the message types robot_control writes, generated from '
             'the\n``rosbags`` Jazzy type store by ``robot_control.bag.definitions_module`` -- '
             'never edited by\nhand (test_bag_schemas regenerates and compares)."""', '',
             'DEFINITIONS = {']
    for msgtype in types:
        lines.append(f'    {msgtype!r}: (')
        for line in store_definition(msgtype).splitlines(keepends=True):
            lines.append(f'        {line!r}')
        lines.append('    ),')
    return '\n'.join(lines + ['}', ''])


class _ChunkFlushedFile:
    """The file under an MCAP writer, unbuffered (duck-typed: a RawIOBase would get wrapped
    in a BufferedWriter by the mcap writer): every record the writer emits -- a whole
    chunk at a time once it is full -- goes to the operating system at once, so ``kill -9``
    loses only the chunk being filled. The summary is written once, at close; a file without
    it is still read record by record (``read_bag``) and ``recover_bag`` completes it.
    ``atomic``: written as ``NAME.partial-PID`` (what a kill -9 leaves) and put in place
    under ``path`` only once complete (``outputs.OutputFile``)."""

    def __init__(self, path: Path, atomic: bool = True, keep_unfinished: bool = False
                 ) -> None:
        self.closed = False
        self.keep_unfinished = keep_unfinished  # a close that failed leaves the partial file
        self.output = OutputFile(path) if atomic else None
        self._fd = os.open(path if self.output is None else self.output.temporary,
                           os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._position = 0

    def write(self, data: Any) -> int:
        view = memoryview(data)
        written = 0
        while written < len(view):
            written += os.write(self._fd, view[written:])
        self._position += written
        return written

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is held back."""

    def close(self, complete: bool = True) -> None:
        """Close the file (idempotent); an atomic one is put in place when ``complete``,
        else removed (kept where ``keep_unfinished``: ``bag recover`` reads it)."""
        if not self.closed:
            self.closed = True
            os.close(self._fd)
            if self.output is not None and complete:
                self.output.commit()
            elif self.output is not None and not self.keep_unfinished:
                self.output.discard()

    def close_after(self, finish: Callable[[], None]) -> None:
        """Call ``finish`` (which writes the bag's end), then close: complete only if it
        returned."""
        complete = False
        try:
            finish()
            complete = True
        finally:
            self.close(complete)


class _FlushedWriter:
    """What both writers share: the chunk-flushed file, the sequence, closing. ``atomic``:
    the bag appears under ``path`` only once closed (``_ChunkFlushedFile``): until then it is
    ``NAME.partial-PID`` (``writing``), which a kill -9 leaves for ``bag recover``; otherwise
    it streams to ``path`` itself."""

    def __init__(self, path: str | Path, atomic: bool, keep_unfinished: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = _ChunkFlushedFile(self.path, atomic, keep_unfinished)
        self._sequence = 0
        self.closed = False
        self._topics_written = _TopicCounts()

    def _started(self, mcap_writer: Any) -> None:
        self._mcap = mcap_writer

    @property
    def writing(self) -> Path:
        """The file written until the bag is closed (``path`` itself unless ``atomic``)."""
        output = self._file.output
        return self.path if output is None else output.temporary

    def _next_sequence(self, topic: str, log_time_ns: int) -> int:
        """The next message's sequence number; counts it for the rosbag2 metadata."""
        self._topics_written.add(topic, log_time_ns)
        self._sequence += 1
        return self._sequence

    def close(self) -> None:
        """Write the last chunk, the rosbag2 metadata, the summary and the footer, and close
        the file (idempotent)."""
        if not self.closed:
            self.closed = True
            self._file.close_after(self._finish)

    def _finish(self) -> None:
        self._mcap.add_metadata(ROSBAG2_METADATA, self._topics_written.metadata())
        self._mcap.finish()

    def __enter__(self) -> '_FlushedWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class BagWriter(_FlushedWriter):
    """Write ROS 2 messages given as dicts (see ``robot_control.messages``); the bag appears
    under ``path`` once closed (``atomic``, see ``_FlushedWriter``)."""

    def __init__(self, path: str | Path, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 atomic: bool = True) -> None:
        from mcap_ros2.writer import Writer
        super().__init__(path, atomic)
        self._writer = Writer(cast(Any, self._file), chunk_size=chunk_size)
        self._started(self._writer._writer)
        self._schemas: dict[str, Any] = {}
        self._topics: dict[str, str] = {}

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` with its message type (once)."""
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._writer.register_msgdef(msgtype,
                                                                  message_definition(msgtype))
        self._topics[topic] = self._topics_written.types[topic] = msgtype

    def write(self, topic: str, message: dict[str, Any], log_time_ns: int) -> None:
        """Append one message stamped with sim time (log and publish time alike)."""
        schema = self._schemas[self._topics[topic]]
        self._writer.write_message(topic, schema, message, log_time=log_time_ns,
                                   publish_time=log_time_ns,
                                   sequence=self._next_sequence(topic, log_time_ns))


class RawBagWriter(_FlushedWriter):
    """Write messages that are already CDR-serialized (from rclpy raw subscriptions), as the
    recorder node does: under ``NAME.partial-PID`` until closed, then renamed onto ``path``
    (``atomic``, see ``_FlushedWriter``); a close that fails (a full disk) leaves the partial
    file, the recording so far, for ``bag recover``."""

    def __init__(self, path: str | Path, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 atomic: bool = True) -> None:
        from mcap.writer import CompressionType, Writer
        super().__init__(path, atomic, keep_unfinished=True)
        self._writer = Writer(cast(Any, self._file), chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='robot_control')
        self._started(self._writer)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, latched: bool = False) -> None:
        """Declare ``topic`` (once) with its Jazzy schema; ``latched``: its publisher offers
        it transient local (the channel says so, for ``ros2 bag play``)."""
        from robot_control.bag_blocks import LATCHED_QOS
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._writer.register_schema(
                msgtype, 'ros2msg', message_definition(msgtype).encode())
        if topic not in self._channels:
            self._channels[topic] = self._writer.register_channel(
                topic, 'cdr', self._schemas[msgtype],
                metadata={'offered_qos_profiles': LATCHED_QOS} if latched else {})
            self._topics_written.types[topic] = msgtype

    def write_raw(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Append one serialized message."""
        self._writer.add_message(self._channels[topic], log_time=log_time_ns, data=data,
                                 publish_time=log_time_ns,
                                 sequence=self._next_sequence(topic, log_time_ns))


@dataclass(frozen=True)
class BagMessage:
    """One decoded message; ``data`` is its serialized form (CDR)."""

    topic: str
    msgtype: str
    log_time_ns: int
    message: Any
    data: bytes = b''

    @property
    def stamp_ns(self) -> int:
        """The tick the message belongs to: its header stamp, else the log time.

        A recorder that logs receive time (``ros2 bag record``) and one that logs the stamp
        (ours) give the same answer here, which is what replay pairs by.
        """
        header = getattr(self.message, 'header', None)
        if header is None:
            return self.log_time_ns
        return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


@dataclass(frozen=True)
class CorruptChunk:
    """A chunk whose data failed its CRC (or did not decompress): its messages were dropped."""

    start_ns: int
    end_ns: int
    reason: str

    def describe(self) -> str:
        """'t=0.100000..0.120000 s: crc validation failed ...'."""
        return f't={self.start_ns * 1e-9:.6f}..{self.end_ns * 1e-9:.6f} s: {self.reason}'


@dataclass
class BagContents:
    """Every complete message of a bag, by topic, in file order; ``truncated`` if cut short,
    ``summary`` if it ends in a summary and footer (closed cleanly), ``corrupt`` chunks;
    ``undecoded``: topic -> (messages, why) of the messages left out because they could not be
    decoded (another encoding than CDR with a ros2msg schema, or CDR that does not parse)."""

    messages: dict[str, list[BagMessage]]
    truncated: bool
    problem: str = ''
    corrupt: list[CorruptChunk] = field(default_factory=list)
    summary: bool = True
    undecoded: dict[str, tuple[int, str]] = field(default_factory=dict)

    def topic(self, name: str) -> list[BagMessage]:
        """Messages on ``name`` ([] when absent)."""
        return self.messages.get(name, [])

    def left_out(self, topic: str, why: str) -> None:
        """One message of ``topic`` not decoded, for ``why`` (the first reason is kept)."""
        count, first = self.undecoded.get(topic, (0, why))
        self.undecoded[topic] = (count + 1, first)

    def undecoded_lines(self) -> list[str]:
        """'/topic: 3 messages not decoded (why)' per topic left out."""
        return [f'{topic}: {count} message{"s" if count != 1 else ""} not decoded ({why})'
                for topic, (count, why) in self.undecoded.items()]


def check_mcap(path: Path) -> None:
    """Raise BagError unless ``path`` starts as an MCAP file does (its magic bytes)."""
    try:
        with open(path, 'rb') as stream:
            start = stream.read(len(MCAP_MAGIC))
    except OSError as error:
        raise BagError(f'{path}: cannot read: {error.strerror or error}') from None
    if not start:
        raise BagError(f'{path}: empty (0 bytes): not an MCAP bag')
    if start != MCAP_MAGIC:
        raise BagError(f'{path}: not an MCAP file (it does not start with the MCAP magic '
                       'bytes)')


def bag_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag: the file itself, or those of a ``ros2 bag record`` directory."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if not path.is_dir():
        return [path]
    files = sorted(path.glob('*.mcap'), key=lambda p: (len(p.name), p.name))  # rb_2 < rb_10
    if not files:
        raise BagError(f'{path}: a directory without .mcap files (pass an .mcap file, or the '
                       'directory `ros2 bag record -s mcap` wrote)')
    return files


def read_bag(path: str | Path) -> BagContents:
    """Decode a bag (a file or a ros2 bag directory) with the non-seeking reader, keeping
    whatever precedes a truncation and checking every chunk's CRC."""
    contents = BagContents({}, False)
    for message in iter_bag(path, contents):
        contents.messages.setdefault(message.topic, []).append(message)
    return contents


def iter_bag(path: str | Path, contents: BagContents) -> Iterator[BagMessage]:
    """Every complete message of a bag in file order, decoded one at a time (memory stays
    flat); ``contents`` -- its messages left alone -- gets the truncation, corrupt chunks
    and whether a summary ended the file, once the iteration is over."""
    problems = []
    for file in bag_files(path):
        cut = yield from _file_messages(file, contents)
        if cut:
            contents.truncated = True
            problems.append(cut if file == Path(path) else f'{file.name}: {cut}')
    contents.problem = '; '.join(problems)


def plant_description_of_bag(path: str | Path) -> Any:
    """The plant's RobotDescription a bag carries, or None: from sim_bridge's plant
    description topic, or -- in a bag written before the URDF took ``/robot_description`` --
    from the JSON once published there."""
    from robot_control import messages as msgs
    from robot_control.model import description_from_json
    contents = read_bag(path)
    for topic in (msgs.TOPIC_PLANT_DESCRIPTION, msgs.TOPIC_ROBOT_DESCRIPTION):
        for message in contents.topic(topic):
            text = message.message.data
            if text.lstrip().startswith('{'):  # (the URDF is XML)
                return description_from_json(text)
    return None


def bag_topics(path: str | Path) -> dict[str, int]:
    """Messages per topic: from the summary of each file when it has one (no message is
    read), else by reading the file."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    counts: dict[str, int] = {}
    for file in bag_files(path):
        summary = None
        try:
            with open(file, 'rb') as stream:
                summary = make_reader(stream).get_summary()
        except (McapError, EOFError, ValueError, OSError, struct.error):
            summary = None
        if summary is not None and summary.statistics is not None:
            for channel_id, count in summary.statistics.channel_message_counts.items():
                topic = summary.channels[channel_id].topic
                counts[topic] = counts.get(topic, 0) + count
            continue
        for message in _file_messages(file, BagContents({}, False)):
            counts[message.topic] = counts.get(message.topic, 0) + 1
    return counts


def _records(path: Path) -> Iterator[tuple[Any, str]]:
    """(record, '') for every record of an MCAP file, chunks opened and CRC-checked; a corrupt
    chunk comes as (chunk, reason); a truncation ends the stream with (None, reason)."""
    from mcap.exceptions import McapError
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    errors = (McapError, EOFError, ValueError, IndexError, OSError, struct.error)
    with open(path, 'rb') as stream:
        records = StreamReader(stream, skip_magic=False, emit_chunks=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except errors as error:
                yield None, f'{type(error).__name__}: {error}'
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as error:  # CRC, zstd/lz4 or record errors: all corruption
                    yield record, f'{type(error).__name__}: {error}'
                    continue
                for item in inner:
                    yield item, ''
            else:
                yield record, ''


def _file_messages(path: Path, contents: BagContents
                   ) -> Generator[BagMessage, None, str]:
    """The messages of one MCAP file; returns what the reader said at a truncation ('' when
    the file is whole) and notes corrupt chunks and a missing summary in ``contents``."""
    from mcap.records import Channel, Footer, Message, Schema
    from mcap_ros2.decoder import DecoderFactory

    check_mcap(path)
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}  # channel id -> decoder, or the reason there is none
    footer = False
    for record, problem in _records(path):
        if record is None:
            if not channels:
                raise BagError(f'{path}: not a readable MCAP file: it ends before its first '
                               f'channel ({problem})')
            contents.summary = False
            return problem or 'truncated'
        if problem:  # a corrupt chunk
            contents.corrupt.append(CorruptChunk(record.message_start_time,
                                                 record.message_end_time, problem))
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                contents.left_out(f'<channel {record.channel_id}>', 'no such channel')
                continue
            if channel.id not in decoders:
                decoders[channel.id] = _decoder(factory, channel, schemas)
            decoder = decoders[channel.id]
            if isinstance(decoder, str):
                contents.left_out(channel.topic, decoder)
                continue
            try:
                message = decoder(record.data)
            except Exception as error:  # foreign bytes: any error of the CDR parser
                contents.left_out(channel.topic, f'the CDR does not parse: '
                                  f'{type(error).__name__}: {error}')
                continue
            yield BagMessage(channel.topic, schemas[channel.schema_id].name, record.log_time,
                             message, bytes(record.data))
        elif isinstance(record, Footer):
            footer = True
    contents.summary = contents.summary and footer
    return ''


def _decoder(factory: Any, channel: Any, schemas: dict[int, Any]) -> Any:
    """The decoder of ``channel``'s messages, or why there is none (a string)."""
    schema = schemas.get(channel.schema_id)
    if schema is None:
        return f'{channel.message_encoding or "no"} encoding without a schema'
    if channel.message_encoding != 'cdr' or schema.encoding != 'ros2msg':
        return (f'{channel.message_encoding} encoding, {schema.encoding} schema: only CDR '
                'with a ros2msg schema is read')
    try:
        return factory.decoder_for(channel.message_encoding, schema)
    except Exception as error:  # a schema text the ros2msg parser refuses
        return f'its schema {schema.name} does not parse: {type(error).__name__}: {error}'


def recover_bag(source: str | Path, target: str | Path, replace: bool = False
                ) -> tuple[int, BagContents]:
    """Write a complete bag (chunks, summary, footer) from every readable message of
    ``source`` -- a bag left by a crash (a ``.partial-PID`` file among them), truncated, or with
    corrupt chunks. Returns the number of messages written and what was read.

    Nothing of the user's is lost: ``target`` is refused when it exists (unless ``replace``),
    when it is one of the source's files (by identity: a hard or symbolic link too) or lies in
    the source's bag directory, and every source file must be MCAP; the recovered bag is
    written under a temporary name and put in place only once complete (``outputs``)."""
    source, target = Path(source), Path(target)
    files = bag_files(source)
    for file in files:
        if same_file(file, target):
            raise BagError(f'{target}: is the bag to recover; write the recovered bag '
                           'elsewhere')
    if source.is_dir() and same_file(target.parent, source):
        raise BagError(f'{target}: is inside the bag directory {source} (it would become '
                       'part of the bag); write the recovered bag elsewhere')
    for file in files:
        check_mcap(file)
    if os.path.lexists(target) and not replace:
        raise BagError(f'{target}: exists; give another name (or --force to replace it)')
    with written(target) as temporary:
        return _recover(files, temporary)


def _recover(files: list[Path], target: Path) -> tuple[int, BagContents]:
    from mcap.records import Channel, Message, Schema
    from mcap.writer import CompressionType, Writer

    contents = BagContents({}, False)
    schema_ids: dict[int, int] = {0: 0}  # (0: a channel without a schema)
    channel_ids: dict[int, int] = {}
    schema_names: dict[int, str] = {0: ''}  # (the source's ids)
    topics: dict[int, str] = {}  # source channel id -> topic
    written_topics = _TopicCounts()
    written = 0
    with open(target, 'wb') as output:
        writer = Writer(output, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='robot_control recover')
        for file in files:
            for record, problem in _records(file):
                if record is None:
                    contents.truncated, contents.problem = True, problem
                    break
                if problem:
                    contents.corrupt.append(CorruptChunk(record.message_start_time,
                                                         record.message_end_time, problem))
                elif isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(record.name,
                                                                   record.encoding,
                                                                   record.data)
                    schema_names[record.id] = record.name
                elif isinstance(record, Channel) and record.id not in channel_ids \
                        and record.schema_id in schema_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schema_ids[record.schema_id],
                        dict(record.metadata))
                    topics[record.id] = record.topic
                    written_topics.types[record.topic] = schema_names[record.schema_id]
                elif isinstance(record, Message) and record.channel_id in channel_ids:
                    writer.add_message(channel_ids[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                    written_topics.add(topics[record.channel_id], record.log_time)
                    written += 1
        writer.add_metadata(ROSBAG2_METADATA, written_topics.metadata())
        writer.finish()
    return written, contents
