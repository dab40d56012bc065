"""Damaged bags: a typed, clear error or a correct recovery, never a foreign exception."""

from __future__ import annotations

import errno
import random
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import pytest
from bag_helpers import STRING

from nutation_sim.bag import (
    BagCorruptError,
    BagError,
    BagMetadataError,
    BagNotFoundError,
    BagReader,
    BagTruncatedError,
    BagWriteError,
    BagWriter,
    SchemaStore,
    bag_info,
    read_run_info,
    recover_bag,
    write_run_info,
)


def _chunks(path: Path) -> list[tuple[int, int]]:
    """(start offset, end offset) of every chunk record, from the mcap library's index."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return [
        (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length) for c in summary.chunk_indexes
    ]


def _messages_per_chunk(path: Path) -> list[int]:
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    counts = []
    with path.open("rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                counts.append(sum(isinstance(r, Message) for r in breakup_chunk(record)))
    return counts


@pytest.fixture()
def damaged_copy(tmp_path: Path) -> Callable[[Path], Path]:
    def copy(bag: Path) -> Path:
        target = tmp_path / f"copy_{len(list(tmp_path.iterdir()))}" / bag.name
        shutil.copytree(bag, target)
        return target

    return copy


def _read_all(path: Path, **options: Any) -> list[tuple[str, int, bytes]]:
    with BagReader(path, **options) as reader:
        return [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]


def test_truncated_file_at_several_offsets(
    string_bag: Callable[..., Any], damaged_copy: Callable[[Path], Path]
) -> None:
    bag, written = string_bag(400)
    mcap = bag / "strings_0.mcap"
    size = mcap.stat().st_size
    chunks = _chunks(mcap)
    per_chunk = _messages_per_chunk(mcap)
    assert len(chunks) >= 8
    mid_chunk = (chunks[3][0] + chunks[3][1]) // 2
    offsets = [
        0,
        5,
        8,
        30,
        chunks[0][0] + 3,
        mid_chunk,
        chunks[3][1],
        chunks[5][1] + 4,
        chunks[-1][1] - 1,
        size - 40,
        size - 1,
    ]
    for cut in offsets:
        copy = damaged_copy(bag)
        with (copy / mcap.name).open("r+b") as f:
            f.truncate(cut)
        with pytest.raises(BagTruncatedError) as excinfo:
            BagReader(copy)
        assert "truncated" in str(excinfo.value) and mcap.name in str(excinfo.value)
        assert excinfo.value.size == cut
        # tolerant: exactly the messages of the chunks that are complete before the cut
        keep = sum(n for (start, end), n in zip(chunks, per_chunk, strict=True) if end <= cut)
        with BagReader(copy, tolerant=True) as reader:
            assert reader.truncated
            assert reader.message_count == keep
            got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
            lost = sum(loss.length for loss in reader.losses)
        assert got == written[:keep]
        if cut == mid_chunk:  # a cut inside a record says how many bytes were lost
            assert lost == cut - chunks[3][0]
        info = bag_info(copy)
        assert info.truncated and info.message_count == keep
        report = recover_bag(copy)
        assert report.messages_recovered == keep
        if keep or cut >= 30:
            assert _read_all(copy) == written[:keep]


def test_bit_flipped_chunk_is_reported_with_file_and_offset(
    string_bag: Callable[..., Any], damaged_copy: Callable[[Path], Path]
) -> None:
    bag, written = string_bag(400)
    mcap = bag / "strings_0.mcap"
    chunks = _chunks(mcap)
    per_chunk = _messages_per_chunk(mcap)
    copy = damaged_copy(bag)
    start, end = chunks[2]
    with (copy / mcap.name).open("r+b") as f:
        f.seek((start + end) // 2 + 10)
        byte = f.read(1)
        f.seek(-1, 1)
        f.write(bytes([byte[0] ^ 0x10]))
    # the summary is intact, so opening works; reading the chunk does not
    with BagReader(copy) as reader, pytest.raises(BagCorruptError) as excinfo:
        list(reader.messages())
    assert excinfo.value.offset == start and excinfo.value.path.name == mcap.name
    assert f"byte {start}" in str(excinfo.value)
    before, after = sum(per_chunk[:2]), sum(per_chunk[:3])
    with BagReader(copy, tolerant=True) as reader:
        got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
        assert len(reader.losses) == 1
    assert got == written[:before] + written[after:]
    report = recover_bag(copy)
    assert report.messages_recovered == len(written) - per_chunk[2]
    assert report.files[0].status == "rewritten"
    assert (copy / f"{mcap.name}.orig").exists()
    assert _read_all(copy) == written[:before] + written[after:]


def test_random_bit_flips_never_leak_or_lie(
    string_bag: Callable[..., Any], damaged_copy: Callable[[Path], Path], schema_store: SchemaStore
) -> None:
    bag, written = string_bag(120, chunk_size=1024)
    with BagWriter(bag, schemas=schema_store, overwrite=True, chunk_size=1024) as w:
        w.add_topic("/chatter", STRING)
        write_run_info(w, {"spin_rate": 3.0}, {"t_hat": 40.0})
        for topic, t, data in written:
            w.write(topic, data, t)
    mcap = bag / "strings_0.mcap"
    size = mcap.stat().st_size
    rng = random.Random(11)
    outcomes = {"same": 0, "error": 0}
    for _ in range(60):
        copy = damaged_copy(bag)
        with (copy / mcap.name).open("r+b") as f:
            pos = rng.randrange(size)
            f.seek(pos)
            byte = f.read(1)
            f.seek(pos)
            f.write(bytes([byte[0] ^ (1 << rng.randrange(8))]))
        try:
            with BagReader(copy) as reader:
                got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
                run = read_run_info(reader)
        except BagError:
            outcomes["error"] += 1
            try:
                with BagReader(copy, tolerant=True) as reader:
                    got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
            except BagError:
                continue  # e.g. the header's opcode: not recognisable as MCAP any more
            assert set(got) <= set(written)  # tolerant drops data, never alters it
            continue
        assert got == written, f"flip at byte {pos} changed the data silently"
        assert run is not None and run.parameters == {"spin_rate": 3.0}
        outcomes["same"] += 1
    assert outcomes["error"] > 10


def test_missing_metadata_yaml_is_rebuilt_from_mcap(string_bag: Callable[..., Any]) -> None:
    bag, written = string_bag(100)
    (bag / "metadata.yaml").unlink()
    with BagReader(bag) as reader:
        assert reader.metadata is None and reader.metadata_source == "mcap"
        assert any("metadata.yaml is missing" in w for w in reader.warnings)
        assert [(t.name, t.type, t.message_count) for t in reader.topics] == [
            ("/chatter", STRING, 100)
        ]
        assert [(m.topic, m.log_time_ns, m.data) for m in reader.messages()] == written
    assert bag_info(bag).metadata_source == "mcap"
    report = recover_bag(bag)
    assert report.metadata_rewritten and (bag / "metadata.yaml").exists()
    with BagReader(bag) as reader:
        assert reader.warnings == [] and reader.message_count == 100


def test_bad_yaml(string_bag: Callable[..., Any]) -> None:
    bag, written = string_bag(50)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9, [unclosed\n")
    with pytest.raises(BagMetadataError, match="not valid YAML"):
        BagReader(bag)
    with BagReader(bag, tolerant=True) as reader:
        assert any("unreadable" in w for w in reader.warnings)
        assert reader.message_count == 50
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: nine\n")
    with pytest.raises(BagMetadataError, match="'version' is str, expected int"):
        BagReader(bag)
    report = recover_bag(bag)
    assert report.metadata_backup == "metadata.yaml.orig"
    assert _read_all(bag) == written


def test_unknown_storage_id(string_bag: Callable[..., Any]) -> None:
    bag, _ = string_bag(10)
    text = (
        (bag / "metadata.yaml")
        .read_text()
        .replace("storage_identifier: mcap", "storage_identifier: sqlite3")
    )
    (bag / "metadata.yaml").write_text(text)
    for call in (BagReader, bag_info, recover_bag):
        with pytest.raises(BagError) as excinfo:
            call(bag)
        assert type(excinfo.value).__name__ == "UnsupportedStorageError"
        assert "'sqlite3'" in str(excinfo.value) and "MCAP" in str(excinfo.value)


def test_missing_bag_and_missing_file(tmp_path: Path, string_bag: Callable[..., Any]) -> None:
    for call in (BagReader, bag_info, recover_bag):
        with pytest.raises(BagNotFoundError, match="does not exist"):
            call(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagNotFoundError, match="not a rosbag2 bag"):
        BagReader(tmp_path / "empty")
    bag, _ = string_bag(10)
    (bag / "strings_0.mcap").unlink()
    with pytest.raises(BagNotFoundError, match=r"lists strings_0\.mcap"):
        BagReader(bag)


def test_not_an_mcap_file(tmp_path: Path) -> None:
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"PK\x03\x04 definitely a zip file" * 10)
    with pytest.raises(BagCorruptError, match="bad magic"):
        BagReader(tmp_path / "junk")
    report = recover_bag(tmp_path / "junk")
    assert report.files[0].status == "dropped"
    assert (tmp_path / "junk" / "junk_0.mcap.orig").exists()


def test_corrupt_summary_is_detected(
    string_bag: Callable[..., Any], damaged_copy: Callable[[Path], Path]
) -> None:
    bag, written = string_bag(200)
    copy = damaged_copy(bag)
    path = copy / "strings_0.mcap"
    data = bytearray(path.read_bytes())
    data[-60] ^= 0xFF  # inside the summary offsets, covered by the summary CRC
    path.write_bytes(bytes(data))
    with pytest.raises(BagCorruptError, match="summary checksum mismatch"):
        BagReader(copy)
    with BagReader(copy, tolerant=True) as reader:
        assert [(m.topic, m.log_time_ns, m.data) for m in reader.messages()] == written
        assert any("summary unreadable" in w for w in reader.warnings)


class _FullDisk:
    """A file that accepts ``budget`` bytes, then fails like a full disk."""

    def __init__(self, stream: BinaryIO, budget: int) -> None:
        self._stream = stream
        self._budget = budget

    def write(self, data: bytes) -> int:
        if len(data) > self._budget:
            self._stream.write(data[: self._budget])  # a partial write, as the OS does
            self._budget = 0
            raise OSError(errno.ENOSPC, "No space left on device")
        self._budget -= len(data)
        return self._stream.write(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def test_disk_full_is_typed_and_keeps_flushed_data(
    tmp_path: Path, schema_store: SchemaStore, monkeypatch: pytest.MonkeyPatch
) -> None:
    original = BagWriter._open_output
    monkeypatch.setattr(
        BagWriter, "_open_output", lambda self, p: _FullDisk(original(self, p), 30_000)
    )
    bag = tmp_path / "full"
    writer = BagWriter(bag, schemas=schema_store, chunk_size=2000, chunk_interval=0.0)
    writer.add_topic("/raw", STRING)
    with pytest.raises(BagWriteError, match="the disk is full") as excinfo:
        for i in range(10_000):
            writer.write("/raw", i.to_bytes(4, "little") * 25, i)
    assert "kept on disk" in str(excinfo.value)
    flushed = writer.flushed_message_count
    assert flushed > 0 and writer.failed
    with pytest.raises(BagWriteError):
        writer.write("/raw", b"", 10**6)
    writer.finish()  # closes, does not raise again
    report = recover_bag(bag)
    assert report.messages_recovered == flushed
    got = _read_all(bag)
    assert [d for _, _, d in got] == [i.to_bytes(4, "little") * 25 for i in range(flushed)]
