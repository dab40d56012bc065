"""Fixtures of the bag-layer tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from bag_helpers import (
    DAMPER_STATE,
    IMU,
    NUTATION_MSGS_SRC,
    STRING,
    VECTOR3_STAMPED,
    Messages,
    Written,
    prefixes,
    write_bag,
)

from nutation_sim.bag import SchemaStore


@pytest.fixture(scope="session")
def schema_store() -> SchemaStore:
    """Definitions from the ament index, nutation_msgs from the source tree if not built."""
    store = SchemaStore(prefixes=prefixes(), package_paths={"nutation_msgs": NUTATION_MSGS_SRC})
    if not (STRING in store and IMU in store):
        pytest.skip("std_msgs/sensor_msgs definitions not found; set AMENT_PREFIX_PATH")
    return store


@pytest.fixture(scope="session")
def typestore(schema_store: SchemaStore) -> Any:
    """A rosbags typestore built from the same definitions the writer embeds."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    for name in (STRING, VECTOR3_STAMPED, IMU, DAMPER_STATE):
        d = schema_store.get(name)
        store.register(get_types_from_msg(d.text, d.type_name))
    return store


@pytest.fixture(scope="session")
def messages(typestore: Any) -> Messages:
    return Messages(typestore)


@pytest.fixture()
def string_bag(tmp_path: Path, schema_store: SchemaStore, messages: Messages) -> Callable[..., Any]:
    """Factory: a single-file bag of n String messages in chunks of ~chunk_size bytes."""

    def make(n: int = 400, name: str = "strings", **options: Any) -> tuple[Path, Written]:
        path = tmp_path / name
        options.setdefault("chunk_size", 2048)
        options.setdefault("chunk_interval", 0.0)
        entries = [
            ("/chatter", STRING, 1_000_000_000 + 1_000_000 * i, messages.string(i))
            for i in range(n)
        ]
        return path, write_bag(path, entries, store=schema_store, **options)

    return make
