"""The per-tick messages as CDR bytes, without rclpy's message classes (pure: no rclpy).

rclpy publishes bytes as they are (``publish(bytes)``) and takes them raw (``raw=True``);
building, filling and converting its Python messages costs more than the rest of a tick
(measured: ~40 us to fill and publish one JointState and ~50 us to take one, against ~5 us
each as bytes). A tick's messages keep their shape from tick to tick -- the same names,
frame and lengths -- so ``TickEncoder`` splices the stamp and the float64 values into the
CDR of a first sample (robot_control.bag_blocks.FixedShapeMessage, which the bags use too),
and the readers decode the few fields a tick needs. Anything else (a big-endian or malformed
message) is left to rclpy's own deserializer by the caller: the readers return None.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from robot_control.bag_blocks import FixedShapeMessage

CDR_LE = b'\x00\x01\x00\x00'  # the encapsulation header of little-endian CDR
_STAMP = struct.Struct('<iI')
_HEADER = struct.Struct('<iII')  # stamp sec, nanosec, frame_id length
_COUNT = struct.Struct('<I')
_WRENCH = struct.Struct('<6d')
_FLOAT64 = np.dtype('<f8')


def clock_bytes(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``stamp_ns``."""
    return CDR_LE + _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))


class TickEncoder:
    """The CDR bytes of one message shape with a new stamp and new float64 values.

    The values are the sample's floats in FixedShapeMessage's order (depth first: a
    JointState's position, velocity, effort); ``encode`` takes them as the bytes of float64
    arrays, joined, and answers None when their number is not this shape's."""

    def __init__(self, msgtype: str, sample: dict[str, Any]) -> None:
        shape = FixedShapeMessage(msgtype, sample)
        template, offsets = shape.template, [int(o) for o in shape.value_offsets]
        # what is spliced in, in the template's order: each stamp (None) and each run of
        # consecutive values (its length in bytes), after the fixed bytes before it
        spliced: list[tuple[int, int | None]] = [(o, None) for o in shape.stamp_offsets]
        i = 0
        while i < len(offsets):
            start = j = offsets[i]
            while i < len(offsets) and offsets[i] == j:
                i, j = i + 1, j + 8
            spliced.append((start, j - start))
        spliced.sort()
        self._runs: list[tuple[bytes, int | None]] = []  # (fixed bytes before, run's bytes)
        at = 0
        for start, size in spliced:
            if start < at:
                raise ValueError(f'{msgtype}: a value inside a header stamp')
            self._runs.append((template[at:start], size))
            at = start + (_STAMP.size if size is None else size)
        self._tail = template[at:]
        self.n_bytes = 8 * len(offsets)

    def encode(self, stamp_ns: int, values: bytes) -> bytes | None:
        """The message at ``stamp_ns`` (every stamp of it) holding ``values`` (float64
        bytes)."""
        if len(values) != self.n_bytes:
            return None
        stamp = _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))
        parts = []
        at = 0
        for fixed, size in self._runs:
            parts.append(fixed)
            if size is None:
                parts.append(stamp)
            else:
                parts.append(values[at:at + size])
                at += size
        parts.append(self._tail)
        return b''.join(parts)


def float64_bytes(arrays: Sequence[Any]) -> bytes:
    """The arrays' values as one run of float64 bytes."""
    parts: list[Any] = [a if type(a) is np.ndarray and a.dtype == _FLOAT64 else
                        np.ascontiguousarray(a, dtype=_FLOAT64) for a in arrays]
    try:
        return b''.join(parts)
    except (BufferError, TypeError):  # a float64 array that is not contiguous
        contiguous: list[Any] = [np.ascontiguousarray(a) for a in parts]
        return b''.join(contiguous)


class ShapedEncoder:
    """A TickEncoder that rebuilds itself when the shape changes: ``key`` names the shape
    (the caller's cheap summary of names and lengths), ``sample`` makes the message as a dict
    when a new shape needs its template."""

    def __init__(self, msgtype: str) -> None:
        self.msgtype = msgtype
        self._key: Any = None
        self._encoder: TickEncoder | None = None

    def encode(self, key: Any, stamp_ns: int, arrays: Sequence[Any],
               sample: Callable[[], dict[str, Any]]) -> bytes:
        """The message's bytes."""
        values = float64_bytes(arrays)
        if key != self._key or self._encoder is None:
            self._encoder, self._key = TickEncoder(self.msgtype, sample()), key
        out = self._encoder.encode(stamp_ns, values)
        if out is None:  # a change of length the key did not name
            self._encoder = TickEncoder(self.msgtype, sample())
            out = self._encoder.encode(stamp_ns, values)
            assert out is not None
        return out


# -- reading ---------------------------------------------------------------------------------
@dataclass(slots=True)
class Stamp:
    """builtin_interfaces/Time."""

    sec: int
    nanosec: int


@dataclass(slots=True)
class Header:
    """std_msgs/Header."""

    stamp: Stamp
    frame_id: str


@dataclass(slots=True)
class JointStateReading:
    """The fields of a sensor_msgs/JointState, as rclpy's message names them."""

    header: Header
    name: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(slots=True)
class Vector3:
    """geometry_msgs/Vector3."""

    x: float
    y: float
    z: float


@dataclass(slots=True)
class Wrench:
    """geometry_msgs/Wrench."""

    force: Vector3
    torque: Vector3


@dataclass(slots=True)
class WrenchStampedReading:
    """The fields of a geometry_msgs/WrenchStamped."""

    header: Header
    wrench: Wrench


def _string(body: memoryview, at: int) -> tuple[str, int]:
    at = (at + 3) & ~3
    (size,) = _COUNT.unpack_from(body, at)
    if size == 0:
        raise ValueError('a CDR string without its terminating NUL')
    return bytes(body[at + 4:at + 3 + size]).decode(), at + 4 + size


def _doubles(body: memoryview, at: int) -> tuple[np.ndarray, int]:
    at = (at + 3) & ~3
    (count,) = _COUNT.unpack_from(body, at)
    at += 4
    if count:
        at = (at + 7) & ~7
    end = at + 8 * count
    if end > len(body):
        raise ValueError('a CDR sequence longer than its message')
    return np.frombuffer(body, _FLOAT64, count, at).copy(), end


def _header(body: memoryview) -> tuple[Header, int]:
    sec, nanosec, _ = _HEADER.unpack_from(body, 0)
    frame, at = _string(body, 8)
    return Header(Stamp(sec, nanosec), frame), at


def read_header(raw: bytes) -> Header | None:
    """The std_msgs/Header a stamped message's CDR starts with, or None (not little-endian
    CDR, or malformed)."""
    if raw[:2] != CDR_LE[:2]:
        return None
    try:
        return _header(memoryview(raw)[4:])[0]
    except (struct.error, ValueError, UnicodeDecodeError):
        return None


def read_joint_state(raw: bytes) -> JointStateReading | None:
    """A JointState's fields from its CDR, or None when it is not little-endian CDR or is
    malformed (rclpy's deserializer then says what it is)."""
    if raw[:2] != CDR_LE[:2]:
        return None
    body = memoryview(raw)[4:]
    try:
        header, at = _header(body)
        at = (at + 3) & ~3
        (count,) = _COUNT.unpack_from(body, at)
        at += 4
        names = []
        for _ in range(count):
            name, at = _string(body, at)
            names.append(name)
        position, at = _doubles(body, at)
        velocity, at = _doubles(body, at)
        effort, at = _doubles(body, at)
    except (struct.error, ValueError, UnicodeDecodeError):
        return None
    return JointStateReading(header, names, position, velocity, effort)


def read_wrench_stamped(raw: bytes) -> WrenchStampedReading | None:
    """A WrenchStamped's fields from its CDR, or None (as ``read_joint_state``)."""
    if raw[:2] != CDR_LE[:2]:
        return None
    body = memoryview(raw)[4:]
    try:
        header, at = _header(body)
        fx, fy, fz, tx, ty, tz = _WRENCH.unpack_from(body, (at + 7) & ~7)
    except (struct.error, ValueError, UnicodeDecodeError):
        return None
    return WrenchStampedReading(header, Wrench(Vector3(fx, fy, fz), Vector3(tx, ty, tz)))
