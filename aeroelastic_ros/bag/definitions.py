"""Message definitions and type hashes read from installed interface packages, as rosbag2 does.

The full text follows rosbag2_cpp's ``local_message_definition_source.cpp`` (jazzy): the root
``.msg`` verbatim, then each dependency, depth-first in sorted order, each once, as
``"\\n" + "=" * 80 + "\\nMSG: " + name_as_written + "\\n" + text``. The work is done on bytes so
``\\s`` means what it means to ``std::regex`` on a ``std::string``.
"""

import importlib
import json
import os
import re
import sys
from functools import cache

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

SEPARATOR = b"=" * 80
# rosbag2_cpp: PACKAGE_TYPENAME_REGEX and MSG_FIELD_TYPE_REGEX.
_TYPENAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
_FIELD_TYPE = re.compile(rb"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVE_TYPES = frozenset(
    b"bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64"
    b" string".split()
)


class DefinitionError(LookupError):
    """A type name is malformed or its definition is not installed."""


def split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``(pkg, Type)``."""
    match = _TYPENAME.match(type_name)
    if not match:
        raise DefinitionError(f"not a message type name: {type_name!r}")
    return match.group(1), match.group(2)


def schema_name(type_name: str) -> str:
    """The canonical ``pkg/msg/Type`` spelling rosbag2 uses as MCAP schema name."""
    package, name = split_type(type_name)
    return f"{package}/msg/{name}"


def share_directory(package: str) -> str:
    """``share/<package>`` via ament_index, falling back to this interpreter's prefix."""
    try:
        return get_package_share_directory(package)
    except (PackageNotFoundError, ValueError, KeyError):
        fallback = os.path.join(sys.prefix, "share", package)
        if os.path.isdir(fallback):
            return fallback
        raise DefinitionError(f"interface package {package!r} is not installed") from None


@cache
def msg_text(type_name: str) -> bytes:
    """The installed ``.msg`` file of ``type_name``, byte for byte."""
    package, name = split_type(type_name)
    path = os.path.join(share_directory(package), "msg", name + ".msg")
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError:
        raise DefinitionError(f"no .msg definition for {type_name!r} at {path}") from None


def dependencies(text: bytes, package: str) -> list[bytes]:
    """Sorted non-primitive field types of a ``.msg`` text, bare names prefixed with package."""
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if b"/" in field_type else package.encode() + b"/" + field_type)
    return sorted(found)


@cache
def full_text(type_name: str) -> bytes:
    """The ``ros2msg`` definition rosbag2 stores for ``type_name`` (root first, then deps)."""
    seen: set[bytes] = set()

    def append_recursive(name: str, depth: int) -> bytes:
        if depth <= 0:
            raise DefinitionError(f"recursion too deep resolving {type_name!r}")
        text = msg_text(name)
        result = text
        for dep in dependencies(text, split_type(name)[0]):
            if dep in seen:
                continue
            seen.add(dep)
            result += b"\n" + SEPARATOR + b"\nMSG: " + dep + b"\n"
            result += append_recursive(dep.decode(), depth - 1)
        return result

    return append_recursive(type_name, 50)


@cache
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` hash of ``type_name`` from ``share/<pkg>/msg/<Type>.json``."""
    package, name = split_type(type_name)
    path = os.path.join(share_directory(package), "msg", name + ".json")
    try:
        with open(path, encoding="utf-8") as f:
            hashes = json.load(f)["type_hashes"]
    except (OSError, ValueError, KeyError):
        raise DefinitionError(f"no type description for {type_name!r} at {path}") from None
    wanted = schema_name(type_name)
    for entry in hashes:
        if entry.get("type_name") == wanted:
            return entry["hash_string"]
    raise DefinitionError(f"{path} has no hash for {wanted}")


def message_class(type_name: str):
    """The generated Python class of ``type_name`` (``pkg.msg.Type``)."""
    package, name = split_type(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        raise DefinitionError(f"no Python message class for {type_name!r}") from None
