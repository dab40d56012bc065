"""Bag layer throughput against the bare ``mcap`` writer, and bytes per message on disk.

Writes the same pre-serialised CDR messages (DamperState and sensor_msgs/Imu,
with values that change from message to message like real telemetry) through

* ``nutation_sim.bag.BagWriter`` (rosbag2 directory, metadata.yaml, schemas, run info),
* ``mcap.writer.Writer`` with the same chunk size and zstd chunk compression,

in the same process, and reports messages per second, the ratio ours/bare and
the bytes each message costs on disk. Reading is measured the same way
(``BagReader.messages`` against ``mcap.reader.make_reader(...).iter_messages``).

    python benchmarks/bench_bag.py [--quick] [--messages N] [--out out/benchmarks]

Needs the ament index of std_msgs/sensor_msgs/geometry_msgs (AMENT_PREFIX_PATH);
nutation_msgs comes from ros_ws/install or, failing that, the source tree.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "ros_ws" / "src" / "nutation_sim"))

import numpy as np  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

from nutation_sim.bag import BagReader, BagWriter, SchemaStore, write_run_info  # noqa: E402

CHUNK_SIZE = 1024 * 1024
DAMPER_STATE = "nutation_msgs/msg/DamperState"
IMU = "sensor_msgs/msg/Imu"


def _store() -> SchemaStore:
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    install = REPO / "ros_ws" / "install" / "nutation_msgs"
    if install.is_dir():
        prefixes.append(install)
    return SchemaStore(
        prefixes=prefixes, package_paths={"nutation_msgs": REPO / "ros_ws/src/nutation_msgs"}
    )


def _payloads(store: SchemaStore, type_name: str, n: int) -> list[bytes]:
    ts = get_typestore(Stores.EMPTY)
    d = store.get(type_name)
    ts.register(get_types_from_msg(d.text, d.type_name))
    t = ts.types
    time_, header, vec, quat = (
        t["builtin_interfaces/msg/Time"],
        t["std_msgs/msg/Header"],
        t["geometry_msgs/msg/Vector3"],
        t["geometry_msgs/msg/Quaternion"],
    )
    rng = np.random.default_rng(1)
    out = []
    for i in range(n):
        h = header(stamp=time_(sec=i // 100, nanosec=(i % 100) * 10_000_000), frame_id="body")
        q, r = 0.01 * np.cos(0.1 * i), 0.01 * np.sin(0.1 * i)
        if type_name == IMU:
            msg = t[IMU](
                header=h,
                orientation=quat(x=0.0, y=0.0, z=float(np.sin(i * 1e-3)), w=1.0),
                orientation_covariance=np.zeros(9),
                angular_velocity=vec(x=3.0 + rng.normal(0, 1e-3), y=q, z=r),
                angular_velocity_covariance=np.full(9, 1e-6),
                linear_acceleration=vec(x=0.0, y=rng.normal(0, 1e-2), z=9.81),
                linear_acceleration_covariance=np.full(9, 1e-4),
            )
        else:
            msg = t[DAMPER_STATE](
                header=h,
                model=1,
                p=3.0,
                q=q,
                r=r,
                y=1e-3 * np.sin(0.3 * i),
                y_dot=1e-3 * np.cos(0.3 * i),
                orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                spin_axis=vec(x=1.0, y=0.0, z=0.0),
                nutation_angle=abs(q) + abs(r),
                spin_axis_offset=1e-4,
                energy=12.5 - 1e-6 * i,
                angular_momentum=4.2,
                angular_momentum_body=vec(x=4.2, y=q, z=r),
                external_torque=vec(x=0.0, y=0.0, z=0.0),
                contact=0,
                contact_count=0,
                status=0,
            )
        out.append(bytes(ts.serialize_cdr(msg, type_name)))
    return out


def _ours(path: Path, store: SchemaStore, type_name: str, payloads: list[bytes]) -> None:
    with BagWriter(path, schemas=store, chunk_size=CHUNK_SIZE, chunk_interval=1.0) as bag:
        bag.add_topic("/telemetry", type_name)
        write_run_info(bag, {"spin_rate": 3.0}, {"t_hat": 40.0})
        write = bag.write
        t0 = 1_700_000_000_000_000_000
        for i, data in enumerate(payloads):
            write("/telemetry", data, t0 + i * 10_000_000)


def _bare(path: Path, store: SchemaStore, type_name: str, payloads: list[bytes]) -> None:
    d = store.get(type_name)
    with path.open("wb") as f:
        w = Writer(f, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bench")
        schema = w.register_schema(type_name, "ros2msg", d.text.encode())
        channel = w.register_channel(
            "/telemetry",
            "cdr",
            schema,
            {"offered_qos_profiles": "", "topic_type_hash": d.type_hash},
        )
        add = w.add_message
        t0 = 1_700_000_000_000_000_000
        for i, data in enumerate(payloads):
            t = t0 + i * 10_000_000
            add(channel, log_time=t, data=data, publish_time=t)
        w.finish()


def _size(path: Path) -> int:
    return (
        sum(p.stat().st_size for p in path.rglob("*.mcap"))
        if path.is_dir()
        else (path.stat().st_size)
    )


def _best(repeat: int, run: Callable[[int], None]) -> float:
    best = float("inf")
    for k in range(repeat):
        start = time.perf_counter()
        run(k)
        best = min(best, time.perf_counter() - start)
    return best


def bench(n: int, repeat: int) -> dict[str, Any]:
    store = _store()
    results: dict[str, Any] = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    try:
        for label, type_name in (("DamperState", DAMPER_STATE), ("Imu", IMU)):
            payloads = _payloads(store, type_name, n)
            ours = _best(
                repeat,
                lambda k, tn=type_name, p=payloads, lb=label: _ours(
                    tmp / f"ours_{lb}_{k}", store, tn, p
                ),
            )
            bare = _best(
                repeat,
                lambda k, tn=type_name, p=payloads, lb=label: _bare(
                    tmp / f"bare_{lb}_{k}.mcap", store, tn, p
                ),
            )
            ours_bag, bare_file = tmp / f"ours_{label}_0", tmp / f"bare_{label}_0.mcap"

            def read_ours(_: int, bag: Path = ours_bag) -> None:
                with BagReader(bag) as reader:
                    for _m in reader.messages():
                        pass

            def read_bare(_: int, f: Path = bare_file) -> None:
                with f.open("rb") as stream:
                    for _m in make_reader(stream).iter_messages():
                        pass

            read_o, read_b = _best(repeat, read_ours), _best(repeat, read_bare)
            results[label] = {
                "messages": n,
                "cdr_bytes_per_message": sum(map(len, payloads)) / n,
                "write_ours_msgs_per_s": n / ours,
                "write_mcap_msgs_per_s": n / bare,
                "write_ratio_ours_over_mcap": bare / ours,
                "read_ours_msgs_per_s": n / read_o,
                "read_mcap_msgs_per_s": n / read_b,
                "read_ratio_ours_over_mcap": read_b / read_o,
                "disk_bytes_per_message_ours": _size(ours_bag) / n,
                "disk_bytes_per_message_mcap": _size(bare_file) / n,
            }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="20k messages, 1 repeat")
    parser.add_argument("--messages", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--out",
        type=Path,
        default=REPO / "out" / "benchmarks",
        help="directory for bag.json (or a .json file path)",
    )
    args = parser.parse_args(argv)
    if args.out.suffix != ".json":
        args.out = args.out / "bag.json"
    n, repeat = (20_000, 1) if args.quick else (args.messages, args.repeat)
    results = bench(n, repeat)
    doc = {
        "benchmark": "bag",
        "chunk_size": CHUNK_SIZE,
        "compression": "zstd level 3 (both)",
        "repeat": repeat,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    header = (
        f"{'message':<12}{'CDR B':>7}{'write ours':>12}{'write mcap':>12}{'ratio':>7}"
        f"{'read ours':>11}{'read mcap':>11}{'ratio':>7}{'disk B/msg':>12}{'mcap B/msg':>12}"
    )
    print(header)
    for label, r in results.items():
        print(
            f"{label:<12}{r['cdr_bytes_per_message']:>7.0f}"
            f"{r['write_ours_msgs_per_s']:>12.0f}{r['write_mcap_msgs_per_s']:>12.0f}"
            f"{r['write_ratio_ours_over_mcap']:>7.2f}"
            f"{r['read_ours_msgs_per_s']:>11.0f}{r['read_mcap_msgs_per_s']:>11.0f}"
            f"{r['read_ratio_ours_over_mcap']:>7.2f}"
            f"{r['disk_bytes_per_message_ours']:>12.1f}{r['disk_bytes_per_message_mcap']:>12.1f}"
        )
    print(f"(msgs/s; ratio > 1: ours faster; {n} messages, best of {repeat}; wrote {args.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
