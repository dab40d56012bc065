"""Errors of the bag layer: few classes, each one telling the user what to do.

Every failure the bag layer reports on purpose is a :class:`~nutation_sim.errors.BagError`
with a one-line message (the command line prints it and exits 2). The subclasses
exist where the remedy differs:

* :class:`BagNotFoundError`: no bag, or a file it lists, at that path. Check the path.
* :class:`BagExistsError`: a bag is to be written where one exists. Choose another
  name, or pass ``overwrite=True``.
* :class:`BagCorruptError` (file and byte offset): a storage file fails a check;
  :class:`BagTruncatedError`, a subclass, when it ends early (a killed recorder).
  Run ``nutation-sim bag recover``.
* :class:`BagMetadataError`: ``metadata.yaml``, a QoS string or the stored run
  info is unreadable or inconsistent. ``bag recover`` rebuilds metadata.yaml.
* :class:`UnsupportedStorageError`: the bag is not MCAP (e.g. ``sqlite3``).
  Convert it (``ros2 bag convert``).
* :class:`UnknownTypeError` (``type_name``): no usable definition of a message
  type, none found or the bag's does not decode a message. Source the package's
  workspace, or pass the definition (``schema=``).
* :class:`BagWriteError`: the disk refused (full, permission, I/O); complete
  chunks are kept. Free space, then ``bag recover``.
* :class:`BagUsageError` (also a ``ValueError``): the API was called wrongly.

Exceptions of the libraries underneath (``struct.error``, zstd errors, YAML errors,
``OSError``) are translated where the bag layer knows which file and which byte
offset they concern.
"""

from __future__ import annotations

from pathlib import Path

from nutation_sim.errors import BagError

__all__ = [
    "BagCorruptError",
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
    """The bag directory, its storage file or a file its metadata lists does not exist."""


class BagExistsError(BagError):
    """A bag is to be written where one already exists, without ``overwrite=True``."""


class BagCorruptError(BagError):
    """A storage file holds bytes that fail a checksum or cannot be parsed.

    ``path`` is the file and ``offset`` the byte offset of the damaged record.
    ``nutation-sim bag recover`` keeps every chunk that is still whole.
    """

    def __init__(self, message: str, *, path: Path, offset: int) -> None:
        super().__init__(message)
        self.path = path
        self.offset = offset


class BagTruncatedError(BagCorruptError):
    """A storage file ends early: the recorder stopped without closing it.

    ``path`` is the file, ``offset`` the first byte that is not part of a complete
    record and ``size`` the file's size in bytes.
    """

    def __init__(self, message: str, *, path: Path, offset: int, size: int) -> None:
        super().__init__(message, path=path, offset=offset)
        self.size = size


class BagMetadataError(BagError):
    """``metadata.yaml``, a QoS profile string or a stored run-info record is malformed."""


class UnsupportedStorageError(BagError):
    """The bag uses a storage plugin other than MCAP (e.g. ``sqlite3``)."""


class UnknownTypeError(BagError):
    """No usable definition of the ROS type ``type_name``.

    Either none was found (bag, ament index, given text), or the bag's own
    definition does not decode one of its messages.
    """

    def __init__(self, message: str, *, type_name: str) -> None:
        super().__init__(message)
        self.type_name = type_name


class BagWriteError(BagError):
    """Writing failed (disk full, permission, I/O error); data already flushed is kept."""


class BagUsageError(BagError, ValueError):
    """The bag API was called wrongly (unknown topic, write after finish, bad value)."""
