"""The bag layer: rosbag2 MCAP bags written, read, described and recovered without rclpy.

Writing::

    with BagWriter("out/run1", max_file_size=64 << 20) as bag:
        bag.add_topic("/damper/state", "nutation_msgs/msg/DamperState", qos=Qos())
        write_run_info(bag, parameters, prediction)
        bag.write("/damper/state", cdr_bytes, log_time_ns)

Reading::

    with BagReader("out/run1") as bag:
        for topic, type_name, log_time_ns, data in bag.messages(raw=False):
            ...

``bag_info(path)`` describes a bag (never failing on a damaged one) and
``recover_bag(path)`` rewrites what a killed recorder left. Turning the suite's own
topics into arrays is :mod:`nutation_sim.suite`'s job, on top of this layer.

Every error is a :class:`BagError`; the few subclasses (see
:mod:`nutation_sim.bag.errors`) each call for a different remedy.

This is the whole public API. The types these functions return (``TopicInfo``,
``BagMessage``, ``RecoveryReport``, ``RunInfo``...) live in the
modules that define them; ``_mcap`` (the MCAP records, file writer and file
reader) is internal.
"""

from nutation_sim.bag.errors import (
    BagCorruptError,
    BagError,
    BagExistsError,
    BagMetadataError,
    BagNotFoundError,
    BagTruncatedError,
    BagUsageError,
    BagWriteError,
    UnknownTypeError,
    UnsupportedStorageError,
)
from nutation_sim.bag.info import BagInfo, bag_info
from nutation_sim.bag.qos import Qos
from nutation_sim.bag.reader import BagReader
from nutation_sim.bag.recover import recover_bag
from nutation_sim.bag.runinfo import read_run_info, write_run_info
from nutation_sim.bag.schemas import SchemaStore, normalize_type_name
from nutation_sim.bag.writer import BagWriter

__all__ = [
    "BagCorruptError",
    "BagError",
    "BagExistsError",
    "BagInfo",
    "BagMetadataError",
    "BagNotFoundError",
    "BagReader",
    "BagTruncatedError",
    "BagUsageError",
    "BagWriteError",
    "BagWriter",
    "Qos",
    "SchemaStore",
    "UnknownTypeError",
    "UnsupportedStorageError",
    "bag_info",
    "normalize_type_name",
    "read_run_info",
    "recover_bag",
    "write_run_info",
]
