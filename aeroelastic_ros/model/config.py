"""ROS 2 parameter YAML files (``/**: ros__parameters:``) read as data, with line numbers.

The wing parameters live in the ``/**`` section (every node sees them); node sections
(``simulator:``, ``pulse_injector:`` ...) hold node parameters and are checked by their node.
Errors name the file, the line and the offending key, before anything runs.
"""

from __future__ import annotations

import re

import yaml

from .params import RENAMED, SPECS, Wing, make_wing, renamed


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 9.77e6 as a float, as ROS 2's YAML parser does."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


class ConfigError(ValueError):
    """A config file that cannot be used; the message names file, line and key."""


def read_text(path: str) -> str:
    """The text of a params file; ConfigError in one line for a directory, a file that cannot
    be read, or one that is not UTF-8 (YAML 1.2 and rcl's parser read UTF-8): FILE:LINE and
    the column of the first bad byte."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a params file") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read: {e.strerror}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise ConfigError(
            f"{path}:{line}: not UTF-8 text (byte 0x{data[e.start]:02x} at column {col}): "
            "a params file must be UTF-8"
        ) from None


def _compose(path: str):
    text = read_text(path)
    try:
        root = yaml.compose(text, Loader=_Loader)
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        if isinstance(e, yaml.reader.ReaderError):  # a character YAML forbids (NUL, C0 codes)
            where = f":{text.count(chr(10), 0, e.position) + 1}"
            why = f"character #x{e.character:04x} is not allowed in YAML ({e.reason})"
        else:
            where, why = (f":{mark.line + 1}" if mark else ""), getattr(e, "problem", e)
        raise ConfigError(f"{path}{where}: broken YAML: {' '.join(str(why).split())}") from None
    return root, data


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
        root = yaml.compose(read_text(path), Loader=_Loader)
    except (ConfigError, yaml.YAMLError):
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
    "read_text",
    "read_sections",
    "param_lines",
    "wing_values",
    "load_wing",
    "parse_set",
]
