"""ROS 2 message definitions for MCAP schemas, found without rclpy, written as rosbag2 does.

An MCAP ``ros2msg`` schema is a type's ``.msg`` text followed by the text of every
type it uses, each once (rosbag2, docs/message_definition_encoding.md; foxglove/mcap,
docs/specification/profiles/ros2.md). The layout here is the one rosbag2 itself
writes since 0.21 (rosbag2_cpp's LocalMessageDefinitionSource, used by ``ros2 bag
record`` with the MCAP plugin), so that every decoder that reads rosbag2's bags
reads ours:

- the main type's ``.msg`` file, byte for byte;
- then, depth first, for each type a text uses, in sorted order of the names
  (``pkg/Type``, the spelling of the ``.msg`` field; a type named without package
  is in the package of the text that uses it) and only the first time it is met:
  a newline, a line of 80 ``=``, a line ``MSG: pkg/Type`` (no ``msg/``: Foxglove's
  parser matches these names against the field types and finds nothing for
  ``pkg/msg/Type``), and that type's ``.msg`` file byte for byte, followed by the
  types it uses in turn.

Types a text uses are the first words of its field and constant lines (comments and
bounded strings are not), primitives left out. Two leniencies that rosbag2 has not
and that change nothing for a valid ``.msg``: ``Header`` alone means
``std_msgs/Header`` (ROS 1 shorthand), and ``wstring`` is a primitive.

Bags in the legacy layout (``MSG: pkg/msg/Type``, no blank line, order of first
use) read too: :func:`split_definition` takes either form;
``nutation-sim bag fix-schemas`` rewrites them (:mod:`nutation_sim.bag.fix_schemas`).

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
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from nutation_sim.bag.errors import BagUsageError, UnknownTypeError

__all__ = [
    "SEPARATOR",
    "MessageDefinition",
    "SchemaStore",
    "compose_definition",
    "find_definition",
    "message_dependencies",
    "normalize_type_name",
    "short_type_name",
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


def short_type_name(type_name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``pkg/Type``, the form of a schema's ``MSG:`` lines."""
    package, _, short = normalize_type_name(type_name).split("/")
    return f"{package}/{short}"


_FIELD_TOKEN = re.compile(r"^[A-Za-z0-9_/]+$")


def message_dependencies(type_name: str, body: str) -> list[str]:
    """Types a ``.msg`` text uses, normalised (``pkg/msg/Type``), sorted as rosbag2 sorts.

    rosbag2 keeps the names in a sorted set of ``pkg/Type`` strings; sorting the
    ``pkg/Type`` spelling here gives the same order.
    """
    package = normalize_type_name(type_name).split("/", 1)[0]
    found: set[str] = set()
    for raw in body.splitlines():
        words = raw.split(None, 1)
        if len(words) < 2:
            continue  # blank, or not a field/constant line
        token = words[0].split("[", 1)[0] if words[0].endswith("]") else words[0]
        if not _FIELD_TOKEN.match(token) or token in _PRIMITIVES:
            continue  # a comment ('#...'), a bounded string ('string<=8') or a primitive
        if "/" not in token:
            token = "std_msgs/Header" if token == "Header" else f"{package}/{token}"
        try:
            found.add(short_type_name(token))
        except BagUsageError:
            continue
    return [normalize_type_name(name) for name in sorted(found)]


def compose_definition(
    type_name: str, body_of: Callable[[str, str], str]
) -> tuple[str, tuple[str, ...]]:
    """The rosbag2 ``ros2msg`` text of ``type_name`` and the types it appends, in order.

    ``body_of(type, used_by)`` returns a type's ``.msg`` text (``type`` normalised,
    ``used_by`` the type whose text names it) and raises to stop.
    """
    root = normalize_type_name(type_name)
    seen = {root}
    order: list[str] = []

    def append(name: str, body: str) -> str:
        parts = [body]
        for dep in message_dependencies(name, body):
            if dep in seen:
                continue
            seen.add(dep)
            order.append(dep)
            dep_body = body_of(dep, name)
            parts.append(f"\n{SEPARATOR}\nMSG: {short_type_name(dep)}\n")
            parts.append(append(dep, dep_body))
        return "".join(parts)

    text = append(root, body_of(root, ""))
    return text, tuple(order)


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
    """The ros2msg text as rosbag2 writes it, every dependency appended once."""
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

        def body_of(dep: str, used_by: str) -> str:
            if dep == name:
                return body
            try:
                return self._body(dep)[0]
            except UnknownTypeError as exc:
                raise UnknownTypeError(
                    f"{name} needs {dep} (used by {used_by}), which cannot be found: {exc}",
                    type_name=dep,
                ) from None

        text, order = compose_definition(name, body_of)
        definition = MessageDefinition(
            type_name=name,
            text=text,
            type_hash=self._type_hash(name, source, list(order)),
            dependencies=order,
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
