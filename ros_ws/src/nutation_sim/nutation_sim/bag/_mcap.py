"""MCAP files: a chunked writer made for crash safety and a reader that never trusts the bytes.

The format is foxglove/mcap's ``docs/specification``. It is implemented here rather
than through the ``mcap`` package because the bag layer needs three things that
package does not give: byte offsets in every error, a tolerant scan of files that
were cut or damaged, and control over what reaches the disk when:

* Schema, Channel and Metadata records are written straight into the data
  section (outside chunks) as soon as they are known, so a crash never leaves
  messages whose channel was only described inside a lost chunk;
* a chunk is written as one record followed by its message indexes, then the
  stream is flushed to the OS: after a SIGKILL every chunk before the one being
  filled is complete on disk;
* the reader validates chunk CRCs, the summary CRC, record lengths against the
  file size and chunk-index offsets against the records they point at, and turns
  every failure into :class:`BagCorruptError` or :class:`BagTruncatedError`
  naming the file and the byte offset.

The ``mcap`` package is used by the tests and the benchmark as the reference.
"""

from __future__ import annotations

import re
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import zstandard

from nutation_sim.bag.errors import BagCorruptError, BagError, BagTruncatedError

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

_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_CHUNK_FIXED = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_FOOTER = struct.Struct("<BQQQI")  # opcode, length, summary_start, summary_offset_start, crc
_FOOTER_SIZE = _FOOTER.size  # 29
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_INDEX_ENTRY = struct.Struct("<QQ")


# ---------------------------------------------------------------------- encoding
def _string(value: str) -> bytes:
    raw = value.encode("utf-8")
    return _U32.pack(len(raw)) + raw


def _string_map(values: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(opcode, len(body)) + body


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    body = _U16.pack(schema_id) + _string(name) + _string(encoding) + _U32.pack(len(data)) + data
    return _record(OP_SCHEMA, body)


def channel_record(
    channel_id: int, schema_id: int, topic: str, encoding: str, metadata: dict[str, str]
) -> bytes:
    body = (
        _U16.pack(channel_id)
        + _U16.pack(schema_id)
        + _string(topic)
        + _string(encoding)
        + _string_map(metadata)
    )
    return _record(OP_CHANNEL, body)


def metadata_record(name: str, data: dict[str, str]) -> bytes:
    return _record(OP_METADATA, _string(name) + _string_map(data))


# ---------------------------------------------------------------------- parsed records
@dataclass
class SchemaInfo:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ChannelInfo:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class RawMessage:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class ChunkRef:
    """Where a group of messages lives: a Chunk record, or a run of loose Message records."""

    offset: int  # of the record (Chunk) or of the first loose Message record
    start_time: int
    end_time: int
    compression: str = ""
    uncompressed_size: int = 0
    crc: int = 0
    data_offset: int = -1  # -1: not read yet (from a chunk index)
    data_length: int = 0
    loose: bool = False
    record_length: int = 0  # whole record including its 9-byte head, from the chunk index
    message_count: int | None = None


@dataclass
class Loss:
    """Bytes of a file that could not be read back."""

    path: Path
    offset: int
    length: int
    reason: str
    messages: int | None = None  # known only when an index said how many

    def describe(self) -> str:
        what = f"{self.messages} messages" if self.messages is not None else "unknown messages"
        return f"{self.path.name}: {self.length} bytes from offset {self.offset} ({what}): " + (
            self.reason
        )


@dataclass
class Statistics:
    message_count: int = 0
    start_time: int = 0
    end_time: int = 0
    channel_counts: dict[int, int] = field(default_factory=dict)
    chunk_count: int = 0


def file_order_key(path: Path) -> tuple[str, int]:
    """Sort ``bag_2.mcap`` before ``bag_10.mcap``."""
    match = re.search(r"_(\d+)\.mcap$", path.name)
    if match is None:
        return (path.stem, -1)
    return (path.name[: match.start()], int(match.group(1)))


class _ParseError(Exception):
    """Internal: a record body is shorter than its fields claim."""


class _Cursor:
    __slots__ = ("data", "pos")

    def __init__(self, data: bytes, pos: int = 0) -> None:
        self.data = data
        self.pos = pos

    def take(self, n: int) -> bytes:
        end = self.pos + n
        if n < 0 or end > len(self.data):
            raise _ParseError(f"field of {n} bytes runs past the end of the record")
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
            raise _ParseError(f"string is not UTF-8: {exc}") from None

    def string_map(self) -> dict[str, str]:
        size = self.u32()
        end = self.pos + size
        if end > len(self.data):
            raise _ParseError("map runs past the end of the record")
        out = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        if self.pos != end:
            raise _ParseError("map entries overrun the map's length")
        return out


def _parse_schema(body: bytes) -> SchemaInfo:
    c = _Cursor(body)
    schema_id = c.u16()
    name = c.string()
    encoding = c.string()
    data = c.take(c.u32())
    return SchemaInfo(schema_id, name, encoding, data)


def _parse_channel(body: bytes) -> ChannelInfo:
    c = _Cursor(body)
    return ChannelInfo(c.u16(), c.u16(), c.string(), c.string(), c.string_map())


def _parse_metadata(body: bytes) -> tuple[str, dict[str, str]]:
    c = _Cursor(body)
    return c.string(), c.string_map()


def parse_records(
    data: bytes,
    *,
    on_schema: Callable[[SchemaInfo], None],
    on_channel: Callable[[ChannelInfo], None],
    on_message: Callable[[RawMessage], None],
) -> None:
    """Parse a record stream (a chunk's content, or a run of loose records)."""
    pos, end = 0, len(data)
    while pos < end:
        if end - pos < 9:
            raise _ParseError(f"{end - pos} stray bytes at the end of the record stream")
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        body_start = pos + 9
        body_end = body_start + length
        if body_end > end:
            raise _ParseError(f"record 0x{opcode:02x} at +{pos} runs past the end")
        if opcode == OP_MESSAGE:
            if length < _MESSAGE_FIXED:
                raise _ParseError(f"message record at +{pos} is too short")
            channel_id, sequence, log_time, publish_time = struct.unpack_from(
                "<HIQQ", data, body_start
            )
            on_message(
                RawMessage(
                    channel_id,
                    sequence,
                    log_time,
                    publish_time,
                    data[body_start + _MESSAGE_FIXED : body_end],
                )
            )
        elif opcode == OP_CHANNEL:
            on_channel(_parse_channel(data[body_start:body_end]))
        elif opcode == OP_SCHEMA:
            on_schema(_parse_schema(data[body_start:body_end]))
        elif opcode == 0:
            raise _ParseError(f"invalid opcode 0x00 at +{pos}")
        pos = body_end


# ---------------------------------------------------------------------- writer
class ChunkedWriter:
    """Writes one MCAP file: chunked, indexed, with summary, CRCs and summary offsets.

    ``stream`` must be positioned at 0 of an empty file. Nothing here catches
    ``OSError``: the caller knows which file it is and what is already safe.
    """

    def __init__(
        self,
        stream: BinaryIO,
        *,
        chunk_size: int,
        compression: str,
        compression_level: int,
        profile: str = "ros2",
        library: str = "nutation_sim",
    ) -> None:
        if compression not in ("zstd", ""):
            raise BagError(f"unsupported chunk compression {compression!r} (use 'zstd' or '')")
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._compressor = zstandard.ZstdCompressor(level=compression_level)
        self._profile = profile
        self._library = library
        self._pos = 0
        self._data_crc = 0
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[int]] = {}  # channel -> flat [time, offset, ...]
        self._chunk_start = 0
        self._chunk_end = 0
        self._chunk_messages = 0
        self._schemas: dict[int, bytes] = {}
        self._channels: dict[int, bytes] = {}
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self.message_count = 0
        self.flushed_message_count = 0
        self.start_time = 0
        self.end_time = 0
        self.chunk_count = 0
        self.finished = False

    @property
    def bytes_written(self) -> int:
        return self._pos

    @property
    def pending_bytes(self) -> int:
        return len(self._chunk)

    @property
    def pending_messages(self) -> int:
        return self._chunk_messages

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._pos += len(data)

    def start(self) -> None:
        self._write(MAGIC + _record(OP_HEADER, _string(self._profile) + _string(self._library)))

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        rec = schema_record(schema_id, name, encoding, data)
        self._schemas[schema_id] = rec
        self._write(rec)

    def add_channel(
        self, channel_id: int, schema_id: int, topic: str, encoding: str, meta: dict[str, str]
    ) -> None:
        rec = channel_record(channel_id, schema_id, topic, encoding, meta)
        self._channels[channel_id] = rec
        self._channel_counts.setdefault(channel_id, 0)
        self._write(rec)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._pos
        rec = metadata_record(name, data)
        self._write(rec)
        self._metadata_indexes.append(
            _record(OP_METADATA_INDEX, _INDEX_ENTRY.pack(offset, len(rec)) + _string(name))
        )

    def add_message(
        self,
        channel_id: int,
        log_time: int,
        publish_time: int,
        data: bytes | bytearray | memoryview,
        sequence: int = 0,
    ) -> bool:
        """Buffer one message; return True when this closed and wrote a chunk."""
        chunk = self._chunk
        offset = len(chunk)
        chunk += _MESSAGE_HEAD.pack(
            OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time
        )
        chunk += data
        index = self._chunk_index.get(channel_id)
        if index is None:
            self._chunk_index[channel_id] = [log_time, offset]
        else:
            index.append(log_time)
            index.append(offset)
        if self._chunk_messages == 0:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        self._chunk_messages += 1
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        if self.message_count == 0:
            self.start_time = self.end_time = log_time
        elif log_time < self.start_time:
            self.start_time = log_time
        elif log_time > self.end_time:
            self.end_time = log_time
        self.message_count += 1
        if len(chunk) >= self._chunk_size:
            self.flush_chunk()
            return True
        return False

    def flush_chunk(self) -> int:
        """Write the chunk being filled (if any) and its message indexes; return its size."""
        if self._chunk_messages == 0:
            return 0
        raw = bytes(self._chunk)
        crc = zlib.crc32(raw)
        data = self._compressor.compress(raw) if self._compression == "zstd" else raw
        body = (
            _CHUNK_FIXED.pack(self._chunk_start, self._chunk_end, len(raw), crc)
            + _string(self._compression)
            + _U64.pack(len(data))
        )
        chunk_offset = self._pos
        chunk_length = 9 + len(body) + len(data)
        index_offsets = bytearray()
        indexes = bytearray()
        index_pos = chunk_offset + chunk_length
        for channel_id in sorted(self._chunk_index):
            flat = self._chunk_index[channel_id]
            entries = struct.pack(f"<{len(flat)}Q", *flat)
            rec = _record(
                OP_MESSAGE_INDEX, _U16.pack(channel_id) + _U32.pack(len(entries)) + entries
            )
            index_offsets += struct.pack("<HQ", channel_id, index_pos + len(indexes))
            indexes += rec
        # One write for the whole chunk and its indexes: a crash leaves either nothing
        # or a prefix of it, which the tolerant reader recognises as a cut record.
        self._write(_RECORD_HEAD.pack(OP_CHUNK, len(body) + len(data)) + body + data + indexes)
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                struct.pack("<QQQQ", self._chunk_start, self._chunk_end, chunk_offset, chunk_length)
                + _U32.pack(len(index_offsets))
                + bytes(index_offsets)
                + _U64.pack(len(indexes))
                + _string(self._compression)
                + struct.pack("<QQ", len(data), len(raw)),
            )
        )
        self.chunk_count += 1
        self.flushed_message_count += self._chunk_messages
        self._chunk = bytearray()
        self._chunk_index = {}
        self._chunk_messages = 0
        return chunk_length

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary, the footer and the closing magic."""
        if self.finished:
            return
        self.flush_chunk()
        self._write(_record(OP_DATA_END, _U32.pack(self._data_crc)))
        summary_start = self._pos
        summary = bytearray()
        offsets = bytearray()

        def group(opcode: int, records: list[bytes]) -> None:
            if not records:
                return
            start = summary_start + len(summary)
            for rec in records:
                summary.extend(rec)
            offsets.extend(
                _record(
                    OP_SUMMARY_OFFSET,
                    struct.pack("<BQQ", opcode, start, summary_start + len(summary) - start),
                )
            )

        group(OP_SCHEMA, list(self._schemas.values()))
        group(OP_CHANNEL, list(self._channels.values()))
        counts = b"".join(struct.pack("<HQ", k, v) for k, v in sorted(self._channel_counts.items()))
        stats = _record(
            OP_STATISTICS,
            struct.pack(
                "<QHIIIIQQ",
                self.message_count,
                len(self._schemas),
                len(self._channels),
                0,
                len(self._metadata_indexes),
                self.chunk_count,
                self.start_time,
                self.end_time,
            )
            + _U32.pack(len(counts))
            + counts,
        )
        group(OP_STATISTICS, [stats])
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        group(OP_METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + len(summary)
        summary.extend(offsets)
        footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._write(bytes(summary) + footer_head + _U32.pack(crc) + MAGIC)
        self.finished = True


# ---------------------------------------------------------------------- reader
class McapFile:
    """One MCAP file opened for reading.

    Opening reads the summary when the file has a valid footer; otherwise (or when
    the summary is damaged and ``tolerant``) it scans the data section record by
    record. ``tolerant=False`` raises on the first problem; ``tolerant=True``
    keeps every complete, valid chunk and lists what was lost in :attr:`losses`.
    """

    def __init__(self, path: Path, *, tolerant: bool = False) -> None:
        self.path = path
        self.tolerant = tolerant
        self.profile = ""
        self.library = ""
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.chunks: list[ChunkRef] = []
        self.stats = Statistics()
        self.losses: list[Loss] = []
        self.warnings: list[str] = []
        self.truncated = False
        self.has_summary = False
        self.compressions: set[str] = set()
        self._have_stats = False
        try:
            self.size = path.stat().st_size
            self._f: BinaryIO = path.open("rb")
        except OSError as exc:
            raise BagError(f"cannot open {path}: {exc.strerror or exc}") from None
        try:
            self._open()
        except BaseException:
            self._f.close()
            raise

    def close(self) -> None:
        self._f.close()

    # ---------------------------------------------------------------- helpers
    def _read_at(self, offset: int, length: int) -> bytes:
        self._f.seek(offset)
        data = self._f.read(length)
        if len(data) != length:
            raise self._truncated(offset, f"expected {length} bytes at offset {offset}")
        return data

    def _corrupt(self, offset: int, reason: str) -> BagCorruptError:
        return BagCorruptError(
            f"{self.path} is corrupt at byte {offset}: {reason}", path=self.path, offset=offset
        )

    def _truncated(self, offset: int, reason: str) -> BagTruncatedError:
        return BagTruncatedError(
            f"{self.path} is truncated: {reason}; the file ends at byte {self.size} "
            f"(the recorder probably stopped without closing it; "
            f"`nutation-sim bag recover` rewrites it from its complete chunks)",
            path=self.path,
            offset=offset,
            size=self.size,
        )

    def _lose(self, offset: int, length: int, reason: str, messages: int | None = None) -> None:
        self.losses.append(Loss(self.path, offset, length, reason, messages))

    # ---------------------------------------------------------------- open
    def _open(self) -> None:
        if self.size < len(MAGIC):
            self.truncated = True
            if not self.tolerant:
                raise self._truncated(0, "the file is shorter than the MCAP magic")
            if self.size:
                self._lose(0, self.size, "file shorter than the MCAP magic")
            return
        magic = self._read_at(0, len(MAGIC))
        if magic != MAGIC:
            alike = sum(a == b for a, b in zip(magic, MAGIC, strict=True))
            if not self.tolerant or alike < len(MAGIC) - 1:
                raise self._corrupt(0, "not an MCAP file (bad magic)")
            self.warnings.append(f"{self.path.name}: the MCAP magic is damaged; read anyway")
        data_start = self._read_header()
        footer = self._read_footer()
        if footer is not None:
            summary_start, summary_offset_start, crc = footer
            footer_pos = self.size - len(MAGIC) - _FOOTER_SIZE
            if summary_start:
                try:
                    self._read_summary(summary_start, footer_pos, summary_offset_start, crc)
                    self.has_summary = True
                except (BagCorruptError, _ParseError) as exc:
                    if not self.tolerant:
                        if isinstance(exc, BagCorruptError):
                            raise
                        raise self._corrupt(summary_start, f"bad summary: {exc}") from None
                    self.warnings.append(
                        f"{self.path.name}: summary unreadable ({exc}); scanned the data instead"
                    )
                    self._reset_summary()
            data_end = summary_start if summary_start else footer_pos
            if self.has_summary and self._summary_is_complete():
                return
            self.chunks = []
            self._scan(data_start, data_end, closed=True)
        else:
            self.truncated = True
            end = self._scan(data_start, self.size, closed=False)
            if not self.tolerant:
                raise self._truncated(
                    end, f"it has no footer; its last complete record ends at byte {end}"
                )
        self._count_scanned()

    def _reset_summary(self) -> None:
        self.schemas.clear()
        self.channels.clear()
        self.metadata.clear()
        self.chunks = []
        self.stats = Statistics()
        self.has_summary = False
        self._have_stats = False

    def _read_header(self) -> int:
        pos = len(MAGIC)
        if self.size < pos + 9:
            self.truncated = True
            if not self.tolerant:
                raise self._truncated(pos, "the header record is cut")
            return self.size
        opcode, length = _RECORD_HEAD.unpack(self._read_at(pos, 9))
        if opcode != OP_HEADER:
            raise self._corrupt(pos, f"first record is 0x{opcode:02x}, not a header")
        if pos + 9 + length > self.size:
            self.truncated = True
            if not self.tolerant:
                raise self._truncated(pos, "the header record is cut")
            return self.size
        try:
            c = _Cursor(self._read_at(pos + 9, length))
            self.profile = c.string()
            self.library = c.string()
        except _ParseError as exc:
            raise self._corrupt(pos, f"bad header record: {exc}") from None
        return pos + 9 + int(length)

    def _read_footer(self) -> tuple[int, int, int] | None:
        tail_size = _FOOTER_SIZE + len(MAGIC)
        if self.size < len(MAGIC) + tail_size:
            return None
        tail = self._read_at(self.size - tail_size, tail_size)
        if tail[-len(MAGIC) :] != MAGIC:
            return None
        opcode, length, summary_start, summary_offset_start, crc = _FOOTER.unpack(
            tail[:_FOOTER_SIZE]
        )
        if opcode != OP_FOOTER or length != 20:
            return None
        footer_pos = self.size - tail_size
        if summary_start and not len(MAGIC) <= summary_start <= footer_pos:
            raise self._corrupt(footer_pos, f"footer points at summary offset {summary_start}")
        if summary_offset_start and not summary_start <= summary_offset_start <= footer_pos:
            raise self._corrupt(footer_pos, "footer points outside the summary")
        return summary_start, summary_offset_start, crc

    def _read_summary(self, start: int, footer_pos: int, offset_start: int, crc: int) -> None:
        summary = self._read_at(start, footer_pos - start)
        if crc:
            head = struct.pack("<BQQQ", OP_FOOTER, 20, start, offset_start)
            actual = zlib.crc32(head, zlib.crc32(summary))
            if actual != crc:
                raise self._corrupt(
                    start,
                    f"summary checksum mismatch (stored {crc:#010x}, computed {actual:#010x})",
                )
        self._have_stats = False
        pos = 0
        metadata_offsets: list[int] = []
        while pos < len(summary):
            if len(summary) - pos < 9:
                raise _ParseError("stray bytes at the end of the summary")
            opcode, length = _RECORD_HEAD.unpack_from(summary, pos)
            body = summary[pos + 9 : pos + 9 + length]
            if len(body) != length:
                raise _ParseError(f"summary record 0x{opcode:02x} runs past the footer")
            if opcode == OP_SCHEMA:
                schema = _parse_schema(body)
                self.schemas[schema.id] = schema
            elif opcode == OP_CHANNEL:
                channel = _parse_channel(body)
                self.channels[channel.id] = channel
            elif opcode == OP_STATISTICS:
                self._parse_statistics(body)
            elif opcode == OP_CHUNK_INDEX:
                self.chunks.append(self._parse_chunk_index(body, start + pos))
            elif opcode == OP_METADATA_INDEX:
                c = _Cursor(body)
                metadata_offsets.append(c.u64())
            pos += 9 + length
        for offset in metadata_offsets:
            self.metadata.append(self._read_metadata_at(offset))

    def _parse_statistics(self, body: bytes) -> None:
        c = _Cursor(body)
        message_count = c.u64()
        c.take(2 + 4 + 4 + 4)
        chunk_count = c.u32()
        start_time, end_time = c.u64(), c.u64()
        size = c.u32()
        end = c.pos + size
        counts = {}
        while c.pos < end:
            channel_id = c.u16()
            counts[channel_id] = c.u64()
        self.stats = Statistics(message_count, start_time, end_time, counts, chunk_count)
        self._have_stats = True

    def _parse_chunk_index(self, body: bytes, at: int) -> ChunkRef:
        c = _Cursor(body)
        start_time, end_time, offset, length = c.u64(), c.u64(), c.u64(), c.u64()
        c.take(c.u32())  # message index offsets: not needed, chunks are parsed whole
        c.u64()
        compression = c.string()
        c.u64()
        uncompressed = c.u64()
        if offset < len(MAGIC) or offset + length > self.size or length < 9:
            raise self._corrupt(at, f"chunk index points outside the file (offset {offset})")
        self.compressions.add(compression)
        return ChunkRef(
            offset,
            start_time,
            end_time,
            compression,
            uncompressed,
            record_length=length,
        )

    def _read_metadata_at(self, offset: int) -> tuple[str, dict[str, str]]:
        if not len(MAGIC) <= offset <= self.size - 9:
            raise self._corrupt(offset, "metadata index points outside the file")
        opcode, length = _RECORD_HEAD.unpack(self._read_at(offset, 9))
        if opcode != OP_METADATA:
            raise self._corrupt(offset, "metadata index points at a record that is not metadata")
        if offset + 9 + length > self.size:
            raise self._corrupt(offset, "metadata record runs past the end of the file")
        try:
            return _parse_metadata(self._read_at(offset + 9, length))
        except _ParseError as exc:
            raise self._corrupt(offset, f"bad metadata record: {exc}") from None

    def _summary_is_complete(self) -> bool:
        """A summary is enough when its statistics and chunk indexes cover the file."""
        if not self._have_stats:
            return False
        if self.stats.message_count and len(self.chunks) != self.stats.chunk_count:
            return False
        return not (self.stats.message_count and not self.chunks)

    # ---------------------------------------------------------------- scan
    def _scan(self, pos: int, end: int, *, closed: bool) -> int:
        """Walk the data section's records from ``pos``; ``closed``: the file has a footer.

        Returns the offset where the readable records end.
        """
        loose: ChunkRef | None = None
        while pos < end:
            if end - pos < 9:
                self._cut(pos, end, closed, "a record header is cut")
                return pos
            opcode, length = _RECORD_HEAD.unpack(self._read_at(pos, 9))
            body_end = pos + 9 + length
            if opcode == 0:
                self._damaged(pos, end, "invalid opcode 0x00 (zeroed or overwritten bytes)")
                return pos
            if body_end > end:
                self._cut(pos, end, closed, f"record 0x{opcode:02x} of {length} bytes is cut")
                return pos
            if opcode != OP_MESSAGE:
                loose = None
            try:
                if opcode == OP_CHUNK:
                    self.chunks.append(self._chunk_at(pos, length))
                elif opcode == OP_MESSAGE:
                    if length < _MESSAGE_FIXED:
                        raise _ParseError("message record too short")
                    log_time = _U64.unpack(self._read_at(pos + 9 + 6, 8))[0]
                    if loose is None:
                        loose = ChunkRef(pos, log_time, log_time, loose=True, data_offset=pos)
                        self.chunks.append(loose)
                    loose.start_time = min(loose.start_time, log_time)
                    loose.end_time = max(loose.end_time, log_time)
                    loose.data_length = body_end - pos
                elif opcode == OP_SCHEMA:
                    schema = _parse_schema(self._read_at(pos + 9, length))
                    self.schemas[schema.id] = schema
                elif opcode == OP_CHANNEL:
                    channel = _parse_channel(self._read_at(pos + 9, length))
                    self.channels[channel.id] = channel
                elif opcode == OP_METADATA:
                    self.metadata.append(_parse_metadata(self._read_at(pos + 9, length)))
                elif opcode in (OP_DATA_END, OP_FOOTER):
                    return pos
            except _ParseError as exc:
                self._damaged(pos, end, f"bad record 0x{opcode:02x}: {exc}")
                return pos
            pos = body_end
        return pos

    def _cut(self, pos: int, end: int, closed: bool, reason: str) -> None:
        if closed:
            # A file with a valid footer cannot end early: a length field is wrong.
            self._damaged(pos, end, reason)
            return
        self.truncated = True
        if not self.tolerant:
            raise self._truncated(pos, f"{reason} at byte {pos}")
        self._lose(pos, end - pos, f"truncated: {reason}")

    def _damaged(self, pos: int, end: int, reason: str) -> None:
        if not self.tolerant:
            raise self._corrupt(pos, reason)
        self._lose(pos, end - pos, reason)

    def _chunk_at(self, pos: int, length: int) -> ChunkRef:
        head = self._read_at(pos + 9, min(length, _CHUNK_FIXED.size + 4))
        c = _Cursor(head)
        start_time, end_time, uncompressed, crc = c.u64(), c.u64(), c.u64(), c.u32()
        comp_len = c.u32()
        if comp_len > 64:
            raise _ParseError(f"compression name of {comp_len} bytes")
        tail = self._read_at(pos + 9 + len(head), comp_len + 8)
        c = _Cursor(tail)
        compression = c.take(comp_len).decode("utf-8", "replace")
        data_length = c.u64()
        data_offset = pos + 9 + len(head) + len(tail)
        if data_offset + data_length != pos + 9 + length:
            raise _ParseError("chunk data length disagrees with the record length")
        self.compressions.add(compression)
        return ChunkRef(
            pos,
            start_time,
            end_time,
            compression,
            uncompressed,
            crc,
            data_offset,
            data_length,
            record_length=9 + length,
        )

    def _count_scanned(self) -> None:
        """Decompress every scanned chunk once: exact counts, and damage found now."""
        stats = Statistics()
        kept = []
        for ref in self.chunks:
            counts: dict[int, int] = {}
            try:
                messages = self.load(ref)
            except BagCorruptError as exc:
                if not self.tolerant:
                    raise
                self._lose(ref.offset, ref.record_length or ref.data_length, str(exc))
                continue
            for msg in messages:
                counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
                if stats.message_count == 0:
                    stats.start_time = stats.end_time = msg.log_time
                else:
                    stats.start_time = min(stats.start_time, msg.log_time)
                    stats.end_time = max(stats.end_time, msg.log_time)
                stats.message_count += 1
            for channel_id, n in counts.items():
                stats.channel_counts[channel_id] = stats.channel_counts.get(channel_id, 0) + n
            ref.message_count = len(messages)
            stats.chunk_count += 0 if ref.loose else 1
            kept.append(ref)
        self.chunks = kept
        self.stats = stats
        self._have_stats = True

    # ---------------------------------------------------------------- chunks
    def load(self, ref: ChunkRef) -> list[RawMessage]:
        """The messages of one chunk, in file order, after every check."""
        if ref.data_offset < 0:
            self._locate(ref)
        data = self._read_at(ref.data_offset, ref.data_length)
        if not ref.loose:
            data = self._decompress(ref, data)
        out: list[RawMessage] = []

        def on_schema(schema: SchemaInfo) -> None:
            self.schemas.setdefault(schema.id, schema)

        def on_channel(channel: ChannelInfo) -> None:
            self.channels.setdefault(channel.id, channel)

        try:
            parse_records(data, on_schema=on_schema, on_channel=on_channel, on_message=out.append)
        except _ParseError as exc:
            raise self._corrupt(ref.offset, f"bad chunk content: {exc}") from None
        return out

    def _locate(self, ref: ChunkRef) -> None:
        opcode, length = _RECORD_HEAD.unpack(self._read_at(ref.offset, 9))
        if opcode != OP_CHUNK or 9 + length != ref.record_length:
            raise self._corrupt(ref.offset, "chunk index points at a record that is not its chunk")
        try:
            found = self._chunk_at(ref.offset, length)
        except _ParseError as exc:
            raise self._corrupt(ref.offset, f"bad chunk record: {exc}") from None
        if found.compression != ref.compression or found.uncompressed_size != (
            ref.uncompressed_size
        ):
            raise self._corrupt(ref.offset, "chunk record disagrees with its chunk index")
        ref.crc, ref.data_offset, ref.data_length = found.crc, found.data_offset, found.data_length

    def _decompress(self, ref: ChunkRef, data: bytes) -> bytes:
        if ref.compression == "zstd":
            try:
                raw = zstandard.ZstdDecompressor().decompress(
                    data, max_output_size=ref.uncompressed_size
                )
            except zstandard.ZstdError as exc:
                raise self._corrupt(ref.offset, f"zstd chunk does not decompress: {exc}") from None
        elif ref.compression == "lz4":
            try:
                import lz4.frame
            except ImportError:
                raise BagError(
                    f"{self.path} has lz4-compressed chunks; install the 'lz4' package"
                ) from None
            try:
                raw = lz4.frame.decompress(data)
            except RuntimeError as exc:
                raise self._corrupt(ref.offset, f"lz4 chunk does not decompress: {exc}") from None
        elif ref.compression == "":
            raw = data
        else:
            raise self._corrupt(ref.offset, f"unknown chunk compression {ref.compression!r}")
        if len(raw) != ref.uncompressed_size:
            raise self._corrupt(
                ref.offset,
                f"chunk holds {len(raw)} bytes, its header says {ref.uncompressed_size}",
            )
        if ref.crc:
            actual = zlib.crc32(raw)
            if actual != ref.crc:
                raise self._corrupt(
                    ref.offset,
                    f"chunk checksum mismatch (stored {ref.crc:#010x}, computed {actual:#010x})",
                )
        return raw

    def unchecked_chunks(self) -> int:
        """Chunks (or runs of loose messages) without a CRC: damage in them is undetectable."""
        count = 0
        for ref in self.chunks:
            if ref.data_offset < 0:
                try:
                    self._locate(ref)
                except BagError:
                    continue
            if ref.loose or ref.crc == 0:
                count += 1
        return count

    def iter_chunks(self) -> Iterator[tuple[ChunkRef, list[RawMessage]]]:
        """Every chunk in file order; in tolerant mode damaged ones are skipped and listed."""
        for ref in self.chunks:
            try:
                yield ref, self.load(ref)
            except BagCorruptError as exc:
                if not self.tolerant:
                    raise
                self._lose(ref.offset, ref.record_length or ref.data_length, str(exc))
