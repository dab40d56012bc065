"""``nutation-sim bag``: describe and recover rosbag2 MCAP bags.

``bag info BAG [--json] [--verify] [--namespace NS]`` prints topics, counts,
duration, files and the stored run info; a damaged bag is described (``truncated``,
losses), not refused. Exit code 0 for a sound bag, 1 for a damaged one that was
described, 2 for an error (no bag, not MCAP, no such vehicle...).

A fleet's bag (one vehicle per namespace, see
:func:`nutation_sim.suite.telemetry.vehicle_namespaces`) is described whole with the
list of its vehicles; its run info is left out, since it holds whichever vehicle's
prediction the recorder received first. ``--namespace /sc2`` describes that vehicle:
its topics and counts, and its own parameters and prediction (its DecayPrediction).

``bag recover BAG [--json]`` rewrites the files a killed recorder left, keeping
the originals as ``*.orig``. Exit code 0 when the bag is readable afterwards.

``bag fix-schemas BAG [--out COPY] [--dry-run] [--json]`` rewrites a bag's legacy
schemas (``MSG: pkg/msg/Type`` sections, which Foxglove cannot decode) in rosbag2's
layout, in place (crash-safe) or into a copy, losing nothing.
Exit code 0 (also when there was nothing to rewrite).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from nutation_sim.bag import BagInfo, bag_info, recover_bag
from nutation_sim.bag.fix_schemas import FixReport, fix_bag_schemas

EXIT_OK = 0
EXIT_DAMAGED = 1


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "bag",
        help="describe or recover rosbag2 MCAP bags",
        description="Describe or recover rosbag2 MCAP bags (ours and any rosbag2 wrote).",
    )
    commands = parser.add_subparsers(dest="bag_command", metavar="BAG_COMMAND")
    parser.set_defaults(func=lambda args: _usage(parser))

    info = commands.add_parser("info", help="topics, counts, duration, files, run info")
    info.add_argument("bag", help="bag directory (or a single .mcap file)")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")
    info.add_argument(
        "--verify", action="store_true", help="decompress every chunk and check its CRC"
    )
    info.add_argument(
        "--namespace",
        metavar="NS",
        help="one vehicle of a fleet's bag, e.g. /sc2: its topics, counts and run",
    )
    info.set_defaults(func=cmd_info)

    recover = commands.add_parser("recover", help="rewrite a bag left by a killed recorder")
    recover.add_argument("bag", help="bag directory")
    recover.add_argument("--json", action="store_true", help="print the report as JSON")
    recover.set_defaults(func=cmd_recover)

    fix = commands.add_parser(
        "fix-schemas",
        help="rewrite legacy schemas (MSG: pkg/msg/Type) as rosbag2 writes them, for Foxglove",
        description="Rewrite the legacy ros2msg schemas of a bag (MSG: pkg/msg/Type sections) "
        "in rosbag2's layout, so that Foxglove and Lichtblick decode it. Messages, metadata "
        "records, attachments, channel metadata and metadata.yaml are kept.",
    )
    fix.add_argument("bag", help="bag directory (or a single .mcap file)")
    fix.add_argument(
        "--out", type=Path, help="write a fixed copy to this new path; the bag is left as it is"
    )
    fix.add_argument("--dry-run", action="store_true", help="say what would change, write nothing")
    fix.add_argument("--json", action="store_true", help="print the report as JSON")
    fix.set_defaults(func=cmd_fix_schemas)


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return 2


def _time(ns: int) -> str:
    stamp = datetime.fromtimestamp(ns / 1e9, tz=timezone.utc)
    return f"{stamp:%Y-%m-%d %H:%M:%S.%f} UTC ({ns} ns)"


def _size(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.1f} {unit}" if unit != "B" else f"{n} B"
        value /= 1024
    return f"{n} B"  # pragma: no cover


@dataclasses.dataclass(frozen=True)
class VehicleView:
    """Which vehicles a bag holds and which one ``bag info`` shows (None: the whole
    bag); the run info shown is that vehicle's (a fleet's bag: none without one)."""

    vehicles: list[str]
    namespace: str | None


def format_info(info: BagInfo, view: VehicleView | None = None) -> str:
    lines = [
        f"Bag:            {info.path}",
        f"State:          {'TRUNCATED' if info.truncated else 'damaged' if info.damaged else 'ok'}"
        + (f" ({info.bag_state})" if info.bag_state else ""),
        f"Storage:        mcap, chunks {', '.join(info.compression) or '-'}; "
        f"metadata from {info.metadata_source}"
        + (f" v{info.metadata_version}" if info.metadata_version is not None else ""),
        f"ROS distro:     {info.ros_distro or '-'}",
        f"Size:           {_size(info.size_bytes)} in {len(info.files)} file(s)",
    ]
    lines += _vehicle_lines(view)
    lines += [
        f"Messages:       {info.message_count}",
        f"Duration:       {info.duration:.9f} s",
    ]
    if info.message_count:
        lines.append(f"Start:          {_time(info.start_time_ns)}")
        lines.append(f"End:            {_time(info.end_time_ns)}")
    width = max([len(t.name) for t in info.topics] + [5])
    type_width = max([len(t.type) for t in info.topics] + [4])
    lines.append("Topics:")
    lines.append(f"  {'topic':<{width}}  {'type':<{type_width}}  {'count':>9}  qos")
    for t in info.topics:
        qos = ", ".join(f"{q.reliability}/{q.durability}" for q in t.offered_qos_profiles) or "-"
        lines.append(f"  {t.name:<{width}}  {t.type:<{type_width}}  {t.message_count:>9}  {qos}")
    lines.append("Files:")
    for f in info.files:
        flag = " TRUNCATED" if f.truncated else "" if f.has_summary else " (no summary)"
        lines.append(f"  {f.path}  {_size(f.size_bytes)}  {f.message_count} messages{flag}")
    if info.run_parameters is not None:
        lines.append("Run parameters: " + json.dumps(info.run_parameters, sort_keys=True))
    if info.run_prediction is not None:
        lines.append("Prediction:     " + json.dumps(info.run_prediction, sort_keys=True))
    for loss in info.losses:
        lines.append(f"Lost:           {loss}")
    for warning in info.warnings:
        lines.append(f"Warning:        {warning}")
    if info.damaged:
        lines.append(f"Run `nutation-sim bag recover {info.path}` to rewrite the damaged files.")
    return "\n".join(lines)


def _vehicle_lines(view: VehicleView | None) -> list[str]:
    if view is None or (view.namespace is None and len(view.vehicles) < 2):
        return []
    if view.namespace is None:
        return [
            f"Vehicles:       {len(view.vehicles)} ({', '.join(view.vehicles)}); each has its "
            "own run parameters: bag info --namespace NS shows one"
        ]
    return [
        f"Vehicle:        {view.namespace} of {', '.join(view.vehicles)} "
        "(its topics, counts and run; times and files are the whole bag's)"
    ]


def _select_vehicle(info: BagInfo, namespace: str | None) -> tuple[BagInfo, VehicleView]:
    """``info`` narrowed to the vehicle in ``namespace`` (a fleet's bag: with that
    vehicle's own run), or of the whole bag (a fleet's: without the run info, which
    is one unknown vehicle's). VehicleChoiceError for a namespace without a vehicle."""
    from nutation_sim.suite.telemetry import (
        VehicleChoiceError,
        normalise_namespace,
        read_stored_run,
        topic_namespace,
        vehicle_namespaces,
    )

    vehicles = vehicle_namespaces(info.topics)
    if namespace is None:
        if len(vehicles) > 1:
            info = dataclasses.replace(info, run_parameters=None, run_prediction=None)
        return info, VehicleView(vehicles, None)
    ns = normalise_namespace(namespace)
    if ns not in vehicles:
        raise VehicleChoiceError(
            f"bag {info.path} has no vehicle in namespace {ns}; it holds "
            + (", ".join(vehicles) if vehicles else "no vehicle telemetry")
        )
    topics = [t for t in info.topics if topic_namespace(t.name) == ns]
    info = dataclasses.replace(
        info, topics=topics, message_count=sum(t.message_count for t in topics)
    )
    if len(vehicles) > 1:
        run = read_stored_run(info.path, namespace=ns)
        info = dataclasses.replace(
            info,
            run_parameters=None if run is None else run.raw_parameters,
            run_prediction=None if run is None else run.prediction,
        )
    return info, VehicleView(vehicles, ns)


def cmd_info(args: argparse.Namespace) -> int:
    info = bag_info(args.bag, verify=args.verify)
    info, view = _select_vehicle(info, args.namespace)
    if args.json:
        out = info.to_dict()
        out["vehicles"] = view.vehicles
        out["namespace"] = view.namespace
        print(json.dumps(out, indent=2))
    else:
        print(format_info(info, view))
    return EXIT_DAMAGED if info.damaged else EXIT_OK


def cmd_recover(args: argparse.Namespace) -> int:
    report = recover_bag(args.bag)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(report.summary())
        for f in report.files:
            backup = f" (original kept as {f.backup})" if f.backup else ""
            print(f"  {f.path}: {f.status}, {f.messages} messages{backup}")
            for loss in f.losses:
                print(f"    lost {loss}")
        for warning in report.warnings:
            print(f"  warning: {warning}")
    return EXIT_OK


def format_fix_report(report: FixReport) -> str:
    lines = [report.summary()]
    for f in report.files:
        target = (
            f" -> {f.written_to}" if f.written_to is not None and f.written_to != f.path else ""
        )
        lines.append(
            f"  {f.path}{target}: {f.messages} messages, {f.metadata_records} metadata "
            f"records, {f.attachments} attachments kept"
        )
        for s in f.schemas:
            lines.append(f"    {s.type_name}: {s.action} ({s.old_bytes} -> {s.new_bytes} bytes)")
    return "\n".join(lines)


def cmd_fix_schemas(args: argparse.Namespace) -> int:
    report = fix_bag_schemas(args.bag, out=args.out, dry_run=args.dry_run)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(format_fix_report(report))
    return EXIT_OK
