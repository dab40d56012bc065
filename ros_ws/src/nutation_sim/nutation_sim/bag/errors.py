"""Errors of the bag layer.

Every failure the bag layer reports on purpose is a subclass of
:class:`~nutation_sim.errors.BagError`, so the command line prints it in one line
and callers can catch one class. Exceptions of the libraries underneath
(``struct.error``, zstd errors, YAML errors, ``OSError``) are translated at the
point where the bag layer knows which file and which byte offset they concern.
"""

from __future__ import annotations

from pathlib import Path

from nutation_sim.errors import BagError

__all__ = [
    "BagCorruptError",
    "BagDecodeError",
    "BagError",
    "BagExistsError",
    "BagMetadataError",
    "BagNotFoundError",
    "BagTruncatedError",
    "BagUsageError",
    "BagWriteError",
    "UnknownTypeError",
    "UnsupportedStorageError",
]


class BagNotFoundError(BagError):
    """The bag directory (or its storage file) does not exist."""


class BagExistsError(BagError):
    """A bag is to be written where one already exists, without ``overwrite=True``."""


class BagMetadataError(BagError):
    """``metadata.yaml`` (or a metadata record) is unreadable, malformed or inconsistent."""


class UnsupportedStorageError(BagError):
    """The bag uses a storage plugin other than MCAP (e.g. ``sqlite3``)."""


class BagTruncatedError(BagError):
    """A storage file ends early: the recorder stopped without closing it.

    ``path`` is the file, ``offset`` the first byte that is not part of a complete
    record and ``size`` the file's size in bytes.
    """

    def __init__(self, message: str, *, path: Path, offset: int, size: int) -> None:
        super().__init__(message)
        self.path = path
        self.offset = offset
        self.size = size


class BagCorruptError(BagError):
    """A storage file holds bytes that fail a checksum or cannot be parsed.

    ``path`` is the file and ``offset`` the byte offset of the damaged record.
    """

    def __init__(self, message: str, *, path: Path, offset: int) -> None:
        super().__init__(message)
        self.path = path
        self.offset = offset


class UnknownTypeError(BagError):
    """No message definition was found for a ROS type name."""

    def __init__(self, message: str, *, type_name: str) -> None:
        super().__init__(message)
        self.type_name = type_name


class BagDecodeError(BagError):
    """A message's CDR bytes do not deserialise with its topic's definition."""


class BagWriteError(BagError):
    """Writing failed (disk full, permission, I/O error); data already flushed is kept."""


class BagUsageError(BagError, ValueError):
    """The bag API was called wrongly (unknown topic, write after finish, bad value)."""
