"""MCAP records: one dataclass per record, each with its one encoding and its one decoding.

The layouts are those of foxglove/mcap's ``docs/specification`` (MCAP version 0):
little-endian integers, ``string`` = u32 byte length + UTF-8, ``bytes`` = u32 (u64
for Chunk records) length + data, ``map`` = u32 byte length + key/value pairs. A
record is framed as ``opcode u8, body length u64, body``.

``Record.encode()`` returns the framed record; ``Record.decode(body)`` parses a body
(without the 9-byte frame) and raises :class:`ParseError` when a field runs past
the body or a string is not UTF-8; the file readers above turn that into a
:class:`~nutation_sim.bag.errors.BagCorruptError` with the file and byte offset.

Two records are read without copying their payload: :meth:`Chunk.decode_head`
parses a Chunk's fixed fields only (the compressed records stay on disk until a
chunk is loaded), and :func:`decode_chunk_records` slices the messages out of a
decompressed chunk (:meth:`Message.decode` goes through it). :class:`TimeSpan`
is the one place where "first and last log time of a set of messages" is kept,
for chunks, files, bags and recovery.

Attachment records are not written by the bag layer and are skipped when read.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import ClassVar

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

#: opcode u8 + body length u64: the frame of every record.
FRAME = struct.Struct("<BQ")
FRAME_SIZE = FRAME.size  # 9

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class ParseError(Exception):
    """A record body is shorter than its fields claim, or holds a malformed field."""


# ---------------------------------------------------------------------- primitives
def _string(value: str) -> bytes:
    raw = value.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def _string_map(values: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def frame(opcode: int, body: bytes) -> bytes:
    """``body`` framed as one record."""
    return FRAME.pack(opcode, len(body)) + body


class Cursor:
    """Reads the fields of one record body in order."""

    __slots__ = ("data", "pos")

    def __init__(self, data: bytes, pos: int = 0) -> None:
        self.data = data
        self.pos = pos

    def take(self, n: int) -> bytes:
        end = self.pos + n
        if n < 0 or end > len(self.data):
            raise ParseError(f"field of {n} bytes runs past the end of the record")
        out = self.data[self.pos : end]
        self.pos = end
        return out

    def u16(self) -> int:
        value: int = _U16.unpack(self.take(2))[0]
        return value

    def u32(self) -> int:
        value: int = _U32.unpack(self.take(4))[0]
        return value

    def u64(self) -> int:
        value: int = _U64.unpack(self.take(8))[0]
        return value

    def string(self) -> str:
        try:
            return self.take(self.u32()).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ParseError(f"string is not UTF-8: {exc}") from None

    def string_map(self) -> dict[str, str]:
        end = self._map_end()
        out = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        self._map_done(end)
        return out

    def int_map(self, key: struct.Struct) -> dict[int, int]:
        """A map of fixed-size integer pairs (``key``: the packed pair, e.g. ``<HQ``)."""
        end = self._map_end()
        out = {}
        while self.pos < end:
            k, v = key.unpack(self.take(key.size))
            out[k] = v
        self._map_done(end)
        return out

    def _map_end(self) -> int:
        size = self.u32()
        end = self.pos + size
        if end > len(self.data):
            raise ParseError("map runs past the end of the record")
        return end

    def _map_done(self, end: int) -> None:
        if self.pos != end:
            raise ParseError("map entries overrun the map's length")


# ---------------------------------------------------------------------- time spans
@dataclass(slots=True)
class TimeSpan:
    """First and last log time [ns] of ``count`` messages (0, 0 when there is none)."""

    count: int = 0
    start: int = 0
    end: int = 0

    def add(self, t: int) -> None:
        if self.count == 0:
            self.start = self.end = t
        elif t < self.start:
            self.start = t
        elif t > self.end:
            self.end = t
        self.count += 1

    def merge(self, other: TimeSpan) -> None:
        if not other.count:
            return
        if not self.count:
            self.start, self.end = other.start, other.end
        else:
            self.start = min(self.start, other.start)
            self.end = max(self.end, other.end)
        self.count += other.count

    @classmethod
    def union(cls, spans: Iterable[TimeSpan]) -> TimeSpan:
        out = cls()
        for span in spans:
            out.merge(span)
        return out

    @property
    def duration(self) -> int:
        """``end - start`` [ns]."""
        return self.end - self.start


# ---------------------------------------------------------------------- records
@dataclass
class Header:
    OPCODE: ClassVar[int] = OP_HEADER
    profile: str
    library: str

    def encode(self) -> bytes:
        return frame(OP_HEADER, _string(self.profile) + _string(self.library))

    @classmethod
    def decode(cls, body: bytes) -> Header:
        c = Cursor(body)
        return cls(c.string(), c.string())


@dataclass
class Footer:
    """The last record; ``summary_crc`` covers the summary and this record up to the CRC."""

    OPCODE: ClassVar[int] = OP_FOOTER
    LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BQQQI")
    SIZE: ClassVar[int] = LAYOUT.size  # 29, frame included
    summary_start: int
    summary_offset_start: int
    summary_crc: int = 0

    def crc_prefix(self) -> bytes:
        """The bytes of this record the summary CRC covers (all but the CRC)."""
        return self.LAYOUT.pack(
            OP_FOOTER, self.SIZE - FRAME_SIZE, self.summary_start, self.summary_offset_start, 0
        )[:-4]

    def encode(self) -> bytes:
        return self.crc_prefix() + _U32.pack(self.summary_crc)

    @classmethod
    def decode_record(cls, record: bytes) -> Footer | None:
        """The footer in ``record`` (:attr:`SIZE` bytes, frame included), or None if not one."""
        opcode, length, start, offset_start, crc = cls.LAYOUT.unpack(record)
        if opcode != OP_FOOTER or length != cls.SIZE - FRAME_SIZE:
            return None
        return cls(start, offset_start, crc)


@dataclass
class Schema:
    OPCODE: ClassVar[int] = OP_SCHEMA
    id: int
    name: str
    encoding: str
    data: bytes

    def encode(self) -> bytes:
        body = (
            _U16.pack(self.id)
            + _string(self.name)
            + _string(self.encoding)
            + _U32.pack(len(self.data))
            + self.data
        )
        return frame(OP_SCHEMA, body)

    @classmethod
    def decode(cls, body: bytes) -> Schema:
        c = Cursor(body)
        schema_id = c.u16()
        name = c.string()
        encoding = c.string()
        return cls(schema_id, name, encoding, c.take(c.u32()))


@dataclass
class Channel:
    OPCODE: ClassVar[int] = OP_CHANNEL
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]

    def encode(self) -> bytes:
        body = (
            _U16.pack(self.id)
            + _U16.pack(self.schema_id)
            + _string(self.topic)
            + _string(self.message_encoding)
            + _string_map(self.metadata)
        )
        return frame(OP_CHANNEL, body)

    @classmethod
    def decode(cls, body: bytes) -> Channel:
        c = Cursor(body)
        return cls(c.u16(), c.u16(), c.string(), c.string(), c.string_map())


@dataclass
class Message:
    """One message; ``data`` is its serialised payload (CDR for ROS 2)."""

    OPCODE: ClassVar[int] = OP_MESSAGE
    #: the whole fixed part, frame included: opcode, length, channel, sequence, log, publish
    HEAD: ClassVar[struct.Struct] = struct.Struct("<BQHIQQ")
    #: the body's fixed part: channel, sequence, log time, publish time
    FIXED: ClassVar[struct.Struct] = struct.Struct("<HIQQ")
    LOG_TIME_AT: ClassVar[int] = 2 + 4  # byte offset of log_time in the body
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes

    @classmethod
    def head(
        cls, channel_id: int, sequence: int, log_time: int, publish_time: int, size: int
    ) -> bytes:
        """The record's bytes before a payload of ``size`` bytes (for writers that stream)."""
        length = cls.FIXED.size + size
        return cls.HEAD.pack(OP_MESSAGE, length, channel_id, sequence, log_time, publish_time)

    def encode(self) -> bytes:
        head = self.head(
            self.channel_id, self.sequence, self.log_time, self.publish_time, len(self.data)
        )
        return head + self.data

    @classmethod
    def decode(cls, body: bytes) -> Message:
        """Messages are decoded in bulk by :func:`decode_chunk_records` (the read hot
        path); this goes through it, so the layout is read in that one place."""
        (message,) = decode_chunk_records(frame(OP_MESSAGE, body), {}, {})
        return message


@dataclass
class Chunk:
    """A group of records (``records``: compressed with ``compression``, '' for none)."""

    OPCODE: ClassVar[int] = OP_CHUNK
    FIXED: ClassVar[struct.Struct] = struct.Struct("<QQQI")  # start, end, size, crc
    #: longest compression name accepted when reading (the spec's are 'zstd' and 'lz4')
    MAX_COMPRESSION_NAME: ClassVar[int] = 64
    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    records: bytes = b""

    def encode(self) -> bytes:
        head = self._head()
        return FRAME.pack(OP_CHUNK, len(head) + len(self.records)) + head + self.records

    def _head(self) -> bytes:
        fixed = self.FIXED.pack(
            self.message_start_time,
            self.message_end_time,
            self.uncompressed_size,
            self.uncompressed_crc,
        )
        return fixed + _string(self.compression) + _U64.pack(len(self.records))

    @classmethod
    def head_limit(cls) -> int:
        """Bytes of a body that always hold its fixed fields (see :meth:`decode_head`)."""
        return cls.FIXED.size + 4 + cls.MAX_COMPRESSION_NAME + 8

    @classmethod
    def decode_head(cls, prefix: bytes) -> tuple[Chunk, int, int]:
        """The chunk's fields from the first bytes of its body (``records`` left empty).

        Returns the chunk, where its records start in the body and their length.
        """
        c = Cursor(prefix)
        start, end, size, crc = cls.FIXED.unpack(c.take(cls.FIXED.size))
        name_length = c.u32()
        if name_length > cls.MAX_COMPRESSION_NAME:
            raise ParseError(f"compression name of {name_length} bytes")
        compression = c.take(name_length).decode("utf-8", "replace")
        records_length = c.u64()
        return cls(start, end, size, crc, compression), c.pos, records_length

    @classmethod
    def decode(cls, body: bytes) -> Chunk:
        chunk, at, length = cls.decode_head(body[: cls.head_limit()])
        if at + length != len(body):
            raise ParseError("chunk data length disagrees with the record length")
        chunk.records = body[at:]
        return chunk


_INDEX_ENTRY = struct.Struct("<QQ")


@dataclass
class MessageIndex:
    """Where one channel's messages are in the chunk before it: flat (log time, offset)."""

    OPCODE: ClassVar[int] = OP_MESSAGE_INDEX
    channel_id: int
    entries: list[int] = field(default_factory=list)

    def encode(self) -> bytes:
        flat = self.entries
        packed = struct.pack(f"<{len(flat)}Q", *flat)
        return frame(OP_MESSAGE_INDEX, _U16.pack(self.channel_id) + _U32.pack(len(packed)) + packed)

    @classmethod
    def decode(cls, body: bytes) -> MessageIndex:
        c = Cursor(body)
        channel_id = c.u16()
        raw = c.take(c.u32())
        if len(raw) % _INDEX_ENTRY.size:
            raise ParseError("message index entries are not 16 bytes each")
        return cls(channel_id, list(struct.unpack(f"<{len(raw) // 8}Q", raw)))


_INDEX_OFFSET = struct.Struct("<HQ")
_CHUNK_INDEX_FIXED = struct.Struct("<QQQQ")


@dataclass
class ChunkIndex:
    OPCODE: ClassVar[int] = OP_CHUNK_INDEX
    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict[int, int]
    message_index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int

    def encode(self) -> bytes:
        offsets = b"".join(_INDEX_OFFSET.pack(k, v) for k, v in self.message_index_offsets.items())
        body = (
            _CHUNK_INDEX_FIXED.pack(
                self.message_start_time,
                self.message_end_time,
                self.chunk_start_offset,
                self.chunk_length,
            )
            + _U32.pack(len(offsets))
            + offsets
            + _U64.pack(self.message_index_length)
            + _string(self.compression)
            + _INDEX_ENTRY.pack(self.compressed_size, self.uncompressed_size)
        )
        return frame(OP_CHUNK_INDEX, body)

    @classmethod
    def decode(cls, body: bytes) -> ChunkIndex:
        c = Cursor(body)
        start, end, offset, length = _CHUNK_INDEX_FIXED.unpack(c.take(_CHUNK_INDEX_FIXED.size))
        offsets = c.int_map(_INDEX_OFFSET)
        index_length = c.u64()
        compression = c.string()
        return cls(start, end, offset, length, offsets, index_length, compression, c.u64(), c.u64())


_STATISTICS_FIXED = struct.Struct("<QHIIIIQQ")


@dataclass
class Statistics:
    OPCODE: ClassVar[int] = OP_STATISTICS
    message_count: int = 0
    schema_count: int = 0
    channel_count: int = 0
    attachment_count: int = 0
    metadata_count: int = 0
    chunk_count: int = 0
    message_start_time: int = 0
    message_end_time: int = 0
    channel_message_counts: dict[int, int] = field(default_factory=dict)

    @property
    def span(self) -> TimeSpan:
        return TimeSpan(self.message_count, self.message_start_time, self.message_end_time)

    def encode(self) -> bytes:
        counts = b"".join(
            _INDEX_OFFSET.pack(k, v) for k, v in sorted(self.channel_message_counts.items())
        )
        fixed = _STATISTICS_FIXED.pack(
            self.message_count,
            self.schema_count,
            self.channel_count,
            self.attachment_count,
            self.metadata_count,
            self.chunk_count,
            self.message_start_time,
            self.message_end_time,
        )
        return frame(OP_STATISTICS, fixed + _U32.pack(len(counts)) + counts)

    @classmethod
    def decode(cls, body: bytes) -> Statistics:
        c = Cursor(body)
        messages, schemas, channels, attachments, metadata, chunks, start, end = (
            _STATISTICS_FIXED.unpack(c.take(_STATISTICS_FIXED.size))
        )
        counts = c.int_map(_INDEX_OFFSET)
        return cls(messages, schemas, channels, attachments, metadata, chunks, start, end, counts)


@dataclass
class Metadata:
    OPCODE: ClassVar[int] = OP_METADATA
    name: str
    metadata: dict[str, str]

    def encode(self) -> bytes:
        return frame(OP_METADATA, _string(self.name) + _string_map(self.metadata))

    @classmethod
    def decode(cls, body: bytes) -> Metadata:
        c = Cursor(body)
        return cls(c.string(), c.string_map())


@dataclass
class MetadataIndex:
    OPCODE: ClassVar[int] = OP_METADATA_INDEX
    offset: int
    length: int
    name: str

    def encode(self) -> bytes:
        return frame(
            OP_METADATA_INDEX, _INDEX_ENTRY.pack(self.offset, self.length) + (_string(self.name))
        )

    @classmethod
    def decode(cls, body: bytes) -> MetadataIndex:
        c = Cursor(body)
        return cls(c.u64(), c.u64(), c.string())


_SUMMARY_OFFSET = struct.Struct("<BQQ")


@dataclass
class SummaryOffset:
    OPCODE: ClassVar[int] = OP_SUMMARY_OFFSET
    group_opcode: int
    group_start: int
    group_length: int

    def encode(self) -> bytes:
        return frame(
            OP_SUMMARY_OFFSET,
            _SUMMARY_OFFSET.pack(self.group_opcode, self.group_start, self.group_length),
        )

    @classmethod
    def decode(cls, body: bytes) -> SummaryOffset:
        c = Cursor(body)
        group_opcode, start, length = _SUMMARY_OFFSET.unpack(c.take(_SUMMARY_OFFSET.size))
        return cls(group_opcode, start, length)


@dataclass
class DataEnd:
    OPCODE: ClassVar[int] = OP_DATA_END
    data_section_crc: int = 0

    def encode(self) -> bytes:
        return frame(OP_DATA_END, _U32.pack(self.data_section_crc))

    @classmethod
    def decode(cls, body: bytes) -> DataEnd:
        return cls(Cursor(body).u32())


# ---------------------------------------------------------------------- record streams
def iter_frames(data: bytes, what: str) -> Iterator[tuple[int, int, int]]:
    """``(opcode, body start, body end)`` of each record in ``data`` (``what``: for errors)."""
    pos, end = 0, len(data)
    while pos < end:
        if end - pos < FRAME_SIZE:
            raise ParseError(f"{end - pos} stray bytes at the end of the {what}")
        opcode, length = FRAME.unpack_from(data, pos)
        body_start = pos + FRAME_SIZE
        body_end = body_start + length
        if body_end > end:
            raise ParseError(f"record 0x{opcode:02x} at +{pos} runs past the end of the {what}")
        yield opcode, body_start, body_end
        pos = body_end


def decode_chunk_records(
    data: bytes, schemas: dict[int, Schema], channels: dict[int, Channel]
) -> list[Message]:
    """The messages of a chunk's (decompressed) records, in order.

    Schema and Channel records met on the way are added to ``schemas`` and
    ``channels`` unless an id is already known. This is the hot loop of reading:
    it walks the frames itself, as :func:`iter_frames` does, to save a generator
    step per record.
    """
    out: list[Message] = []
    append = out.append
    unpack_fixed = Message.FIXED.unpack_from
    fixed = Message.FIXED.size
    unpack_frame = FRAME.unpack_from
    pos, size = 0, len(data)
    while pos < size:
        if size - pos < FRAME_SIZE:
            raise ParseError(f"{size - pos} stray bytes at the end of the record stream")
        opcode, length = unpack_frame(data, pos)
        start = pos + FRAME_SIZE
        pos = start + length
        if pos > size:
            raise ParseError(f"record 0x{opcode:02x} at +{start - FRAME_SIZE} runs past the end")
        if opcode == OP_MESSAGE:
            if length < fixed:
                raise ParseError(f"message record at +{start - FRAME_SIZE} is too short")
            channel_id, sequence, log_time, publish_time = unpack_fixed(data, start)
            append(Message(channel_id, sequence, log_time, publish_time, data[start + fixed : pos]))
        elif opcode == OP_CHANNEL:
            channel = Channel.decode(data[start:pos])
            channels.setdefault(channel.id, channel)
        elif opcode == OP_SCHEMA:
            schema = Schema.decode(data[start:pos])
            schemas.setdefault(schema.id, schema)
        elif opcode == 0:
            raise ParseError(f"invalid opcode 0x00 at +{start - FRAME_SIZE}")
    return out
