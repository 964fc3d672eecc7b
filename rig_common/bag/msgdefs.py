"""Message definitions from the installed ``.msg`` files, without a running ROS graph.

Three things a recorder needs for each message type, all taken from the files that the installed
ROS packages ship in ``share/<pkg>/msg/``:

* :func:`schema_text`: the ``ros2msg`` schema that rosbag2 (Jazzy) writes into an MCAP file: the
  type's ``.msg`` text, then every dependency, depth-first in sorted order and each once, as a line
  of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` text. The dependency scan is the
  one of rosbag2's ``LocalMessageDefinitionSource`` (same regular expression, same primitive list),
  so the text is byte for byte what ``ros2 bag record`` stores.
* :func:`type_hash`: the ``RIHS01_...`` type description hash from ``share/<pkg>/msg/<Type>.json``.
* :func:`typestore`: a ``rosbags`` typestore whose types are built from these same ``.msg`` files
  (so serialization matches what is installed), with :func:`serialize`, :func:`deserialize`,
  :func:`message_class` and :func:`new_message` on top.

Definition files are looked for under, in this order: each ``$AMENT_PREFIX_PATH`` entry,
``sys.prefix``, and the install prefix of an importable ``rclpy`` or of the package's own Python
module. Nothing here imports rclpy.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
import threading
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "DefinitionNotFoundError",
    "definition_path",
    "deserialize",
    "message_class",
    "new_message",
    "normalize_msgtype",
    "schema_text",
    "search_prefixes",
    "serialize",
    "type_hash",
    "typestore",
]

#: The delimiter line rosbag2 puts before each dependency (exactly 80 ``=``).
DELIMITER = "=" * 80

# rosbag2_cpp/message_definitions/local_message_definition_source.cpp (Jazzy): field types are
# matched at the start of the text or after a newline, optional array suffix, then whitespace.
_MSG_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
# rosbag2's list, plus ``wstring`` (rosbag2 would look for ``pkg/wstring``, fail and fall back to
# IDL; no installed Jazzy message uses it).
_PRIMITIVE_TYPES = frozenset(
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
    }
)
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_RE = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")
_MAX_DEPTH = 50  # ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH


class DefinitionNotFoundError(LookupError):
    """No definition file for a message type was found under any search prefix."""


def _split(msgtype: str) -> tuple[str, str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``(pkg, namespace, Type)``."""
    match = _TYPE_RE.match(msgtype)
    if match is None:
        msg = f"invalid message type name {msgtype!r} (expected 'pkg/msg/Type' or 'pkg/Type')"
        raise ValueError(msg)
    pkg, namespace, name = match.groups()
    return pkg, namespace or "msg", name


@lru_cache(maxsize=1024)
def normalize_msgtype(msgtype: str) -> str:
    """``'std_msgs/Header'`` -> ``'std_msgs/msg/Header'``; full names are returned unchanged."""
    pkg, namespace, name = _split(msgtype)
    return f"{pkg}/{namespace}/{name}"


def _prefix_of_module(module: str) -> list[Path]:
    """Install prefixes implied by where an importable Python package lives (not imported)."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return []
    if spec is None:
        return []
    locations = list(spec.submodule_search_locations or [])
    if spec.origin and spec.origin not in {"built-in", "frozen"}:
        locations.append(spec.origin)
    prefixes = []
    for location in locations:
        for parent in Path(location).resolve().parents:
            if parent.name in {"site-packages", "dist-packages"}:
                # <prefix>/lib/pythonX.Y/site-packages
                prefixes.append(parent.parent.parent.parent)
                break
    return prefixes


def search_prefixes(package: str | None = None) -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/...``, in order, without duplicates.

    Args:
        package: also consider the prefix of this package's Python module (a ROS message package
            installs one, e.g. ``sensor_msgs``).
    """
    candidates = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates.append(Path(sys.prefix))
    candidates += _prefix_of_module("rclpy")
    if package:
        candidates += _prefix_of_module(package)
    unique: list[Path] = []
    for candidate in candidates:
        if candidate not in unique:
            unique.append(candidate)
    return unique


@lru_cache(maxsize=4096)
def _find(pkg: str, namespace: str, name: str, ext: str, prefixes: tuple[Path, ...]) -> Path | None:
    for prefix in prefixes:
        path = prefix / "share" / pkg / namespace / f"{name}{ext}"
        if path.is_file():
            return path
    return None


def definition_path(msgtype: str, ext: str = ".msg") -> Path:
    """Path of the installed definition file (``.msg``, ``.json``, ``.idl``) of ``msgtype``.

    Raises:
        DefinitionNotFoundError: no prefix has it; the message lists the prefixes searched.
    """
    pkg, namespace, name = _split(msgtype)
    prefixes = tuple(search_prefixes(pkg))
    path = _find(pkg, namespace, name, ext, prefixes)
    if path is None:
        searched = ", ".join(str(p) for p in prefixes)
        msg = (
            f"no {ext} definition for {msgtype!r}: looked for share/{pkg}/{namespace}/{name}{ext} "
            f"under {searched} (set AMENT_PREFIX_PATH to the install prefix that has it)"
        )
        raise DefinitionNotFoundError(msg)
    return path


@lru_cache(maxsize=1024)
def _msg_text(msgtype: str, prefixes: tuple[Path, ...]) -> str:
    del prefixes  # part of the cache key only: a changed search path reloads
    return definition_path(msgtype).read_bytes().decode("utf-8")


def _load(msgtype: str) -> str:
    return _msg_text(msgtype, tuple(search_prefixes(_split(msgtype)[0])))


def _exists(msgtype: str) -> bool:
    try:
        definition_path(msgtype)
    except DefinitionNotFoundError:
        return False
    return True


def _dependencies(text: str, package: str) -> list[str]:
    """Field types of a ``.msg`` text that are not primitives, as rosbag2 finds them, sorted.

    Bare names are relative to ``package``; a bare ``Header`` that the package does not define
    means ``std_msgs/Header`` (where rosbag2 would fail and fall back to IDL).
    """
    deps: set[str] = set()
    for match in _MSG_FIELD_TYPE_RE.finditer(text):
        typ = match.group(1)
        if typ in _PRIMITIVE_TYPES:
            continue
        if "/" in typ:
            deps.add(typ)
        elif typ == "Header" and not _exists(f"{package}/Header"):
            deps.add("std_msgs/Header")
        else:
            deps.add(f"{package}/{typ}")
    return sorted(deps)


def schema_text(msgtype: str) -> str:
    """The complete ``ros2msg`` definition of ``msgtype`` exactly as rosbag2 in Jazzy writes it.

    Args:
        msgtype: ``'pkg/msg/Type'`` (or ``'pkg/Type'``).

    Returns:
        The type's ``.msg`` text followed, for each dependency (depth-first, sorted, each once), by
        ``'\\n' + '=' * 80 + '\\nMSG: pkg/Type\\n' + text``.

    Raises:
        DefinitionNotFoundError: a ``.msg`` file of the type or of a dependency is missing.
    """
    seen: set[str] = set()

    def append(current: str, depth: int) -> str:
        if depth <= 0:
            msg = f"reached max recursion depth resolving definition of {msgtype!r}"
            raise RecursionError(msg)
        text = _load(current)
        parts = [text]
        for dep in _dependencies(text, _split(current)[0]):
            if dep not in seen:
                seen.add(dep)
                parts += ["\n", DELIMITER, "\nMSG: ", dep, "\n", append(dep, depth - 1)]
        return "".join(parts)

    return append(msgtype, _MAX_DEPTH)


def type_hash(msgtype: str) -> str:
    """The ``RIHS01_...`` hash of ``msgtype`` from its installed ``.json`` type description.

    Raises:
        DefinitionNotFoundError: no ``.json`` file, or it holds no hash.
    """
    path = definition_path(msgtype, ".json")
    full = normalize_msgtype(msgtype)
    hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
    for entry in hashes:
        if entry.get("type_name") == full and entry.get("hash_string"):
            return str(entry["hash_string"])
    if hashes and hashes[0].get("hash_string"):
        return str(hashes[0]["hash_string"])
    msg = f"{path} has no type_hashes[].hash_string for {full!r}"
    raise DefinitionNotFoundError(msg)


# --- typestore ----------------------------------------------------------------------------------

_STORE_LOCK = threading.RLock()
_STORE: Typestore | None = None


class _AutoRegistering(dict):  # type: ignore[type-arg]
    """``store.types`` / ``store.fielddefs``: a missing type is registered from its ``.msg``."""

    def __missing__(self, key: str) -> Any:
        try:
            full = normalize_msgtype(key)
        except (TypeError, ValueError):
            raise KeyError(key) from None
        try:
            _register(full)
        except DefinitionNotFoundError as exc:
            raise KeyError(f"{key}: {exc}") from None
        if not dict.__contains__(self, full):
            raise KeyError(key)
        return dict.__getitem__(self, full)


def _register(full: str) -> None:
    store = typestore()
    with _STORE_LOCK:
        if not dict.__contains__(store.fielddefs, full):
            store.register(get_types_from_msg(schema_text(full), full))


def typestore(*msgtypes: str) -> Typestore:
    """The shared rosbags typestore, with ``msgtypes`` (and their dependencies) registered.

    Types come from :func:`schema_text`, i.e. from the installed ``.msg`` files, never from
    rosbags' built-in snapshot of a distribution. Any other installed type is registered on first
    use, so ``typestore().types['pkg/msg/Type']`` and ``typestore().deserialize_cdr(data,
    'pkg/msg/Type')`` work for every installed type.
    """
    global _STORE  # one store per process, created on first use
    with _STORE_LOCK:
        if _STORE is None:
            store = get_typestore(Stores.EMPTY)
            store.types = _AutoRegistering(store.types)
            store.fielddefs = _AutoRegistering(store.fielddefs)
            _STORE = store
    for msgtype in msgtypes:
        _register(normalize_msgtype(msgtype))
    return _STORE


def message_class(msgtype: str) -> type:
    """The rosbags dataclass of ``msgtype`` (all fields are required keyword arguments)."""
    return typestore().types[normalize_msgtype(msgtype)]


def serialize(msg: object, msgtype: str | None = None) -> bytes:
    """Exact little-endian CDR bytes of ``msg`` (with the 4-byte encapsulation header).

    Args:
        msg: a rosbags message object (see :func:`new_message`).
        msgtype: its type; defaults to ``msg.__msgtype__``.
    """
    full = normalize_msgtype(msgtype or msg.__msgtype__)  # type: ignore[attr-defined]
    return bytes(typestore().serialize_cdr(msg, full))


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """Decode CDR bytes of ``msgtype`` into a rosbags message object."""
    return typestore().deserialize_cdr(data, normalize_msgtype(msgtype))


def _ndtype(typ: str) -> np.dtype:
    return np.dtype({"bool": "bool_", "char": "uint8"}.get(typ, typ))


def _default(desc: tuple[Any, Any]) -> Any:
    """Default value (zero, empty, nested defaults) for a rosbags field description."""
    node, detail = desc
    if node == Nodetype.BASE:
        typ = detail[0]
        if typ in {"string", "wstring"}:
            return ""
        if typ == "bool":
            return False
        return 0.0 if typ.startswith("float") else 0
    if node == Nodetype.NAME:
        return new_message(detail)
    sub, length = detail
    if sub[0] == Nodetype.BASE and sub[1][0] not in {"string", "wstring"}:
        return np.zeros(length if node == Nodetype.ARRAY else 0, dtype=_ndtype(sub[1][0]))
    return [_default(sub) for _ in range(length if node == Nodetype.ARRAY else 0)]


def _coerce(desc: tuple[Any, Any], value: Any) -> Any:
    """Lists given for numeric array fields become numpy arrays of the field's dtype."""
    node, detail = desc
    if node in {Nodetype.ARRAY, Nodetype.SEQUENCE}:
        sub = detail[0]
        if sub[0] == Nodetype.BASE and sub[1][0] not in {"string", "wstring"}:
            return np.asarray(value, dtype=_ndtype(sub[1][0]))
    return value


def new_message(msgtype: str, **fields: Any) -> Any:
    """A message object of ``msgtype`` with the given fields and defaults for the rest.

    Defaults are zero, ``False``, ``''``, empty sequences, zero-filled fixed arrays and nested
    default messages. Numeric array fields accept lists (converted to numpy arrays).

    Raises:
        TypeError: a keyword is not a field of ``msgtype``.
    """
    full = normalize_msgtype(msgtype)
    store = typestore(full)
    _, fielddescs = store.fielddefs[full]
    known = {name for name, _ in fielddescs}
    if unknown := set(fields) - known:
        msg = f"{full} has no field(s) {sorted(unknown)}; fields are {sorted(known)}"
        raise TypeError(msg)
    values = {
        name: _coerce(desc, fields[name]) if name in fields else _default(desc)
        for name, desc in fielddescs
    }
    return store.types[full](**values)
