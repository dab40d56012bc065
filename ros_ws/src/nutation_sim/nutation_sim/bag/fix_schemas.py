"""Rewrite legacy ``ros2msg`` schemas in the rosbag2 layout (``bag fix-schemas``).

A legacy schema's dependency sections read ``MSG: pkg/msg/Type``, in order of first
use, with no newline before each delimiter. rosbags and ``mcap_ros2`` read them;
Foxglove's parser does not (it finds no definition for the ``pkg/Type`` a field
names). :func:`fix_bag_schemas` rewrites each such schema in the layout rosbag2 writes
(:mod:`nutation_sim.bag.schemas`), from the bag's own definitions (never from
the installed packages, which may differ from the ones the bag was written with).

Nothing else changes: every message (channel, sequence, log and publish time,
bytes), every metadata record and attachment, the header's profile and library,
each channel's topic, encoding and metadata, the files' names and
``metadata.yaml``. Channel and schema ids are renumbered in file order, which no
reader relies on. A file with no schema to rewrite is left as it is (copied byte
for byte with ``out``). In place, each file is written to a temporary file next
to it, checked (counts of messages, metadata records and attachments, read back),
synced and then renamed over the original: a crash leaves either the old or the
new file, and running again finishes the job.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from nutation_sim.bag.errors import BagCorruptError, BagExistsError, BagUsageError, BagWriteError
from nutation_sim.bag.metadata import METADATA_FILE
from nutation_sim.bag.reader import BagReader
from nutation_sim.bag.schemas import SEPARATOR, compose_definition, normalize_type_name

__all__ = ["FileFix", "FixReport", "SchemaFix", "fix_bag_schemas", "is_legacy_schema"]

_LEGACY_HEADER = re.compile(r"^MSG: [A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$", re.M)
_SECTION = re.compile(rf"^{SEPARATOR}\nMSG: (\S+)\n", re.M)


@dataclass(frozen=True)
class SchemaFix:
    """One schema record: what was done with it."""

    type_name: str
    action: str
    """``rewritten`` (or ``to rewrite`` in a dry run), ``kept`` (already rosbag2's
    layout) or ``not ros2msg`` (left alone)."""
    old_bytes: int
    new_bytes: int


@dataclass
class FileFix:
    """One storage file of the bag."""

    path: Path
    schemas: list[SchemaFix] = field(default_factory=list)
    messages: int = 0
    metadata_records: int = 0
    attachments: int = 0
    written_to: Path | None = None

    @property
    def changed(self) -> bool:
        return any(s.action in ("rewritten", "to rewrite") for s in self.schemas)


@dataclass
class FixReport:
    """What :func:`fix_bag_schemas` did (or would do, with ``dry_run``)."""

    bag: Path
    out: Path | None
    dry_run: bool
    files: list[FileFix] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return any(f.changed for f in self.files)

    def to_dict(self) -> dict[str, Any]:
        return {
            "bag": str(self.bag),
            "out": str(self.out) if self.out is not None else None,
            "dry_run": self.dry_run,
            "changed": self.changed,
            "files": [
                {
                    "path": str(f.path),
                    "written_to": str(f.written_to) if f.written_to is not None else None,
                    "messages": f.messages,
                    "metadata_records": f.metadata_records,
                    "attachments": f.attachments,
                    "schemas": [
                        {
                            "type": s.type_name,
                            "action": s.action,
                            "old_bytes": s.old_bytes,
                            "new_bytes": s.new_bytes,
                        }
                        for s in f.schemas
                    ],
                }
                for f in self.files
            ],
        }

    def summary(self) -> str:
        todo = sum(
            1 for f in self.files for s in f.schemas if s.action in ("rewritten", "to rewrite")
        )
        where = f" into {self.out}" if self.out is not None else " in place"
        if self.dry_run:
            return f"{self.bag}: {todo} schema(s) to rewrite (dry run: nothing written)"
        if not todo:
            return f"{self.bag}: every schema is already in rosbag2's layout; nothing rewritten"
        return f"{self.bag}: {todo} schema(s) rewritten in rosbag2's layout{where}"


def is_legacy_schema(encoding: str, text: str) -> bool:
    """True for a ``ros2msg`` schema with a ``MSG: pkg/msg/Type`` section (the legacy form)."""
    return encoding == "ros2msg" and _LEGACY_HEADER.search(text) is not None


def rosbag2_text(type_name: str, text: str, *, where: str) -> str:
    """A legacy schema in rosbag2's layout, from its own sections.

    The legacy form keeps each ``.msg`` text whole, ending with a newline, between its
    ``MSG:`` line and the next delimiter, so each section's text is taken exactly.
    """
    pieces = _SECTION.split(text)
    bodies = {normalize_type_name(type_name): pieces[0]}
    for name, body in zip(pieces[1::2], pieces[2::2], strict=True):
        bodies.setdefault(normalize_type_name(name), body)
    used: set[str] = set()

    def body_of(name: str, used_by: str) -> str:
        if name not in bodies:
            raise BagUsageError(
                f"{where}: the schema of {type_name} names {name} (in {used_by}) but does "
                "not define it; it cannot be rewritten"
            )
        used.add(name)
        return bodies[name]

    new_text, _ = compose_definition(type_name, body_of)
    unused = sorted(set(bodies) - used)
    if unused:
        raise BagUsageError(
            f"{where}: the schema of {type_name} defines {', '.join(unused)}, which none of "
            "its fields uses; it cannot be rewritten without dropping that"
        )
    return new_text


def _records(path: Path) -> Iterator[Any]:
    """The records of one file's data section, chunks opened, in file order."""
    from mcap.records import DataEnd
    from mcap.stream_reader import StreamReader

    try:
        with path.open("rb") as stream:
            for record in StreamReader(stream, validate_crcs=True).records:
                if isinstance(record, DataEnd):
                    return
                yield record
    # McapError (bad records, CRCs), EOFError, OSError, and the chunk decompressors'
    # own errors (zstandard, lz4), which share no base class but Exception
    except Exception as exc:
        raise BagCorruptError(
            f"{path} cannot be read to the end ({exc}); run `nutation-sim bag recover` first",
            path=path,
            offset=0,
        ) from None
    raise BagCorruptError(f"{path} has no data end record", path=path, offset=0)


def _plan(path: Path) -> tuple[FileFix, dict[int, bytes]]:
    """Which schemas of ``path`` change, their new texts by schema id, and its counts."""
    from mcap.records import Attachment, Message, Metadata, Schema

    fix = FileFix(path)
    new_texts: dict[int, bytes] = {}
    for record in _records(path):
        fix.messages += isinstance(record, Message)
        fix.metadata_records += isinstance(record, Metadata)
        fix.attachments += isinstance(record, Attachment)
        if not isinstance(record, Schema) or record.id in new_texts:
            continue
        try:
            text = record.data.decode("utf-8")
        except UnicodeDecodeError:
            text = ""
        if not is_legacy_schema(record.encoding, text):
            action = "kept" if record.encoding == "ros2msg" else "not ros2msg"
            fix.schemas.append(SchemaFix(record.name, action, len(record.data), len(record.data)))
            new_texts[record.id] = record.data
            continue
        data = rosbag2_text(record.name, text, where=str(path)).encode("utf-8")
        fix.schemas.append(SchemaFix(record.name, "to rewrite", len(record.data), len(data)))
        new_texts[record.id] = data
    return fix, new_texts


def _chunk_options(path: Path) -> tuple[int, Any]:
    """The original's chunk size (largest uncompressed chunk) and compression."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType

    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    indexes = summary.chunk_indexes if summary is not None else []
    size = max((c.uncompressed_size for c in indexes), default=1 << 20)
    names = {c.compression for c in indexes}
    compression = CompressionType.ZSTD  # also for a mix, or no chunks at all
    if names == {"lz4"}:
        compression = CompressionType.LZ4
    elif names == {""}:
        compression = CompressionType.NONE
    return max(size, 4096), compression


def _copy_records(path: Path, new_texts: dict[int, bytes], out: IO[bytes]) -> list[int]:
    """Write every record of ``path`` to ``out``, schemas replaced; return the counts
    of messages, metadata records and attachments written."""
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import Writer

    chunk_size, compression = _chunk_options(path)
    writer = Writer(out, chunk_size=chunk_size, compression=compression)
    schema_ids: dict[int, int] = {0: 0}
    channel_ids: dict[int, int] = {}
    counts = [0, 0, 0]
    for record in _records(path):
        if isinstance(record, Header):
            writer.start(profile=record.profile, library=record.library)
        elif isinstance(record, Schema):
            if record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, new_texts[record.id]
                )
        elif isinstance(record, Channel):
            if record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids[record.schema_id],
                    dict(record.metadata),
                )
        elif isinstance(record, Message):
            writer.add_message(
                channel_ids[record.channel_id],
                record.log_time,
                record.data,
                record.publish_time,
                record.sequence,
            )
            counts[0] += 1
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, dict(record.metadata))
            counts[1] += 1
        elif isinstance(record, Attachment):
            writer.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )
            counts[2] += 1
    writer.finish()  # type: ignore[no-untyped-call]
    return counts


def _counts(path: Path) -> list[int]:
    """Messages, metadata records and attachments in the data section of ``path``."""
    from mcap.records import Attachment, Message, Metadata

    counts = [0, 0, 0]
    for record in _records(path):
        for index, kind in enumerate((Message, Metadata, Attachment)):
            counts[index] += isinstance(record, kind)
    return counts


def _check(path: Path, what: str, counts: list[int], fix: FileFix) -> None:
    expected = [fix.messages, fix.metadata_records, fix.attachments]
    if counts != expected:
        raise BagWriteError(
            f"{path}: {what} {counts[0]} messages, {counts[1]} metadata records and "
            f"{counts[2]} attachments, but the original has {expected[0]}, {expected[1]} "
            f"and {expected[2]}; nothing was replaced"
        )


def _rewrite(source: Path, target: Path, new_texts: dict[int, bytes], fix: FileFix) -> None:
    """Write ``target`` from ``source`` through a temporary file and an atomic rename."""
    temp = target.with_name(f".{target.name}.fix-schemas.tmp")
    try:
        with temp.open("wb") as out:
            _check(temp, "wrote", _copy_records(source, new_texts, out), fix)
            out.flush()
            os.fsync(out.fileno())
        _check(temp, "read back", _counts(temp), fix)
        os.replace(temp, target)
        directory = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)
    except OSError as exc:
        raise BagWriteError(f"cannot write {target}: {exc}") from None
    finally:
        temp.unlink(missing_ok=True)
    fix.written_to = target


def _bag_files(bag: Path) -> tuple[list[Path], bool]:
    """The bag's storage files, and whether it is a directory (with metadata.yaml)."""
    with BagReader(bag) as reader:
        if reader.truncated:
            raise BagUsageError(
                f"{bag} is truncated; run `nutation-sim bag recover {bag}` before fix-schemas"
            )
        return list(reader.files), bag.is_dir()


def fix_bag_schemas(
    bag: Path | str, *, out: Path | str | None = None, dry_run: bool = False
) -> FixReport:
    """Rewrite every legacy schema of ``bag`` (a bag directory or one ``.mcap`` file).

    ``out``: write a complete copy there (a new directory, or a new file for a single
    ``.mcap``) and leave ``bag`` untouched; otherwise rewrite in place. ``dry_run``:
    only report. Raises a :class:`~nutation_sim.bag.BagError` subclass on a missing,
    truncated or damaged bag, or when ``out`` exists.
    """
    bag = Path(bag)
    target = Path(out) if out is not None else None
    files, is_dir = _bag_files(bag)
    if target is not None and (target.exists() or target.is_symlink()):
        raise BagExistsError(f"{target} already exists; give a new path to --out")
    if target is not None and target.resolve() == bag.resolve():
        raise BagUsageError("--out is the bag itself; leave --out away to rewrite in place")
    report = FixReport(bag=bag, out=target, dry_run=dry_run)
    plans = []
    for path in files:
        fix, new_texts = _plan(path)
        report.files.append(fix)
        plans.append((path, fix, new_texts))
    if dry_run:
        return report
    if target is not None and is_dir:
        target.mkdir(parents=True)
        if (bag / METADATA_FILE).is_file():
            shutil.copy2(bag / METADATA_FILE, target / METADATA_FILE)
    for path, fix, new_texts in plans:
        if target is None:
            destination = path
        else:
            destination = target / path.relative_to(bag) if is_dir else target
        if not fix.changed:
            if destination != path:
                shutil.copy2(path, destination)
                fix.written_to = destination
            continue
        fix.schemas = [
            SchemaFix(s.type_name, "rewritten", s.old_bytes, s.new_bytes)
            if s.action == "to rewrite"
            else s
            for s in fix.schemas
        ]
        _rewrite(path, destination, new_texts, fix)
    return report
