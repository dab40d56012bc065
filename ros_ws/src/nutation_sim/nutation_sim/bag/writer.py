"""Writing rosbag2 bags (MCAP storage) from already-serialised CDR messages.

A bag is a directory ``NAME/`` holding ``metadata.yaml`` and ``NAME_0.mcap``,
``NAME_1.mcap``... in the layout rosbag2 writes, so ``ros2 bag info/play``,
rosbags, Foxglove and the ``mcap`` tools open it.

What the writer promises when it is killed:

* ``metadata.yaml`` exists from :meth:`BagWriter.start` on, marked
  ``custom_data: {nutation_sim.bag_state: recording}``, and is replaced atomically
  by the final one at :meth:`BagWriter.finish` (``complete``);
* messages are buffered in one chunk of at most ``chunk_size`` bytes, and a chunk
  is written and handed to the OS when it is full or ``chunk_interval`` seconds
  after its first message, whichever comes first. After a SIGKILL at any moment
  everything but the chunk being filled is on disk, and
  :func:`nutation_sim.bag.recover_bag` gets it back. ``fsync=True`` also makes
  each written chunk survive power loss, at the cost of one fsync per chunk.

A recorder calls :meth:`BagWriter.write` from its subscription callback: the call
appends to an in-memory buffer (no system call unless a chunk closes), and
:meth:`BagWriter.flush_if_due` from a timer bounds the age of buffered data when
messages stop arriving.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import BinaryIO

from nutation_sim import __version__
from nutation_sim.bag._mcap import Channel, ChunkedWriter, Metadata, Schema, TimeSpan
from nutation_sim.bag.errors import BagError, BagExistsError, BagUsageError, BagWriteError
from nutation_sim.bag.metadata import (
    METADATA_FILE,
    BagMetadata,
    FileInformation,
    TopicMetadata,
    dump_metadata,
    write_metadata,
)
from nutation_sim.bag.qos import Qos, dump_qos_string
from nutation_sim.bag.schemas import MessageDefinition, SchemaStore, normalize_type_name

__all__ = ["BAG_STATE_KEY", "BagWriter"]

#: custom_data key saying whether the bag was closed: recording, complete, recovered.
BAG_STATE_KEY = "nutation_sim.bag_state"
LIBRARY = f"nutation_sim {__version__}"
_NAME = re.compile(r"^[A-Za-z0-9._-]+$")


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    schema_id: int
    qos: list[Qos]
    type_hash: str
    channel_metadata: dict[str, str]
    message_count: int = 0


@dataclass
class _File:
    name: str
    writer: ChunkedWriter | None = None  # while it is open
    stream: BinaryIO | None = None
    span: TimeSpan | None = None  # of its messages, once it is closed
    size: int = 0


@dataclass
class _Schema:
    id: int
    definition: MessageDefinition


@dataclass
class _Pending:
    """Metadata records to repeat at the start of every split file."""

    records: list[tuple[str, dict[str, str]]] = field(default_factory=list)


class BagWriter:
    """Write a rosbag2 MCAP bag directory.

    ``with BagWriter(path) as bag: bag.add_topic(...); bag.write(...)``.
    All options are keyword-only; sizes are bytes, durations seconds.
    ``max_file_size``/``max_file_duration`` of 0 mean no splitting.

    Raises (from the constructor, :meth:`start`, :meth:`add_topic`, :meth:`write`,
    :meth:`finish`):
        BagUsageError: a bad option or call (unknown topic, time out of range,
            write after finish).
        BagExistsError: a bag is already at ``path`` (and ``overwrite`` is False,
            or the directory holds files that are not part of a bag).
        UnknownTypeError: no definition of a topic's type was found.
        BagWriteError: the disk refused; the writer keeps what is complete and
            refuses further writes.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        overwrite: bool = False,
        chunk_size: int = 1024 * 1024,
        chunk_interval: float = 1.0,
        compression: str = "zstd",
        compression_level: int = 3,
        max_file_size: int = 0,
        max_file_duration: float = 0.0,
        schemas: SchemaStore | None = None,
        custom_data: Mapping[str, str] | None = None,
        ros_distro: str | None = None,
        fsync: bool = False,
    ) -> None:
        self.path = Path(path)
        if chunk_size < 1:
            raise BagUsageError(f"chunk_size must be positive, got {chunk_size}")
        if not chunk_interval >= 0.0:
            raise BagUsageError(f"chunk_interval must be >= 0 s, got {chunk_interval}")
        if max_file_size < 0 or not max_file_duration >= 0.0:
            raise BagUsageError("max_file_size and max_file_duration must be >= 0")
        if compression not in ("zstd", "none", ""):
            raise BagUsageError(f"compression must be 'zstd' or 'none', got {compression!r}")
        self._overwrite = overwrite
        self._chunk_size = min(chunk_size, max_file_size) if max_file_size else chunk_size
        self._chunk_interval = chunk_interval
        self._compression = "zstd" if compression == "zstd" else ""
        self._level = compression_level
        self._max_file_size = max_file_size
        self._max_file_duration_ns = round(max_file_duration * 1e9)
        self._store = schemas if schemas is not None else SchemaStore()
        self._custom: dict[str, str] = {}
        for key, value in (custom_data or {}).items():
            self._check_custom(key, value)
            self._custom[key] = value
        self._distro = ros_distro if ros_distro is not None else os.environ.get("ROS_DISTRO", "")
        self._fsync = fsync
        self._name = self.path.name
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, _Schema] = {}
        self._metadata = _Pending()
        self._files: list[_File] = []
        self._stream: BinaryIO | None = None
        self._mcap: ChunkedWriter | None = None
        self._chunk_opened = 0.0
        self._started = False
        self._finished = False
        self._failed: BagWriteError | None = None
        self._lock = threading.Lock()
        self._flushed_before = 0  # messages in files already closed
        self._total = 0
        self._chunk_seconds_max = 0.0

    # ------------------------------------------------------------------ state
    @property
    def message_count(self) -> int:
        """Messages accepted by :meth:`write` so far."""
        return self._total

    @property
    def flushed_message_count(self) -> int:
        """Messages in complete chunks handed to the OS: what survives a SIGKILL now."""
        current = self._mcap.flushed_message_count if self._mcap is not None else 0
        return self._flushed_before + current

    @property
    def files(self) -> list[Path]:
        return [self.path / f.name for f in self._files]

    @property
    def topics(self) -> list[str]:
        return list(self._topics)

    @property
    def failed(self) -> bool:
        return self._failed is not None

    @property
    def finished(self) -> bool:
        return self._finished

    def __enter__(self) -> BagWriter:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            self.finish()
        except BagError:
            if exc_type is None:
                raise

    # ------------------------------------------------------------------ start
    def start(self) -> BagWriter:
        """Create the directory, the first MCAP file and a provisional metadata.yaml."""
        with self._lock:
            if self._started:
                return self
            if self._finished:
                raise BagUsageError(f"bag {self.path} is already finished")
            if not _NAME.match(self._name):
                raise BagUsageError(
                    f"bag name {self._name!r} must be letters, digits, '.', '_' or '-'"
                )
            self._prepare_directory()
            self._started = True
            try:
                self._open_file()
                write_metadata(self.path, self._bag_metadata(state="recording"))
            except OSError as exc:
                raise self._fail(exc, "creating the bag") from None
            return self

    def _prepare_directory(self) -> None:
        path = self.path
        if path.exists() or path.is_symlink():
            if not path.is_dir():
                raise BagExistsError(f"{path} exists and is not a directory")
            entries = list(path.iterdir())
            if entries and not self._overwrite:
                raise BagExistsError(
                    f"bag {path} already exists; choose another name or pass overwrite=True"
                )
            if entries:
                foreign = [
                    e.name
                    for e in entries
                    if not (
                        e.name == METADATA_FILE
                        or e.name.endswith((".mcap", ".mcap.orig", ".tmp", ".db3"))
                        or e.name.startswith(f".{METADATA_FILE}")
                        or e.name.startswith(f"{METADATA_FILE}.orig")
                    )
                ]
                if foreign:
                    raise BagExistsError(
                        f"refusing to overwrite {path}: it holds files that are not part of a "
                        f"bag ({', '.join(sorted(foreign)[:5])})"
                    )
                try:
                    shutil.rmtree(path)
                except OSError as exc:
                    raise BagWriteError(f"cannot remove the old bag {path}: {exc}") from None
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagWriteError(f"cannot create bag directory {path}: {exc.strerror}") from None

    def _open_output(self, path: Path) -> BinaryIO:
        """The stream for one MCAP file (a seam for tests that simulate a full disk)."""
        return path.open("xb")

    def _open_file(self) -> None:
        info = _File(f"{self._name}_{len(self._files)}.mcap")
        self._files.append(info)
        self._stream = info.stream = self._open_output(self.path / info.name)
        self._mcap = info.writer = ChunkedWriter(
            self._stream,
            chunk_size=self._chunk_size,
            compression=self._compression,
            compression_level=self._level,
            library=LIBRARY,
        )
        self._mcap.start()
        for schema in self._schemas.values():
            self._write_schema(schema)
        for topic in self._topics.values():
            self._write_channel(topic)
        for name, data in self._metadata.records:
            self._mcap.add_metadata(Metadata(name, data))
        self._stream.flush()

    def _write_schema(self, schema: _Schema) -> None:
        assert self._mcap is not None
        d = schema.definition
        self._mcap.add_schema(Schema(schema.id, d.type_name, d.encoding, d.text.encode("utf-8")))

    def _write_channel(self, topic: _Topic) -> None:
        assert self._mcap is not None
        self._mcap.add_channel(
            Channel(topic.channel_id, topic.schema_id, topic.name, "cdr", topic.channel_metadata)
        )

    # ------------------------------------------------------------------ topics
    def add_topic(
        self,
        name: str,
        type: str,
        *,
        qos: Qos | Sequence[Qos] | None = None,
        schema: MessageDefinition | str | None = None,
        type_hash: str | None = None,
    ) -> None:
        """Declare a topic before writing to it.

        ``schema``: a :class:`MessageDefinition`, or ros2msg text (a single ``.msg``
        or a full definition); by default the definition is found in the ament
        index. ``qos``: the profiles the topic's publishers offered.
        Declaring the same topic again with the same type does nothing.
        """
        if not name or not isinstance(name, str):
            raise BagUsageError(f"topic name must be a non-empty string, got {name!r}")
        type_name = normalize_type_name(type)
        self.start()
        with self._lock:
            self._check_writable()
            known = self._topics.get(name)
            if known is not None:
                if known.type != type_name:
                    raise BagUsageError(
                        f"topic {name} is already declared with type {known.type}, not {type_name}"
                    )
                return
            schema_entry = self._schema_for(type_name, schema)
            definition = schema_entry.definition
            digest = type_hash if type_hash is not None else definition.type_hash
            if qos is None:
                profiles: list[Qos] = []
            elif isinstance(qos, Qos):
                profiles = [qos]
            else:
                profiles = list(qos)
            topic = _Topic(
                name=name,
                type=type_name,
                channel_id=len(self._topics) + 1,
                schema_id=schema_entry.id,
                qos=profiles,
                type_hash=digest,
                channel_metadata={
                    "offered_qos_profiles": dump_qos_string(profiles),
                    "topic_type_hash": digest,
                },
            )
            self._topics[name] = topic
            try:
                self._write_channel(topic)
                assert self._stream is not None
                self._stream.flush()
            except OSError as exc:
                raise self._fail(exc, f"declaring topic {name}") from None

    def _schema_for(self, type_name: str, schema: MessageDefinition | str | None) -> _Schema:
        known = self._schemas.get(type_name)
        if known is not None:
            return known
        if isinstance(schema, MessageDefinition):
            definition = schema
            if normalize_type_name(definition.type_name) != type_name:
                raise BagUsageError(
                    f"schema is for {definition.type_name}, but the topic type is {type_name}"
                )
        else:
            if isinstance(schema, str):
                self._store.add_definition(type_name, schema)
            definition = self._store.get(type_name)
        entry = _Schema(len(self._schemas) + 1, definition)
        self._schemas[type_name] = entry
        try:
            self._write_schema(entry)
        except OSError as exc:
            raise self._fail(exc, f"writing the schema of {type_name}") from None
        return entry

    # ------------------------------------------------------------------ metadata
    @staticmethod
    def _check_custom(key: object, value: object) -> None:
        if not isinstance(key, str) or not isinstance(value, str):
            raise BagUsageError(f"custom_data keys and values must be strings: {key!r}={value!r}")

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``custom_data`` entry of metadata.yaml (rewritten at once if started)."""
        self._check_custom(key, value)
        with self._lock:
            self._custom[key] = value
            if self._started and not self._finished and self._failed is None:
                try:
                    write_metadata(self.path, self._bag_metadata(state="recording"))
                except OSError as exc:
                    raise self._fail(exc, "rewriting metadata.yaml") from None

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP Metadata record now; it is repeated in every later split file."""
        record = {}
        for key, value in data.items():
            self._check_custom(key, value)
            record[key] = value
        self.start()
        with self._lock:
            self._check_writable()
            self._metadata.records.append((name, record))
            assert self._mcap is not None and self._stream is not None
            try:
                self._mcap.add_metadata(Metadata(name, record))
                self._stream.flush()
            except OSError as exc:
                raise self._fail(exc, f"writing metadata record {name!r}") from None

    # ------------------------------------------------------------------ write
    def write(
        self,
        topic: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one serialised (CDR) message; times are nanoseconds since the epoch."""
        with self._lock:
            entry = self._topics.get(topic)
            if entry is None or self._mcap is None:
                self._check_writable()
                raise BagUsageError(f"topic {topic!r} was not declared with add_topic()")
            if self._failed is not None or self._finished:
                self._check_writable()
            if type(log_time_ns) is not int or not 0 <= log_time_ns < 1 << 64:
                raise BagUsageError(f"log_time_ns must be an int in [0, 2**64): {log_time_ns!r}")
            if publish_time_ns is None:
                publish_time_ns = log_time_ns
            elif type(publish_time_ns) is not int or not 0 <= publish_time_ns < 1 << 64:
                raise BagUsageError(f"publish_time_ns must be an int >= 0, got {publish_time_ns!r}")
            try:
                if self._max_file_duration_ns and self._file_too_long(log_time_ns):
                    self._split()
                mcap = self._mcap
                if mcap.pending_messages == 0:
                    self._chunk_opened = time.monotonic()
                wrote_chunk = mcap.add_message(entry.channel_id, log_time_ns, publish_time_ns, data)
                entry.message_count += 1
                self._total += 1
                if wrote_chunk:
                    self._after_chunk()
                elif (
                    self._chunk_interval
                    and time.monotonic() - self._chunk_opened >= self._chunk_interval
                ):
                    mcap.flush_chunk()
                    self._after_chunk()
            except OSError as exc:
                raise self._fail(exc, f"writing a message on {topic}") from None

    def _file_too_long(self, log_time_ns: int) -> bool:
        """True when a message at ``log_time_ns`` belongs in a new file (max_file_duration)."""
        assert self._mcap is not None
        first = self._mcap.start_time
        return first is not None and log_time_ns - first >= self._max_file_duration_ns

    def take_chunk_seconds_max(self) -> float:
        """The longest time [s] a chunk took to be compressed and handed to the OS
        (fsync included) since the last call, which starts a new span."""
        longest, self._chunk_seconds_max = self._chunk_seconds_max, 0.0
        return longest

    def _after_chunk(self) -> None:
        assert self._stream is not None and self._mcap is not None
        start = time.perf_counter()
        self._stream.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())
        took = self._mcap.last_flush_seconds + time.perf_counter() - start
        self._chunk_seconds_max = max(self._chunk_seconds_max, took)
        if self._max_file_size and self._mcap.bytes_written >= self._max_file_size:
            self._split()

    def flush(self) -> None:
        """Write the chunk being filled and hand everything to the OS (fsync if asked)."""
        with self._lock:
            if not self._started or self._finished or self._failed is not None:
                return
            assert self._mcap is not None
            try:
                if self._mcap.flush_chunk():
                    self._after_chunk()
                else:
                    assert self._stream is not None
                    self._stream.flush()
            except OSError as exc:
                raise self._fail(exc, "flushing") from None

    def flush_if_due(self) -> bool:
        """Flush when the chunk being filled is older than ``chunk_interval``; for timers."""
        mcap = self._mcap
        if (
            mcap is None
            or mcap.pending_messages == 0
            or time.monotonic() - self._chunk_opened < self._chunk_interval
        ):
            return False
        self.flush()
        return True

    # ------------------------------------------------------------------ split & finish
    def _close_file(self, info: _File) -> None:
        mcap, stream = info.writer, info.stream
        assert mcap is not None and stream is not None
        mcap.flush_chunk()
        mcap.add_metadata(
            Metadata(
                "rosbag2",
                {
                    "serialized_metadata": dump_metadata(
                        self._bag_metadata(state="recording"), top_level=False
                    ),
                    "ROS_DISTRO": self._distro,
                },
            )
        )
        mcap.finish()
        info.size = mcap.bytes_written
        info.span = mcap.span()
        self._flushed_before += mcap.flushed_message_count
        stream.flush()
        if self._fsync:
            os.fsync(stream.fileno())
        stream.close()
        info.writer = info.stream = None
        if self._mcap is mcap:
            self._stream = None
            self._mcap = None

    def _split(self) -> None:
        """Go on in a new file: opened and listed in metadata.yaml before the old one closes.

        In that order, a kill at any moment leaves a file without footer that
        metadata.yaml lists, so a reader sees the bag as truncated, never as whole.
        """
        old = self._files[-1]
        try:
            self._open_file()
            write_metadata(self.path, self._bag_metadata(state="recording"), fsync=self._fsync)
            self._close_file(old)
        except OSError:
            if old.stream is not None:
                with contextlib.suppress(OSError):
                    old.stream.close()
                old.writer = old.stream = None
            raise

    def finish(self) -> BagMetadata:
        """Close the last file (summary, indexes) and write the final metadata.yaml.

        Idempotent. After a write error it only closes what is open: the files keep
        every chunk that was written, for :func:`recover_bag`.
        """
        with self._lock:
            if self._finished:
                return self._bag_metadata(state="complete")
            self._finished = True
            if not self._started:
                return self._bag_metadata(state="complete")
            if self._failed is not None:
                self._abandon()
                return self._bag_metadata(state="recording")
            try:
                self._close_file(self._files[-1])
                meta = self._bag_metadata(state="complete")
                write_metadata(self.path, meta, fsync=self._fsync)
            except OSError as exc:
                self._finished = False
                raise self._fail(exc, "closing the bag") from None
            return meta

    close = finish

    def _abandon(self) -> None:
        if self._stream is not None:
            with contextlib.suppress(OSError):
                self._stream.close()
            self._stream = None

    def _check_writable(self) -> None:
        if self._failed is not None:
            raise BagWriteError(f"bag {self.path} cannot be written any more: {self._failed}")
        if self._finished:
            raise BagUsageError(f"bag {self.path} is finished; nothing more can be written")
        if not self._started:
            raise BagUsageError(f"bag {self.path} is not started; call start() or use `with`")

    def _fail(self, exc: OSError, doing: str) -> BagWriteError:
        lost = self._mcap.pending_messages if self._mcap is not None else 0
        kept = self.flushed_message_count
        reason = "the disk is full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        where = self.path / self._files[-1].name if self._files else self.path
        error = BagWriteError(
            f"{doing} in {where} failed: {reason}; {kept} messages already in complete "
            f"chunks are kept on disk, {lost} buffered messages are lost "
            "(`nutation-sim bag recover` makes the files readable again)"
        )
        self._failed = error
        self._abandon()
        with contextlib.suppress(OSError):  # a full disk: the MCAP files are what matters
            write_metadata(self.path, self._bag_metadata(state="recording"))
        return error

    @staticmethod
    def _file_span(f: _File) -> TimeSpan:
        if f.span is not None:
            return f.span
        if f.writer is not None:
            return f.writer.span()
        return TimeSpan()  # its stream never opened, or failed

    def _bag_metadata(self, *, state: str) -> BagMetadata:
        spans = [self._file_span(f) for f in self._files]
        files = [
            FileInformation(
                path=f.name,
                starting_time_ns=span.start,
                duration_ns=span.duration,
                message_count=span.count,
            )
            for f, span in zip(self._files, spans, strict=True)
        ]
        whole = TimeSpan.union(spans)
        custom = dict(self._custom)
        custom[BAG_STATE_KEY] = state
        return BagMetadata(
            storage_identifier="mcap",
            relative_file_paths=[f.name for f in self._files],
            starting_time_ns=whole.start,
            duration_ns=whole.duration,
            message_count=self._total,
            topics=[
                TopicMetadata(
                    name=t.name,
                    type=t.type,
                    serialization_format="cdr",
                    offered_qos_profiles=list(t.qos),
                    type_description_hash=t.type_hash,
                    message_count=t.message_count,
                )
                for t in self._topics.values()
            ],
            compression_format="",
            compression_mode="",
            files=files,
            custom_data=custom,
            ros_distro=self._distro,
        )
