"""Recording a lockstep run a block of ticks at a time: the CDR and the MCAP records of many
messages written as numpy columns, so recording costs the loop about one array copy per tick.

Every message of a run's topic has one shape (the same names, the same array lengths), so
its CDR bytes are one template with the stamp and the float64 values at fixed offsets. The
template is encoded by the ``mcap_ros2`` encoder from the Jazzy schema, and the offsets are
found in it by encoding unique marker values (``FixedShapeMessage``); a tick -- every topic's
Message record in the order the graph publishes them -- is then one fixed-size row, and a
chunk of ticks is one numpy array. The file is written with ``mcap``'s record types: header,
schemas and channels, then per chunk a Chunk (LZ4, CRC) and its MessageIndex records, and at
close the summary (schemas, channels, statistics, chunk indexes, summary offsets) and footer,
as ``mcap.writer.Writer.finish`` writes them -- by a writer process, so that recording costs
the loop only handing over the numbers. A crash loses at most the ticks not yet handed over;
``bag.read_bag`` reads a file that ends without a summary and ``bag.recover_bag`` completes
it.
"""

from __future__ import annotations

import atexit
import os
import struct
import zlib
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from robot_control.bag import (MCAP_MAGIC, ROSBAG2_METADATA, _ChunkFlushedFile,
                                message_definition, rosbag2_metadata)
from robot_control.messages import nanoseconds_array
from robot_control.outputs import partial_name

# what a crash can lose at most: one chunk, of this much sim time or this many bytes (mcap's
# own default chunk size: a quarter second of ticks is less on every robot here, arm7's
# 3.4 kB ticks included, so the loop hands over whole chunks)
CHUNK_SECONDS = 0.25
CHUNK_BYTES = 1 << 20

_MESSAGE_OPCODE = 0x05
_MESSAGE_INDEX_OPCODE = 0x07
_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log, publish
_STAMP_SEC, _STAMP_NANOSEC = 0x3A5A5A5A, 0x3B5B5B5B
# rosbag2's record of a publisher's QoS (its YAML, metadata version 9) for the latched topics:
# reliable, transient local, depth 1 -- what their publishers offer, and what RViz asks of
# /robot_description and /tf_static
_INFINITE = '{sec: 9223372036, nsec: 854775807}'
LATCHED_QOS = (f'- history: keep_last\n  depth: 1\n  reliability: reliable\n'
               f'  durability: transient_local\n  deadline: {_INFINITE}\n'
               f'  lifespan: {_INFINITE}\n  liveliness: automatic\n'
               f'  liveliness_lease_duration: {_INFINITE}\n'
               '  avoid_ros_namespace_conventions: false\n')


def _marker(index: int) -> float:
    """A float64 no message value equals by accident, one per value slot."""
    return float.fromhex(f'0x1.{0x5a5a5a0000000 + index:013x}p+777')


def _encoder(msgtype: str) -> Callable[[Any], bytes]:
    from mcap_ros2._dynamic import serialize_dynamic
    return serialize_dynamic(msgtype, message_definition(msgtype))[msgtype]


def cdr(msgtype: str, message: dict[str, Any]) -> bytes:
    """The CDR bytes of one message given as a dict (for messages sent once: a latched
    description, the static frames, the environment's markers)."""
    return bytes(_encoder(msgtype)(message))


class Fixed(float):
    """A float of a message that is the same in every message of its shape (a marker's
    colour, a float32 field): ``FixedShapeMessage`` keeps it in the template."""


class FixedShapeMessage:
    """The CDR bytes of one message shape: ``template``, the offsets of its stamps (one per
    header: a TFMessage has one per transform, all set to the tick's time) and of every
    float64 value, in the order ``values(sample)`` lists them (a ``Fixed`` float is part of
    the template)."""

    def __init__(self, msgtype: str, sample: dict[str, Any]) -> None:
        self.msgtype = msgtype
        slots = [0]

        def mark(value: Any) -> Any:
            if isinstance(value, dict):
                if set(value) == {'sec', 'nanosec'} and 'stamp' not in value:
                    return value
                return {k: (({'sec': _STAMP_SEC, 'nanosec': _STAMP_NANOSEC})
                            if k == 'stamp' else mark(v)) for k, v in value.items()}
            if isinstance(value, list):
                return [mark(v) for v in value]
            if isinstance(value, float) and not isinstance(value, Fixed):
                slots[0] += 1
                return _marker(slots[0] - 1)
            return value
        self.template = bytes(_encoder(msgtype)(mark(sample)))
        self.n_values = slots[0]
        self.stamp_offsets = self._find_all(struct.pack('<iI', _STAMP_SEC, _STAMP_NANOSEC))
        self.stamp_offset = self.stamp_offsets[0]
        self.value_offsets = np.array([self._find(struct.pack('<d', _marker(i)))
                                       for i in range(self.n_values)], dtype=np.int64)

    def _find(self, pattern: bytes) -> int:
        at = self.template.find(pattern)
        if at < 0 or self.template.find(pattern, at + 1) >= 0:
            raise ValueError(f'{self.msgtype}: a value is not at one fixed place in its CDR')
        return at

    def _find_all(self, pattern: bytes) -> list[int]:
        """Every place of ``pattern`` (at least one)."""
        found, at = [], self.template.find(pattern)
        while at >= 0:
            found.append(at)
            at = self.template.find(pattern, at + len(pattern))
        if not found:
            raise ValueError(f'{self.msgtype}: no header stamp in its CDR')
        return found

    @staticmethod
    def values(sample: Any) -> list[float]:
        """Every float of a message dict, in the order the offsets follow (depth first)."""
        out: list[float] = []

        def walk(value: Any) -> None:
            if isinstance(value, dict):
                for key, item in value.items():
                    if key != 'stamp':
                        walk(item)
            elif isinstance(value, list):
                for item in value:
                    walk(item)
            elif isinstance(value, float) and not isinstance(value, Fixed):
                out.append(value)
        walk(sample)
        return out


@dataclass(frozen=True)
class TickTopic:
    """One topic of a tick: its name and the shape of its messages (from a first sample)."""

    topic: str
    message: FixedShapeMessage


class TickBagWriter:
    """An MCAP bag (ROS 2 profile) written a chunk of ticks at a time, each tick one message
    on every topic, all stamped and logged at the tick's time; a chunk holds
    ``CHUNK_SECONDS`` of ticks at ``period`` (at most ``CHUNK_BYTES``). It writes in this
    process; ``TickBagProcess`` runs one in a writer process. The bag is written as
    ``NAME.partial-PID`` and renamed onto ``path`` once closed (``discard`` removes it
    instead); a crash of the process leaves the partial file, which ``bag.recover_bag``
    completes."""

    def __init__(self, path: str | Path, topics: Sequence[TickTopic], period: float,
                 latched: Sequence[tuple[str, str, dict[str, Any]]] = ()) -> None:
        """``latched``: (topic, message type, message) sent once -- the descriptions, the
        static frames, the environment's markers --, written before the first tick and
        logged at its time (their channels say transient local, as their publishers offer
        them, so that ``ros2 bag play`` offers them so too)."""
        from mcap.data_stream import RecordBuilder
        from mcap.records import Channel, Schema
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.topics = list(topics)
        self.latched = list(latched)
        self._latched_sent: list[tuple[str, str, dict[str, Any]]] = []
        self._latched_channels: list[Channel] = []
        self.closed = False
        self._file = _ChunkFlushedFile(self.path)
        self._records = RecordBuilder()
        self._schemas: dict[str, Schema] = {}
        self._channels: list[Channel] = []
        self._chunk_indexes: list[Any] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._start_ns: int | None = None
        self._end_ns = 0
        self._sequence = 0
        try:
            self._start()
        except BaseException:  # (a full disk already): no partial file left
            self.discard()
            raise
        self._layout()
        self.chunk_ticks = max(1, min(int(round(CHUNK_SECONDS / period)),
                                      CHUNK_BYTES // self.tick_size))

    def _start(self) -> None:
        """The magic, the header, every schema and channel."""
        from mcap.records import Channel, Header, Schema
        from mcap.well_known import SchemaEncoding
        self._file.write(MCAP_MAGIC)
        Header(profile='ros2', library='robot_control').write(self._records)
        named = [(item.topic, item.message.msgtype, False) for item in self.topics] + \
            [(topic, msgtype, True) for topic, msgtype, _ in self.latched]
        for count, (topic, msgtype, latched) in enumerate(named):
            if msgtype not in self._schemas:
                schema = Schema(id=len(self._schemas) + 1, name=msgtype,
                                encoding=SchemaEncoding.ROS2,
                                data=message_definition(msgtype).encode())
                self._schemas[msgtype] = schema
                schema.write(self._records)
            channel = Channel(id=count + 1, topic=topic, message_encoding='cdr',
                              schema_id=self._schemas[msgtype].id,
                              metadata={'offered_qos_profiles': LATCHED_QOS} if latched else {})
            (self._latched_channels if latched else self._channels).append(channel)
            channel.write(self._records)
        self._file.write(self._records.end())

    def _layout(self) -> None:
        """One tick as bytes: the template of each Message record in publishing order, and
        where each variable byte goes -- first the float64 values (every topic's, in order),
        then per message its uint32 words: sequence, log time, publish time (two words
        each), then sec and nanosec of each of its stamps."""
        template = bytearray()
        value_columns: list[np.ndarray] = []
        meta_columns: list[np.ndarray] = []
        sources: list[int] = []  # per word: which of the tick's 7 words it is
        steps: list[int] = []  # per word: added to it (the sequence: the message's place)
        self.message_offsets = []
        word = np.arange(4)
        for index, (channel, item) in enumerate(zip(self._channels, self.topics)):
            message = item.message
            at = len(template)
            self.message_offsets.append(at)
            template += struct.pack('<BQHIQQ', _MESSAGE_OPCODE,
                                    _MESSAGE_HEADER - 9 + len(message.template), channel.id,
                                    0, 0, 0)
            template += message.template
            body = at + _MESSAGE_HEADER
            value_columns += [body + offset + np.arange(8) for offset in message.value_offsets]
            meta_columns += [at + 11 + word, at + 15 + word, at + 19 + word, at + 23 + word,
                             at + 27 + word]
            sources += [0, 1, 2, 3, 4]
            steps += [index, 0, 0, 0, 0]
            for offset in message.stamp_offsets:
                stamp = body + offset
                meta_columns += [stamp + word, stamp + 4 + word]
                sources += [5, 6]
                steps += [0, 0]
        self.tick_template = np.frombuffer(bytes(template), dtype=np.uint8)
        self.tick_size = len(template)
        self.n_values = sum(item.message.n_values for item in self.topics)
        self._columns = np.concatenate(value_columns + meta_columns).astype(np.intp)
        self._word_sources = np.array(sources, dtype=np.intp)
        self._word_steps = np.array(steps, dtype=np.uint32)

    def write_ticks(self, times_ns: np.ndarray, values: np.ndarray) -> None:
        """Append ticks: ``times_ns`` (N,) int64, ``values`` (N, n_values) float64 -- every
        topic's values in order -- in chunks of at most ``chunk_ticks``."""
        if values.shape[1:] != (self.n_values,):
            raise ValueError(f'ticks of {values.shape[1:]} values, the topics hold '
                             f'{self.n_values}')
        for start in range(0, len(times_ns), self.chunk_ticks):
            stop = start + self.chunk_ticks
            self._write_chunk(np.ascontiguousarray(times_ns[start:stop], dtype=np.int64),
                              np.ascontiguousarray(values[start:stop], dtype=np.float64))

    def _records_of(self, times_ns: np.ndarray, values: np.ndarray) -> bytes:
        """The Message records of ``len(times_ns)`` ticks (``values`` C-contiguous float64, as
        ``write_ticks`` and ``serve`` give them): the tick template repeated, every variable
        byte put in place by one indexed assignment."""
        n, m = len(times_ns), len(self.topics)
        words = np.empty((n, 7), dtype='<u4')
        words[:, 0] = self._sequence + 1 + np.arange(n, dtype=np.int64) * m
        words[:, 1:3] = words[:, 3:5] = times_ns.astype('<u8').view('<u4').reshape(n, 2)
        sec, nanosec = np.divmod(times_ns, 1_000_000_000)
        words[:, 5], words[:, 6] = sec, nanosec
        meta = np.ascontiguousarray(words[:, self._word_sources])
        meta += self._word_steps
        self._sequence += n * m
        variable = np.concatenate([values.view(np.uint8), meta.view(np.uint8)], axis=1)
        ticks = np.tile(self.tick_template, (n, 1))
        ticks[:, self._columns] = variable
        return ticks.tobytes()

    def _write_chunk(self, times_ns: np.ndarray, values: np.ndarray) -> None:
        n = len(times_ns)
        if n == 0:
            return
        if self.latched:
            self._write_latched(int(times_ns[0]))
        data = self._records_of(times_ns, values)
        ticks_at = np.arange(n, dtype=np.uint64) * np.uint64(self.tick_size)
        self._write_compressed(data, times_ns, [
            (channel, ticks_at + np.uint64(message_at)) for channel, message_at in
            zip(self._channels, self.message_offsets)])

    def _write_latched(self, log_ns: int) -> None:
        """The messages sent once, in a chunk of their own at ``log_ns``."""
        from mcap.records import Message
        from mcap.data_stream import RecordBuilder
        records = RecordBuilder()
        places = []
        for channel, (_, msgtype, message) in zip(self._latched_channels, self.latched):
            places.append((channel, np.array([records.count], dtype=np.uint64)))
            self._sequence += 1
            Message(channel_id=channel.id, sequence=self._sequence, log_time=log_ns,
                    publish_time=log_ns, data=cdr(msgtype, message)).write(records)
        self._latched_sent, self.latched = self.latched, []
        self._write_compressed(records.end(), np.array([log_ns], dtype=np.int64), places)

    def _write_compressed(self, data: bytes, times_ns: np.ndarray,
                          places: Sequence[tuple[Any, np.ndarray]]) -> None:
        """A chunk of Message records ``data`` (logged from ``times_ns[0]`` to
        ``times_ns[-1]``), and its message indexes: per channel, where its messages start
        in ``data``, one per time of ``times_ns`` (or one, at the first)."""
        import lz4.frame
        from mcap.records import Chunk, ChunkIndex
        compressed = lz4.frame.compress(data)
        chunk = Chunk(compression='lz4', data=compressed,
                      message_start_time=int(times_ns[0]), message_end_time=int(times_ns[-1]),
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        chunk_start = self._file.tell()
        chunk.write(self._records)
        chunk_length = self._records.count
        self._file.write(self._records.end())
        index_start = self._file.tell()
        offsets = {}
        indexes = bytearray()
        for channel, starts in places:
            n = len(starts)
            entries = np.empty((n, 2), dtype='<u8')
            entries[:, 0] = times_ns[:n]
            entries[:, 1] = starts
            offsets[channel.id] = index_start + len(indexes)
            indexes += struct.pack('<BQHI', _MESSAGE_INDEX_OPCODE, 2 + 4 + 16 * n, channel.id,
                                   16 * n)
            indexes += entries.tobytes()
            self._counts[channel.id] += n
        self._file.write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=offsets,
            message_index_length=len(indexes), compression='lz4',
            compressed_size=len(compressed), uncompressed_size=len(data)))
        if self._start_ns is None:
            self._start_ns = int(times_ns[0])
        self._end_ns = int(times_ns[-1])

    def close(self) -> None:
        """Write the summary and the footer as ``mcap``'s Writer does, close, and put the bag
        in place (idempotent); if that fails, the partial file is removed."""
        if self.closed:
            return
        self.closed = True
        self._file.close_after(self._finish)

    def discard(self) -> None:
        """Close and remove what was written (a recording that failed; idempotent)."""
        self.closed = True
        self._file.close(complete=False)

    def _finish(self) -> None:
        from mcap.data_stream import RecordBuilder
        from mcap.opcode import Opcode
        from mcap.records import (DataEnd, Footer, Metadata, MetadataIndex, Statistics,
                                  SummaryOffset)
        if self.latched:  # (no tick was written)
            self._write_latched(self._start_ns or 0)
        named = [(item.topic, item.message.msgtype) for item in self.topics] + \
            [(topic, msgtype) for topic, msgtype, _ in self._latched_sent]
        channels = self._channels + self._latched_channels
        topics = {topic: (msgtype, self._counts[channel.id])
                  for (topic, msgtype), channel in zip(named, channels)}
        metadata = Metadata(name=ROSBAG2_METADATA, metadata=rosbag2_metadata(
            topics, self._start_ns or 0, self._end_ns))
        metadata_start = self._file.tell()
        metadata.write(self._records)
        metadata_index = MetadataIndex(offset=metadata_start, length=self._records.count,
                                       name=metadata.name)
        DataEnd(0).write(self._records)
        self._file.write(self._records.end())
        summary_start = self._file.tell()
        summary = RecordBuilder()
        groups = []
        statistics = Statistics(
            message_count=sum(self._counts.values()), schema_count=len(self._schemas),
            channel_count=len(channels), attachment_count=0, metadata_count=1,
            chunk_count=len(self._chunk_indexes), message_start_time=self._start_ns or 0,
            message_end_time=self._end_ns, channel_message_counts=dict(self._counts))
        for opcode, records in ((Opcode.SCHEMA, list(self._schemas.values())),
                                (Opcode.CHANNEL, channels),
                                (Opcode.STATISTICS, [statistics]),
                                (Opcode.METADATA_INDEX, [metadata_index]),
                                (Opcode.CHUNK_INDEX, self._chunk_indexes)):
            start = summary.count
            for record in records:
                record.write(summary)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                        group_length=summary.count - start))
        offsets_start = summary_start + summary.count
        for group in groups:
            group.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start, offsets_start),
                         zlib.crc32(data))
        self._file.write(data)
        Footer(summary_start=summary_start, summary_offset_start=offsets_start,
               summary_crc=crc).write(self._records)
        self._file.write(self._records.end())
        self._file.write(MCAP_MAGIC)


class TickBagProcess:
    """A ``TickBagWriter`` in a writer process, on another core: the loop that records only
    hands it each chunk's times and values (``write_rows``); the process encodes the topics'
    shapes from the first tick's messages and writes the header, every chunk and the
    summary. A write error (a full disk) is raised by the next ``write_rows`` or by
    ``close``. If this process dies (kill -9), the writer still writes every chunk handed
    over and ends the bag with its summary; if both die, the file ends without one
    (``bag.recover_bag``)."""

    def __init__(self, path: str | Path, samples: Sequence[tuple[str, str, dict[str, Any]]],
                 period: float, latched: Sequence[tuple[str, str, dict[str, Any]]] = ()
                 ) -> None:
        """``samples``: every topic's (name, message type, first message) in writing order;
        ``latched``: the messages sent once (``TickBagWriter``)."""
        self.path = Path(path)
        self.chunk_ticks = max(1, int(round(CHUNK_SECONDS / period)))  # what it hands over
        self.closed = False
        self._process = _WriterProcess((str(self.path.absolute()), list(samples), period,
                                        list(latched)))

    def write_rows(self, times: Sequence[float], rows: bytes) -> None:
        """Append ticks: their sim times [s] and their float64 values' bytes, row after row
        (the writer makes the stamps, ``nanoseconds_array``, and the chunks)."""
        if times:
            self._process.send_rows(times, rows)

    def close(self) -> None:
        """Have the writer finish the bag; return once it is whole (idempotent)."""
        if not self.closed:
            self.closed = True
            self._process.finish()


class _Ring:
    """A byte ring in memory shared with the writer process (a memfd, or an unlinked file,
    mapped by both): the loop hands a chunk over by copying it in and advancing a counter --
    no system call -- and the writer polls. Header words (uint64): bytes written, bytes
    consumed, the writer's errno (0: none)."""

    HEADER = 64
    CAPACITY = 4 << 20  # a few seconds of ticks of the largest robot; the writer keeps up

    def __init__(self, fd: int, populate: bool = False) -> None:
        """Map the ring of ``fd``; ``populate``: allocate every page now (the writer does, as
        it starts, on its own core: 4 MiB cost the loop's process ~5 ms at its start, and
        the loop then only maps pages that exist, as it first reaches them)."""
        import mmap
        self.fd = fd
        flags = mmap.MAP_SHARED | (getattr(mmap, 'MAP_POPULATE', 0) if populate else 0)
        self.map = mmap.mmap(fd, os.fstat(fd).st_size, flags=flags)
        self.capacity = len(self.map) - self.HEADER
        self.words = np.frombuffer(self.map, dtype=np.uint64, count=3)
        self.data = np.frombuffer(self.map, dtype=np.uint8, offset=self.HEADER)

    @classmethod
    def create(cls) -> '_Ring':
        """A new zeroed ring, its file already nameless (nothing is left behind a crash)."""
        import resource
        if hasattr(os, 'memfd_create'):
            fd = os.memfd_create('robot_control-bag-ring')
        else:  # pragma: no cover - not Linux
            import tempfile
            with tempfile.TemporaryFile() as handle:
                fd = os.dup(handle.fileno())
        size = cls.HEADER + cls.CAPACITY
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]  # (it bounds this file too)
        if limit != resource.RLIM_INFINITY:
            size = min(size, limit)
        os.ftruncate(fd, size)
        return cls(fd)

    def put(self, data: bytes, waiting: Callable[[], None]) -> None:
        """Append ``data`` (calls ``waiting`` while the writer has not made room)."""
        import errno
        import time
        size, capacity = len(data), self.capacity
        if size > capacity:
            raise OSError(errno.EFBIG, f'a chunk of {size} bytes does not fit the {capacity} '
                          'byte ring to the bag writer')
        written = int(self.words[0])
        while capacity - (written - int(self.words[1])) < size:
            waiting()
            time.sleep(0.001)
        at = written % capacity
        first = min(size, capacity - at)
        view = np.frombuffer(data, dtype=np.uint8)
        self.data[at:at + first] = view[:first]
        self.data[:size - first] = view[first:]
        self.words[0] = written + size  # (after the bytes it counts)

    def get(self, size: int) -> bytes:
        """The next ``size`` bytes (written already), consumed."""
        consumed, capacity = int(self.words[1]), self.capacity
        at = consumed % capacity
        first = min(size, capacity - at)
        data = self.data[at:at + first].tobytes() + self.data[:size - first].tobytes()
        self.words[1] = consumed + size
        return data


class _WriterProcess:
    """The process that writes a ``TickBagProcess``'s bag: a fresh Python (``serve``)
    handed first, over a pipe, the bag's path, its topics' first messages and the period,
    then every chunk through a shared ``_Ring``, which it polls every 5 ms. It answers on
    another pipe only once: a write error (errno and text, also flagged in the ring) or,
    after the footer, that the bag is complete. It ends the bag when told to, or when the
    pipe closes because this process died (kill -9: it still writes every chunk handed
    over, then the summary). It ignores Ctrl-C (it gets the terminal's SIGINT too) and
    finishes on the closed pipe instead."""

    _HEADER = struct.Struct('<q')  # the bytes that follow (on the pipe)
    _CHUNK = struct.Struct('<qq')  # ticks in the chunk, bytes that follow (in the ring)
    _DONE = 'done'

    def __init__(self, arguments: tuple[Any, ...]) -> None:
        """``arguments``: the path, the topics' samples and the period of its bag."""
        import pickle
        self._error: OSError | None = None
        self._reported = False
        self._path = Path(arguments[0])
        self.child, self.ring = _take_spare_process()
        assert self.child.stdin is not None and self.child.stdout is not None
        self._pipe = self.child.stdin.fileno()
        self._answers = self.child.stdout.fileno()
        state = pickle.dumps(arguments, protocol=pickle.HIGHEST_PROTOCOL)
        self._write(self._HEADER.pack(len(state)) + state)

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self._pipe, view):]

    def _read_answer(self) -> bool:
        """Read the writer's one answer (blocks until it comes or the writer is gone): True for
        a complete bag; an error it met is kept in ``_error``."""
        answer = b''
        while not answer.endswith(b'\n'):
            part = os.read(self._answers, 4096)
            if not part:
                break
            answer += part
        text = answer.decode().strip()
        if text and text != self._DONE and self._error is None:
            number, _, reason = text.partition(' ')
            self._error = OSError(int(number), reason)
        return text == self._DONE

    def _check(self) -> None:
        """Raise the writer's error once, as the OSError it met."""
        if self._error is None and self.ring.words[2]:
            self._read_answer()
            if self._error is None:  # (flagged, but its text never came)
                self._error = OSError(int(self.ring.words[2]), 'the bag writer failed')
        if self._error is not None and not self._reported:
            self._reported = True
            raise self._error

    def _alive(self) -> None:
        if self.child.poll() is not None:
            raise self._died(self.child.returncode)

    def _died(self, code: int) -> OSError:
        """The error of a writer process that ended with ``code`` before the bag did, naming
        the partial file it left, if any."""
        partial = partial_name(Path(os.path.realpath(self._path)), self.child.pid)
        left = f'; what it wrote is in {partial} (robot-control bag recover completes it)' \
            if partial.exists() else ''
        return OSError(f'the bag writer process ended with exit code {code}{left}')

    def send_rows(self, times: Sequence[float], rows: bytes) -> None:
        """One chunk's ticks to the writer: their times [s] and their values' bytes."""
        self._check()
        seconds = struct.pack(f'<{len(times)}d', *times)
        self.ring.put(self._CHUNK.pack(len(times), len(seconds) + len(rows)) + seconds + rows,
                      self._alive)

    def finish(self) -> None:
        """Tell the writer to end the bag, wait for its answer, and raise an error it met."""
        try:
            self._write(b'F')
        except BrokenPipeError:
            pass
        complete = self._read_answer()  # (after an error already read: the pipe's end)
        assert self.child.stdin is not None and self.child.stdout is not None
        self.child.stdin.close()
        if complete:  # the bag is whole; the process leaves with os._exit (~3 ms: not waited)
            self.child.stdout.close()
            _exiting.append(self.child)
            return
        code = self.child.wait()
        try:
            self._check()
        finally:
            self.child.stdout.close()
        if code != 0 and not self._reported:
            raise self._died(code)


_spare: tuple[Any, _Ring] | None = None  # a writer process started ahead of its bag
_spare_owner = 0  # the process that started it (a forked child must not take it over)
_exiting: list[Any] = []  # writer processes done with their bag, not yet reaped


def _reap(wait: bool = False) -> None:
    """Collect the writer processes that ended (all of them with ``wait``)."""
    _exiting[:] = [child for child in _exiting
                   if (child.wait() if wait else child.poll()) is None]


def _spawn() -> tuple[Any, _Ring]:
    import subprocess
    import sys
    _reap()
    ring = _Ring.create()
    package_root = str(Path(__file__).resolve().parents[1])  # this copy of the package
    child = subprocess.Popen(
        [sys.executable, '-c', f'import sys; sys.path.insert(0, {package_root!r}); '
         f'from robot_control.bag_blocks import serve; serve({ring.fd})'],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0, pass_fds=(ring.fd,))
    os.close(ring.fd)  # (the mapping stays)
    return child, ring


def start_writer_process() -> None:
    """Start the next bag's writer process now, so that its start (a fresh Python importing
    numpy, lz4 and mcap: about 0.3 s) overlaps the caller's own set-up instead of delaying
    the bag's end. Idempotent; a spare nobody takes ends with this process."""
    global _spare, _spare_owner
    if _spare is None or _spare_owner != os.getpid() or _spare[0].poll() is not None:
        _spare, _spare_owner = _spawn(), os.getpid()


def _take_spare_process() -> tuple[Any, _Ring]:
    global _spare
    spare, _spare = _spare, None
    if spare is None or _spare_owner != os.getpid() or spare[0].poll() is not None:
        spare = _spawn()
    return spare


@atexit.register
def _at_exit() -> None:
    """A spare never handed a bag sees its input close and ends; the writers that finished
    their bags are reaped."""
    if _spare is not None and _spare_owner == os.getpid() and _spare[0].poll() is None:
        child = _spare[0]
        child.stdin.close()
        child.stdout.close()
        child.wait()
    _reap(wait=True)


def serve(ring_fd: int) -> None:
    """The writer process's main (see ``_WriterProcess``)."""
    import errno
    import pickle
    import select
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # what the bag needs (the topics' encoders, the records, lz4, yaml for the rosbag2
    # metadata at its end), imported before it comes
    import lz4.frame  # noqa: F401
    import mcap.data_stream  # noqa: F401
    import mcap.records  # noqa: F401
    import mcap_ros2._dynamic  # noqa: F401
    import yaml  # noqa: F401
    ring = _Ring(ring_fd, populate=True)
    answers = os.dup(1)  # the answer pipe, only for answers: stray prints go to stderr
    os.dup2(2, 1)

    def answer(text: str) -> None:
        try:
            os.write(answers, f'{text}\n'.encode())
        except BrokenPipeError:  # the other process died (kill -9): nobody to tell
            pass

    def read(size: int) -> bytes | None:
        data = bytearray()
        while len(data) < size:
            part = os.read(0, size - len(data))
            if not part:
                return None
            data += part
        return bytes(data)
    header, chunk = _WriterProcess._HEADER, _WriterProcess._CHUNK
    first = read(header.size)
    state = None if first is None else read(header.unpack(first)[0])
    if state is None:  # the other process died before it handed the bag over
        return
    path, samples, period, latched = pickle.loads(state)
    error: OSError | None = None

    def failed(problem: OSError) -> None:
        nonlocal error
        error = problem
        ring.words[2] = problem.errno or 1
        answer(f'{problem.errno or 1} {problem.strerror or problem}')
    writer: TickBagWriter | None = None
    try:
        writer = TickBagWriter(path, [TickTopic(topic, FixedShapeMessage(msgtype, sample))
                                      for topic, msgtype, sample in samples], period, latched)
    except OSError as problem:
        failed(problem)

    def drain(upto: int) -> None:
        while int(ring.words[1]) < upto:
            ticks, size = chunk.unpack(ring.get(chunk.size))
            data = np.frombuffer(ring.get(size), dtype=np.uint8)
            if error is not None or writer is None:
                continue  # consumed (the loop never waits on a failed writer), not written
            times = nanoseconds_array(data[:8 * ticks].view(np.float64))
            values = data[8 * ticks:].view(np.float64).reshape(ticks, -1)
            try:
                writer.write_ticks(times, values)
            except OSError as problem:
                failed(problem)
            except ValueError as problem:  # rows of another length than the topics hold
                failed(OSError(errno.EINVAL, str(problem)))
    seen = 0  # chunks counted one poll ago: their bytes are surely in place by now
    while not select.select([0], [], [], 0.005)[0]:
        drain(seen)
        seen = int(ring.words[0])
    os.read(0, 1)  # 'F' (end the bag) or '' (the other process died): either way, end it
    drain(int(ring.words[0]))  # (after a system call: every byte written is visible)
    if writer is not None and error is not None:
        writer.discard()  # a recording that failed leaves no bag (nor a partial one)
    elif writer is not None:
        try:
            writer.close()
        except OSError as problem:  # (the partial file is removed)
            failed(problem)
    if error is None:
        answer(_WriterProcess._DONE)
    os._exit(0)  # the bag is complete: no interpreter teardown to wait for
