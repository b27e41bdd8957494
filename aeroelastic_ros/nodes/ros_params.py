"""ROS 2 parameters declared from a table of :class:`~aeroelastic_ros.model.params.Spec`.

Every parameter gets a ``ParameterDescriptor`` (description with unit, the allowed range as
``FloatingPointRange`` / ``IntegerRange`` and as text, read_only unless listed as dynamic).
The wing's form (section or dimensional) follows the start-up overrides (``--params-file``,
``-p``): only the keys of that form are declared. Values are validated by the model first, so a
bad file fails with the model's one-line reason before anything is declared.

Spec kinds: the model's ``float``, ``int``, ``choice``, ``lift_slope``, plus ``bool``, ``str``,
``str_array`` and ``float_array`` (each element within [lo, hi]) for node parameters.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)

from ..model.params import SPECS, Spec, Wing, make_wing

WING_DYNAMIC = ("speed", "speed_m_s", "sweep_deg")
"""Wing parameters that may change at run time; the rest are structure and geometry."""


def check(spec: Spec, value: Any) -> Any:
    """The value in canonical type, or ValueError with the one-line reason."""
    if spec.kind == "str":
        if not isinstance(value, str):
            raise ValueError(f"parameter '{spec.name}' = {value!r} is invalid: expected a string")
        return value
    if spec.kind in ("str_array", "float_array") and value is None:
        return []  # an empty YAML list reaches rclpy without a type
    if spec.kind == "str_array":
        if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
            raise ValueError(
                f"parameter '{spec.name}' = {value!r} is invalid: expected a list of strings"
            )
        return list(value)
    if spec.kind == "float_array":
        if not isinstance(value, list | tuple | array):  # rclpy: array('d') at run time
            raise ValueError(
                f"parameter '{spec.name}' = {value!r} is invalid: expected a list of numbers"
            )
        one = Spec(f"{spec.name}[i]", "float", spec.description, spec.unit, spec.lo, spec.hi,
                   spec.lo_open, spec.hi_open)  # fmt: skip
        out = []
        for i, v in enumerate(value):
            try:
                out.append(one.check(v))
            except ValueError as e:
                raise ValueError(str(e).replace("[i]", f"[{i}]", 1)) from None
        return out
    return spec.check(value)


_ARRAY_TYPES = {
    "str_array": ParameterType.PARAMETER_STRING_ARRAY,
    "float_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
}


def descriptor(spec: Spec, read_only: bool = True) -> ParameterDescriptor:
    """The descriptor of one parameter: description [unit], range, read_only."""
    d = ParameterDescriptor(
        name=spec.name,
        description=f"{spec.description} [{spec.unit}]",
        read_only=read_only,
    )
    if spec.kind in ("float", "int", "choice", "lift_slope"):
        d.additional_constraints = spec.range_text()
    elif spec.kind == "float_array":
        d.additional_constraints = f"each in {spec.range_text()}"
    if spec.kind in _ARRAY_TYPES:
        d.type = _ARRAY_TYPES[spec.kind]
    if spec.kind == "float" and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)
        ]
    elif spec.kind == "int" and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    elif spec.kind == "lift_slope":
        d.dynamic_typing = True  # a keyword (string) or a number
    return d


def startup_overrides(node) -> dict[str, Any]:
    """{name: value} of the parameters given at start (params files, ``-p``), declared or not.

    rclpy keeps them in ``Node._parameter_overrides`` (no public accessor in Jazzy).
    """
    return {name: p.value for name, p in node._parameter_overrides.items()}


def declare_specs(
    node, specs: Mapping[str, Spec], dynamic: Iterable[str] = (), values: Mapping | None = None
) -> dict[str, Any]:
    """Declare each spec with its start-up value (or default), validated; returns the values.

    ``values`` (already validated) take precedence over the overrides, e.g. a wing's values.
    """
    dynamic = set(dynamic)
    given = startup_overrides(node)
    out: dict[str, Any] = {}
    for name, spec in specs.items():
        if values is not None and name in values:
            v = values[name]
        elif name in given:
            v = check(spec, given[name])
        elif spec.default is not None:
            v = spec.default
        else:
            raise ValueError(f"missing parameter '{name}' ({spec.description}, {spec.unit})")
        out[name] = v
    for name, v in out.items():
        d = descriptor(specs[name], read_only=name not in dynamic)
        if isinstance(v, list) and not v:
            # rclpy reads an empty list as a byte array: typed by our check, not by rclpy's
            d.dynamic_typing = True
        node.declare_parameter(name, v, d, ignore_override=True)
    return out


def declare_wing(node, dynamic: Iterable[str] = WING_DYNAMIC) -> Wing:
    """The wing of the start-up parameters (either form), its keys declared; ValueError if bad."""
    given = {k: v for k, v in startup_overrides(node).items() if k in SPECS}
    wing = make_wing(given)
    specs = {name: SPECS[name] for name in sorted(wing.values)}
    declare_specs(node, specs, dynamic, values=wing.values)
    return wing


def unknown_overrides(node) -> list[str]:
    """Start-up parameters that the node did not declare (typos, the other wing form)."""
    return sorted(n for n in startup_overrides(node) if not node.has_parameter(n))
