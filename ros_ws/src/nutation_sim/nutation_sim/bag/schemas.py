"""ROS 2 message definitions for MCAP schemas, found without rclpy.

An MCAP ``ros2msg`` schema is a type's ``.msg`` text followed by the text of every
type it uses, each once, after a line of 80 ``=`` and a line ``MSG: pkg/msg/Type``
(foxglove/mcap, docs/specification/profiles/ros2.md). A decoder that misses one
dependency cannot decode the message at all, so the full closure is built here.

Definitions come from three sources, first match wins:

1. text supplied by the caller (:meth:`SchemaStore.add_msg`, :meth:`add_definition`),
   or taken from a bag being read (:meth:`SchemaStore.add_from_definitions`);
2. package directories given explicitly (``package_paths``: ``pkg -> dir`` holding
   ``msg/<Type>.msg``, e.g. a source checkout);
3. the ament index: ``<prefix>/share/<pkg>/msg/<Type>.msg`` for every prefix of
   ``AMENT_PREFIX_PATH``.

The RIHS01 type hash comes from ``share/<pkg>/msg/<Type>.json`` (``type_hashes``)
when the package installed one; otherwise it is computed from the definitions
with rosbags (the same algorithm as rosidl), and left empty if that fails.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from nutation_sim.bag.errors import BagUsageError, UnknownTypeError

__all__ = [
    "SEPARATOR",
    "MessageDefinition",
    "SchemaStore",
    "find_definition",
    "normalize_type_name",
    "split_definition",
]

#: The line between two sections of a ros2msg schema.
SEPARATOR = "=" * 80

_PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
        # ROS 1 spellings that ros2msg parsers still accept
        "time",
        "duration",
    }
)
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")
_FIELD_TYPE = re.compile(r"^([A-Za-z][A-Za-z0-9_/]*)")
_SECTION_SPLIT = re.compile(r"^={3,}[ \t]*$", re.MULTILINE)
_MSG_HEADER = re.compile(r"^MSG:[ \t]+(\S+)[ \t]*$", re.MULTILINE)


def normalize_type_name(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``; anything else is refused."""
    match = _TYPE_NAME.match(type_name.strip())
    if match is None:
        raise BagUsageError(
            f"{type_name!r} is not a ROS 2 message type name (expected pkg/msg/Type)"
        )
    return f"{match.group(1)}/msg/{match.group(2)}"


def _dependencies(type_name: str, body: str) -> list[str]:
    """Types a ``.msg`` body uses, in order of first use, normalised."""
    package = type_name.split("/", 1)[0]
    found: list[str] = []
    for raw in body.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        match = _FIELD_TYPE.match(line)
        if match is None:
            continue
        token = match.group(1)
        if token in _PRIMITIVES:
            continue
        if "/" not in token:
            # 'Header' alone is ROS 1 shorthand; ROS 2 requires std_msgs/Header but
            # accepting it costs nothing and matches what the parsers do.
            dep = "std_msgs/msg/Header" if token == "Header" else f"{package}/msg/{token}"
        else:
            try:
                dep = normalize_type_name(token)
            except BagUsageError:
                continue
        if dep not in found:
            found.append(dep)
    return found


def split_definition(type_name: str, text: str) -> dict[str, str]:
    """Split a full ros2msg schema into ``{type: body}``, main type first."""
    sections = _SECTION_SPLIT.split(text)
    bodies: dict[str, str] = {}
    main = normalize_type_name(type_name)
    for index, section in enumerate(sections):
        name = main
        header = _MSG_HEADER.search(section)
        if index > 0 or (header is not None and section[: header.start()].strip() == ""):
            if header is None:
                continue
            try:
                name = normalize_type_name(header.group(1))
            except BagUsageError:
                continue
            section = section[header.end() :]
        body = section.strip("\n")
        bodies.setdefault(name, body + "\n" if body else "")
    return bodies


@dataclass(frozen=True)
class MessageDefinition:
    """A type's complete schema as it goes into an MCAP Schema record."""

    type_name: str
    """``pkg/msg/Type``."""
    text: str
    """The ros2msg text, every dependency appended once."""
    type_hash: str = ""
    """``RIHS01_<hex>``, or empty when unknown."""
    encoding: str = "ros2msg"
    dependencies: tuple[str, ...] = ()
    """Every type appended to :attr:`text`, in order."""
    source: str = ""
    """Where the main type's text came from (a path, ``caller`` or ``bag``)."""


def _default_prefixes() -> list[Path]:
    return [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


class SchemaStore:
    """Finds ``.msg`` texts and builds complete, hashed definitions; caches both."""

    def __init__(
        self,
        *,
        prefixes: Sequence[Path | str] | None = None,
        package_paths: Mapping[str, Path | str] | None = None,
        compute_missing_hashes: bool = True,
    ) -> None:
        self._prefixes = (
            [Path(p) for p in prefixes] if prefixes is not None else _default_prefixes()
        )
        self._package_paths = {k: Path(v) for k, v in (package_paths or {}).items()}
        self._compute_hashes = compute_missing_hashes
        self._bodies: dict[str, tuple[str, str]] = {}  # type -> (body, source)
        self._hashes: dict[str, str] = {}
        self._cache: dict[str, MessageDefinition] = {}

    # ------------------------------------------------------------------ sources
    def add_msg(self, type_name: str, body: str, *, type_hash: str = "") -> None:
        """Supply one type's ``.msg`` text; its dependencies are looked up as usual."""
        name = normalize_type_name(type_name)
        self._bodies[name] = (body, "caller")
        if type_hash:
            self._hashes[name] = type_hash
        self._cache.clear()

    def add_definition(
        self, type_name: str, text: str, *, type_hash: str = "", source: str = "caller"
    ) -> None:
        """Supply a full ros2msg schema; every section becomes a known type.

        Sections already known keep their first text, so a bag's own definitions
        are not silently replaced by a newer installed package.
        """
        name = normalize_type_name(type_name)
        for dep, body in split_definition(name, text).items():
            if dep == name:
                self._bodies[dep] = (body, source)
            else:
                self._bodies.setdefault(dep, (body, source))
        if type_hash:
            self._hashes[name] = type_hash
        self._cache.clear()

    def add_from_definitions(self, definitions: Iterable[MessageDefinition]) -> None:
        """Take the definitions a bag carries (e.g. ``BagReader.definitions.values()``)."""
        for definition in definitions:
            if definition.encoding == "ros2msg":
                self.add_definition(
                    definition.type_name,
                    definition.text,
                    type_hash=definition.type_hash,
                    source="bag",
                )

    # ------------------------------------------------------------------ lookup
    def _candidates(self, name: str) -> list[Path]:
        package, _, short = name.split("/")
        paths = []
        if package in self._package_paths:
            paths.append(self._package_paths[package] / "msg" / f"{short}.msg")
        paths.extend(p / "share" / package / "msg" / f"{short}.msg" for p in self._prefixes)
        return paths

    def body(self, type_name: str) -> str:
        """The ``.msg`` text of one type (without its dependencies)."""
        return self._body(normalize_type_name(type_name))[0]

    def _body(self, name: str) -> tuple[str, str]:
        known = self._bodies.get(name)
        if known is not None:
            return known
        candidates = self._candidates(name)
        for path in candidates:
            try:
                text = path.read_text(encoding="utf-8")
            except FileNotFoundError:
                continue
            except (OSError, UnicodeDecodeError) as exc:
                raise UnknownTypeError(
                    f"cannot read the definition of {name} from {path}: {exc}", type_name=name
                ) from None
            self._bodies[name] = (text, str(path))
            return self._bodies[name]
        looked = ", ".join(str(p) for p in candidates) or "nowhere: AMENT_PREFIX_PATH is empty"
        raise UnknownTypeError(
            f"no message definition for {name}: not supplied by the caller or the bag, "
            f"and not found in {looked} (source the workspace that builds it, set "
            "AMENT_PREFIX_PATH, or pass schema=...)",
            type_name=name,
        )

    def __contains__(self, type_name: object) -> bool:
        if not isinstance(type_name, str):
            return False
        try:
            self.get(type_name)
        except (UnknownTypeError, BagUsageError):
            return False
        return True

    def get(self, type_name: str) -> MessageDefinition:
        """The complete definition of ``type_name`` (UnknownTypeError if any part is missing)."""
        name = normalize_type_name(type_name)
        cached = self._cache.get(name)
        if cached is not None:
            return cached
        body, source = self._body(name)
        order: list[str] = []
        parts = [body if body.endswith("\n") or not body else body + "\n"]

        def visit(parent: str, parent_body: str) -> None:
            for dep in _dependencies(parent, parent_body):
                if dep == name or dep in order:
                    continue
                try:
                    dep_body = self._body(dep)[0]
                except UnknownTypeError as exc:
                    raise UnknownTypeError(
                        f"{name} needs {dep} (used by {parent}), which cannot be found: {exc}",
                        type_name=dep,
                    ) from None
                order.append(dep)
                text = dep_body if dep_body.endswith("\n") or not dep_body else dep_body + "\n"
                parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text}")
                visit(dep, dep_body)

        visit(name, body)
        definition = MessageDefinition(
            type_name=name,
            text="".join(parts),
            type_hash=self._type_hash(name, source, order),
            dependencies=tuple(order),
            source=source,
        )
        self._cache[name] = definition
        return definition

    # ------------------------------------------------------------------ hashes
    def _type_hash(self, name: str, source: str, deps: list[str]) -> str:
        if name in self._hashes:
            return self._hashes[name]
        if source.endswith(".msg"):
            found = _hash_from_json(Path(source).with_suffix(".json"), name)
            if found:
                return found
        if self._compute_hashes:
            return self._compute_hash(name, deps)
        return ""

    def _compute_hash(self, name: str, deps: list[str]) -> str:
        try:
            from rosbags.typesys import Stores, get_types_from_msg, get_typestore
        except ImportError:  # pragma: no cover - rosbags is a declared dependency
            return ""
        try:
            store = get_typestore(Stores.EMPTY)
            types = {}
            for typ in [name, *deps]:
                types.update(get_types_from_msg(self._body(typ)[0], typ))
            store.register(types)
            digest: str = store.hash_rihs01(name)
        except Exception:  # a hash is optional; any failure means "unknown"
            return ""
        return digest


def _hash_from_json(path: Path, name: str) -> str:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    entries = data.get("type_hashes") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        return ""
    for entry in entries:
        if isinstance(entry, dict) and entry.get("type_name") == name:
            value = entry.get("hash_string")
            return value if isinstance(value, str) else ""
    return ""


_DEFAULT: SchemaStore | None = None


def find_definition(type_name: str, *, store: SchemaStore | None = None) -> MessageDefinition:
    """The complete definition of ``type_name`` from the ament index (a shared store)."""
    global _DEFAULT
    if store is None:
        if _DEFAULT is None:
            _DEFAULT = SchemaStore()
        store = _DEFAULT
    return store.get(type_name)
