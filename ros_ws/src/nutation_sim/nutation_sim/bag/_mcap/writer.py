"""Writing one MCAP file: chunked, indexed, with summary, CRCs and summary offsets.

Made for crash safety rather than for the smallest file:

* Schema, Channel and Metadata records go straight into the data section
  (outside chunks) as soon as they are known, so a crash never leaves messages
  whose channel was only described inside a lost chunk;
* a chunk is written as one ``write`` of the Chunk record followed by its
  Message Index records: a crash leaves either nothing of it or a prefix, which
  the tolerant reader recognises as a cut record. The caller flushes the stream
  after :meth:`ChunkedWriter.add_message` reports a closed chunk, so after a
  SIGKILL every chunk before the one being filled is complete on disk.

Nothing here catches ``OSError``: the caller knows which file it is and what is
already safe. The record layouts are those of :mod:`nutation_sim.bag._mcap.records`.
"""

from __future__ import annotations

import time
import zlib
from typing import BinaryIO

import zstandard

from nutation_sim.bag._mcap.records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK_INDEX,
    OP_MESSAGE,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
    TimeSpan,
)
from nutation_sim.bag.errors import BagUsageError

__all__ = ["COMPRESSIONS", "ChunkedWriter"]

#: chunk compressions this writer produces ('' = none)
COMPRESSIONS = ("zstd", "")

_MESSAGE_HEAD = Message.HEAD.pack
_MESSAGE_FIXED = Message.FIXED.size


class ChunkedWriter:
    """Writes one MCAP file to ``stream``, positioned at 0 of an empty file.

    Call :meth:`start`, then add records in any order, then :meth:`finish`.
    Times are nanoseconds; sizes bytes.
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
        if compression not in COMPRESSIONS:
            raise BagUsageError(f"unsupported chunk compression {compression!r} (use 'zstd' or '')")
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._compressor = zstandard.ZstdCompressor(level=compression_level)
        self._header = Header(profile, library)
        self._pos = 0
        self._data_crc = 0
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[int]] = {}  # channel -> flat [time, offset, ...]
        self._chunk_span = TimeSpan()
        self._span = TimeSpan()  # of the messages in written chunks
        self._schemas: dict[int, bytes] = {}
        self._channels: dict[int, bytes] = {}
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self.chunk_count = 0
        self.last_flush_seconds = 0.0
        """How long the last chunk took to compress and write [s]."""
        self.finished = False

    # ------------------------------------------------------------------ state
    @property
    def bytes_written(self) -> int:
        return self._pos

    @property
    def pending_bytes(self) -> int:
        return len(self._chunk)

    @property
    def pending_messages(self) -> int:
        return self._chunk_span.count

    @property
    def message_count(self) -> int:
        """Messages added, written or still in the chunk being filled."""
        return self._span.count + self._chunk_span.count

    @property
    def flushed_message_count(self) -> int:
        """Messages in chunks already written to the stream."""
        return self._span.count

    @property
    def start_time(self) -> int | None:
        """The earliest log time added so far [ns]; None before the first message."""
        span = self.span()
        return span.start if span.count else None

    def span(self) -> TimeSpan:
        """Log times of every message added so far (a copy)."""
        out = TimeSpan()
        out.merge(self._span)
        out.merge(self._chunk_span)
        return out

    # ------------------------------------------------------------------ records
    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._pos += len(data)

    def start(self) -> None:
        self._write(MAGIC + self._header.encode())

    def add_schema(self, schema: Schema) -> None:
        record = schema.encode()
        self._schemas[schema.id] = record
        self._write(record)

    def add_channel(self, channel: Channel) -> None:
        record = channel.encode()
        self._channels[channel.id] = record
        self._channel_counts.setdefault(channel.id, 0)
        self._write(record)

    def add_metadata(self, metadata: Metadata) -> None:
        offset = self._pos
        record = metadata.encode()
        self._write(record)
        self._metadata_indexes.append(MetadataIndex(offset, len(record), metadata.name).encode())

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
        chunk += _MESSAGE_HEAD(
            OP_MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time
        )
        chunk += data
        index = self._chunk_index.get(channel_id)
        if index is None:
            self._chunk_index[channel_id] = [log_time, offset]
        else:
            index.append(log_time)
            index.append(offset)
        self._chunk_span.add(log_time)
        if len(chunk) >= self._chunk_size:
            self.flush_chunk()
            return True
        return False

    def flush_chunk(self) -> int:
        """Write the chunk being filled (if any) and its message indexes; return its size."""
        span = self._chunk_span
        if span.count == 0:
            return 0
        start = time.perf_counter()
        raw = bytes(self._chunk)
        data = self._compressor.compress(raw) if self._compression == "zstd" else raw
        chunk = Chunk(span.start, span.end, len(raw), zlib.crc32(raw), self._compression, data)
        record = chunk.encode()
        chunk_offset = self._pos
        index_offsets: dict[int, int] = {}
        indexes = bytearray()
        index_pos = chunk_offset + len(record)
        for channel_id in sorted(self._chunk_index):
            flat = self._chunk_index[channel_id]
            index_offsets[channel_id] = index_pos + len(indexes)
            indexes += MessageIndex(channel_id, flat).encode()
            self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + (
                len(flat) // 2
            )
        # One write for the chunk and its indexes (see the module docstring).
        self._write(record + indexes)
        self._chunk_indexes.append(
            ChunkIndex(
                span.start,
                span.end,
                chunk_offset,
                len(record),
                index_offsets,
                len(indexes),
                self._compression,
                len(data),
                len(raw),
            ).encode()
        )
        self.chunk_count += 1
        self.last_flush_seconds = time.perf_counter() - start
        self._span.merge(span)
        self._chunk = bytearray()
        self._chunk_index = {}
        self._chunk_span = TimeSpan()
        return len(record)

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary, the footer and the closing magic."""
        if self.finished:
            return
        self.flush_chunk()
        self._write(DataEnd(self._data_crc).encode())
        summary_start = self._pos
        summary = bytearray()
        offsets = bytearray()
        span = self._span
        statistics = Statistics(
            message_count=span.count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            metadata_count=len(self._metadata_indexes),
            chunk_count=self.chunk_count,
            message_start_time=span.start,
            message_end_time=span.end,
            channel_message_counts=self._channel_counts,
        )
        groups = (
            (OP_SCHEMA, list(self._schemas.values())),
            (OP_CHANNEL, list(self._channels.values())),
            (OP_STATISTICS, [statistics.encode()]),
            (OP_CHUNK_INDEX, self._chunk_indexes),
            (OP_METADATA_INDEX, self._metadata_indexes),
        )
        for opcode, records in groups:
            if not records:
                continue
            start = summary_start + len(summary)
            for record in records:
                summary += record
            offsets += SummaryOffset(opcode, start, summary_start + len(summary) - start).encode()
        footer = Footer(summary_start, summary_start + len(summary))
        summary += offsets
        footer.summary_crc = zlib.crc32(footer.crc_prefix(), zlib.crc32(summary))
        self._write(bytes(summary) + footer.encode() + MAGIC)
        self.finished = True
