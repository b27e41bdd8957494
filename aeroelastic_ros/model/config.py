"""ROS 2 parameter YAML files (``/**: ros__parameters:``) read as data, with line numbers.

The wing parameters live in the ``/**`` section (every node sees them); node sections
(``simulator:``, ``pulse_injector:`` ...) hold node parameters and are checked by their node.
Errors name the file, the line and the offending key, before anything runs.
"""

from __future__ import annotations

import os
import re
import stat

import yaml

from .params import RENAMED, SPECS, Wing, make_wing, renamed

MAX_FILE_BYTES = 128 * 1024  # a params file at most (config/default.yaml: 2.5 KB)
MAX_DEPTH = 32  # mappings and sequences nested at most (a params file needs 4-5)

# libyaml's parser (rcl's own) when PyYAML has it: a 128 KiB file in 0.1-0.3 s where the pure
# Python one takes 2 s, and a nesting limit of its own (1000) instead of Python's recursion.
_Base = yaml.CSafeLoader if getattr(yaml, "__with_libyaml__", False) else yaml.SafeLoader


class _Loader(_Base):
    """SafeLoader (its constructor: plain data only) that also reads 9.77e6 as a float, as ROS
    2's YAML parser does."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


class ConfigError(ValueError):
    """A config file that cannot be used; the message names file, line and key."""


_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))  # fmt: skip


def read_bytes(path: str, limit: int = MAX_FILE_BYTES, what: str = "params file") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, else ConfigError in one line,
    at once: a FIFO is opened without blocking and refused, ``/dev/zero`` or ``/dev/urandom``
    (also through a link) are refused as devices, never read; a larger file is not read."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a {what}") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{path}: is a directory, not a {what}")
        if not stat.S_ISREG(st.st_mode):
            kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a regular file")
            raise ConfigError(f"{path}: is {kind}, not a regular file: a {what} must be one")
        if st.st_size > limit:
            raise ConfigError(f"{path}: {st.st_size} bytes, larger than the {limit} a {what} "
                              "may have")  # fmt: skip
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb") as f:
            fd = -1
            data = f.read(limit + 1)
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > limit:  # (it grew while read)
        raise ConfigError(f"{path}: larger than the {limit} bytes a {what} may have")
    return data


def read_text(path: str) -> str:
    """The text of a params file (:func:`read_bytes`); ConfigError in one line for a directory,
    a file that is not regular or too large, one that cannot be read, or one that is not UTF-8
    (YAML 1.2 and rcl's parser read UTF-8): FILE:LINE and the column of the first bad byte."""
    data = read_bytes(path)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise ConfigError(
            f"{path}:{line}: not UTF-8 text (byte 0x{data[e.start]:02x} at column {col}): "
            "a params file must be UTF-8"
        ) from None


def _shape(path: str, root) -> None:
    """ConfigError for an alias (``*name``: rcl refuses them, and a 'billion laughs' of nested
    aliases expands without bound in whatever walks the tree) or nesting deeper than
    :data:`MAX_DEPTH`. Iterative: a deep file never reaches Python's recursion limit."""
    seen, stack = set(), [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if id(node) in seen:
            line = node.start_mark.line + 1
            raise ConfigError(f"{path}:{line}: a YAML alias of this node: aliases (*name) are "
                              "not allowed in a params file")  # fmt: skip
        seen.add(id(node))
        if isinstance(node, yaml.CollectionNode):
            if depth > MAX_DEPTH:
                raise ConfigError(f"{path}:{node.start_mark.line + 1}: nested deeper than "
                                  f"{MAX_DEPTH} levels: not a params file")  # fmt: skip
            kids = [x for kv in node.value for x in kv] if isinstance(node, yaml.MappingNode) \
                else node.value  # fmt: skip
            stack.extend((k, depth + 1) for k in kids)


def _broken(path: str, text: str, e: Exception) -> ConfigError:
    mark = getattr(e, "problem_mark", None)
    if isinstance(e, yaml.reader.ReaderError):  # a character YAML forbids (NUL, C0 codes)
        pos = getattr(e, "position", None)
        where = f":{text.count(chr(10), 0, pos) + 1}" if isinstance(pos, int) else ""
        why = f"character #x{e.character:04x} is not allowed in YAML ({e.reason})"
    elif isinstance(e, RecursionError):  # (the pure-Python parser only; depth is bounded)
        where, why = "", "nested too deeply"
    else:
        where, why = (f":{mark.line + 1}" if mark else ""), getattr(e, "problem", e)
    return ConfigError(f"{path}{where}: broken YAML: {' '.join(str(why).split())}")


def _compose(path: str):
    """(the node tree, the data) of a params file, or ConfigError in one line: read by
    :func:`read_text`, parsed once, refused for aliases and deep nesting before anything is
    built from it."""
    text = read_text(path)
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        if root is not None:
            _shape(path, root)
        data = loader.construct_document(root) if root is not None else None
    except (yaml.YAMLError, RecursionError) as e:
        raise _broken(path, text, e) from None
    finally:
        loader.dispose()
    return root, data


def load_yaml(path: str):
    """The data of a YAML file read as a params file is (:func:`_compose`: a regular UTF-8 file
    of at most :data:`MAX_FILE_BYTES`, no aliases, bounded nesting, plain data only), or
    ConfigError in one line. For the package's other YAML inputs (campaign files)."""
    return _compose(path)[1]


def check_file(path: str) -> bool:
    """ConfigError in one line unless ``path`` is a params file that can be read and parsed
    (regular, small, UTF-8, YAML, no alias, bounded nesting), before rcl sees it: rcl's own
    refusals take two lines and do not say why. False for a file with no parameters."""
    root, data = _compose(path)
    return not (data is None or data == {})


def _lines(node) -> dict:
    """{key: line} for a mapping node."""
    if not isinstance(node, yaml.MappingNode):
        return {}
    return {k.value: k.start_mark.line + 1 for k, _ in node.value}


def _child(node, key):
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if k.value == key:
                return v
    return None


def read_sections(path: str) -> tuple[dict, dict]:
    """{section: {param: value}} and {section: {param: line}} of a ROS 2 params file."""
    root, data = _compose(path)
    if data is None or data == {}:  # rcl takes an empty file for no parameters; we need a wing
        raise ConfigError(
            f"{path}: empty params file (no parameters): the wing goes in a "
            "'/**: ros__parameters:' section"
        )
    if not isinstance(data, dict):
        raise ConfigError(f"{path}:1: expected a mapping of node names to 'ros__parameters'")
    sections, lines = {}, {}
    top = _lines(root)
    for name, body in data.items():
        if not isinstance(body, dict) or set(body) != {"ros__parameters"}:
            raise ConfigError(
                f"{path}:{top.get(name, 1)}: section '{name}' must hold exactly 'ros__parameters'"
            )
        params = body["ros__parameters"]
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(f"{path}:{top.get(name, 1)}: '{name}.ros__parameters' is no mapping")
        sections[name] = params
        lines[name] = _lines(_child(_child(root, name), "ros__parameters"))
    return sections, lines


def param_lines(path: str) -> dict[str, dict[str, int]]:
    """{section: {param: line}} of a params file read as rcl reads it: a section is the path of
    mapping keys down to ``ros__parameters`` ('/ns/node', '/**'; a leading '/' added), a param
    the dotted path below it. Lenient: {} for a file that cannot be read or parsed."""
    try:
        root, _ = _compose(path)
    except ConfigError:
        return {}
    out: dict[str, dict[str, int]] = {}

    def params(node, prefix, into):
        for k, v in node.value if isinstance(node, yaml.MappingNode) else ():
            name = f"{prefix}{k.value}"
            into.setdefault(name, k.start_mark.line + 1)
            params(v, name + ".", into)

    def sections(node, path):
        for k, v in node.value if isinstance(node, yaml.MappingNode) else ():
            if k.value == "ros__parameters":
                params(v, "", out.setdefault("/" + "/".join(path).lstrip("/"), {}))
            else:
                sections(v, [*path, str(k.value)])

    sections(root, [])
    return out


def wing_values(path: str) -> tuple[dict, dict]:
    """The wing parameters of a file (its ``/**`` section) and their line numbers."""
    sections, lines = read_sections(path)
    if "/**" not in sections:
        raise ConfigError(f"{path}:1: no '/**: ros__parameters:' section with the wing parameters")
    return sections["/**"], lines["/**"]


def load_wing(path: str, overrides: dict | None = None) -> Wing:
    """The validated wing of a config file, with optional overrides (e.g. ``--set``)."""
    values, lines = wing_values(path)
    for key in values:
        if key in RENAMED:
            raise ConfigError(f"{path}:{lines.get(key, 1)}: {renamed(key)}")
        if key not in SPECS:
            raise ConfigError(
                f"{path}:{lines.get(key, 1)}: unknown parameter '{key}' in '/**' "
                f"(wing parameters only; node parameters go in their node's section)"
            )
    merged = {**values, **(overrides or {})}
    try:
        return make_wing(merged)
    except ValueError as e:
        msg = str(e)
        for key, line in lines.items():
            if f"'{key}'" in msg and key not in (overrides or {}):
                raise ConfigError(f"{path}:{line}: {msg}") from None
        raise ConfigError(f"{path}: {msg}") from None


def parse_set(items) -> dict:
    """``NAME=VALUE`` strings to a dict, VALUE read as YAML scalar (numbers, words)."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise ValueError(f"--set '{item}': expected NAME=VALUE")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = yaml.load(v, Loader=_Loader)
        except yaml.YAMLError:
            raise ValueError(f"--set '{item}': value is not a scalar") from None
    return out


__all__ = [
    "ConfigError",
    "read_bytes",
    "read_text",
    "load_yaml",
    "check_file",
    "read_sections",
    "param_lines",
    "wing_values",
    "load_wing",
    "parse_set",
]
