"""Wing parameters: one table of names, ranges and meanings, validated, loaded from ROS 2 YAML.

Two forms (MODEL.md "Frame, units, signs"):

* **section** (dimensionless): μ, ω̄, r_α, x_α, a, V, Λ, AR, δ_r, ζ_h, ζ_α, station, plus the scale
  b, ω_α, ρ that only the load factor N and the SI outputs use;
* **dimensional** cantilever: semispan, chord, elastic-axis and CG positions, m, I_α, EI
  (``bending_stiffness``), GJ (``torsional_stiffness``), ρ,
  freestream speed U∞, from which the dimensionless set is derived (b = c/2, a = 2 x_ea − 1,
  x_α = 2 (x_cg − x_ea), r_α² = I_α/(m b²), μ = m/(π ρ b²), ω_h = β₁² √(EI/(m l⁴)),
  ω_α = (π/2) √(GJ/(I_α l²)), U = U∞ cos Λ, V = U/(b ω_α), ε = b/l, AR = (l/b) cos²Λ).

Every bad value raises ``ValueError`` naming the parameter, its value and the allowed range.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .modes import BETA1

G0 = 9.80665  # standard gravity, m/s², for the load factor N = 1 + ḧ/g


def _to_float(value: int | float) -> float:
    """float(value), with an integer too large for a float read as infinite (not OverflowError)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _is_real(value) -> bool:
    """A real number (Python or numpy), but not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


MIN_LIFT_SLOPE = 0.1
"""The smallest numeric C_Lα,n (1/rad), 1.6 % of 2π: slender-wing theory's π AR/2 at AR = 0.064,
far outside strip theory. The floors of ``speed`` (V ≥ 1e-3) and ``frequency_ratio`` (ω̄ ≥ 1e-3)
keep the model's 1/V² and (ω̄/V)² terms finite (1e-300 overflowed, or gave ω_F = 0); the
dimensional form's EI, GJ and speed_m_s are held to them through the derived wing."""


@dataclass(frozen=True)
class Spec:
    """One parameter: its kind, allowed range (open or closed ends), default and meaning."""

    name: str
    kind: str  # "float", "int", "bool", "choice", "lift_slope" (arrays, str: ros_params.check)
    description: str
    unit: str = "-"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    default: Any = None  # None: required in a config file
    forms: tuple = ("section", "dimensional")
    embedded: Any = None  # its value in the embedded default wing, where that differs

    def range_text(self) -> str:
        if self.kind == "bool":
            return "true, false"
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "lift_slope":
            return f"'2pi', 'helmbold' or a number in [{MIN_LIFT_SLOPE:g}, 4π]"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}"

    def check(self, value: Any) -> Any:
        """Return the value in canonical type, or raise ValueError naming name, value and range."""

        def bad(why: str = "") -> ValueError:
            extra = f" ({why})" if why else ""
            rng = self.range_text()
            msg = f"parameter '{self.name}' = {value!r} is invalid{extra}: allowed {rng}"
            return ValueError(msg)

        if self.kind == "bool":
            if not isinstance(value, bool):
                raise bad()
            return value
        if self.kind == "choice":
            if isinstance(value, bool) or value not in self.choices:
                raise bad()
            return value
        if self.kind == "lift_slope":
            if isinstance(value, str):
                if value.lower() in ("2pi", "helmbold"):
                    return value.lower()
                try:
                    value = float(value)
                except ValueError:
                    raise bad("unknown keyword") from None
            if not _is_real(value):
                raise bad("wrong type")
            x = _to_float(value)
            if not math.isfinite(x) or not (MIN_LIFT_SLOPE <= x <= 4.0 * math.pi):
                raise bad()
            return x
        if not _is_real(value):
            raise bad("wrong type")
        x = _to_float(value)
        if not math.isfinite(x):
            raise bad("not finite")
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            raise bad()
        if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
            raise bad()
        if self.kind == "int":
            if x != int(x):
                raise bad("not an integer")
            return int(x)
        return x


_S, _D, _B = ("section",), ("dimensional",), ("section", "dimensional")

# fmt: off
SPECS: dict[str, Spec] = {
    s.name: s
    for s in [
        # --- dimensionless section form ---------------------------------------------------
        Spec("mass_ratio", "float", "mass ratio μ = m/(π ρ b²)", "-", 0, 1e5, True, forms=_S),
        Spec("frequency_ratio", "float", "ω̄ = ω_h/ω_α, uncoupled bending over torsion",
             "-", 1e-3, 20, forms=_S),
        Spec("radius_of_gyration", "float", "r_α, radius of gyration about the elastic axis / b",
             "-", 0, 20, True, forms=_S),
        Spec("static_unbalance", "float", "x_α = S_α/(m b), CG aft of the elastic axis positive",
             "-", -5, 5, forms=_S),
        Spec("elastic_axis", "float", "a, elastic axis aft of midchord in semichords",
             "-", -1, 1, True, True, forms=_S),
        Spec("speed", "float", "speed parameter V = U/(b ω_α), normal to the elastic axis",
             "-", 1e-3, 100, forms=_S),
        Spec("aspect_ratio", "float", "AR = (l/b) cos²Λ (held fixed when Λ changes)",
             "-", 0, 1e4, True, forms=_S),
        Spec("semichord_m", "float", "scale only: semichord b for N and SI outputs",
             "m", 0, 1e3, True, default=1.0, forms=_S),
        Spec("omega_alpha_rad_s", "float", "scale only: torsion frequency ω_α for N and SI",
             "rad/s", 0, 1e5, True, default=50.0, forms=_S),
        # --- dimensional cantilever --------------------------------------------------------
        Spec("semispan_m", "float", "semispan l along the elastic axis", "m", 0, 1e3, True,
             forms=_D, embedded=6.096),
        Spec("chord_m", "float", "chord normal to the elastic axis (b = c/2)", "m", 0, 1e3, True,
             forms=_D, embedded=1.8288),
        Spec("elastic_axis_chord", "float", "elastic axis from the leading edge / chord",
             "-", 0, 1, True, True, forms=_D, embedded=0.33),
        Spec("cg_chord", "float", "centre of gravity from the leading edge / chord", "-", 0, 1,
             forms=_D, embedded=0.43),
        Spec("mass_per_length", "float", "m, mass per unit span", "kg/m", 0, 1e6, True, forms=_D,
             embedded=35.71),
        Spec("inertia_per_length", "float", "I_α, pitch inertia per span about the elastic axis",
             "kg·m", 0, 1e6, True, forms=_D, embedded=8.64),
        Spec("bending_stiffness", "float", "EI, bending stiffness", "N·m²", 0, 1e13, True,
             forms=_D, embedded=9.77e6),
        Spec("torsional_stiffness", "float", "GJ, torsional stiffness", "N·m²", 0, 1e13, True,
             forms=_D, embedded=0.987e6),
        Spec("speed_m_s", "float", "freestream speed U∞ (U = U∞ cos Λ)", "m/s", 0, 1e4, True,
             forms=_D, embedded=100.0),
        # --- both forms -------------------------------------------------------------------
        Spec("air_density", "float", "air density ρ", "kg/m³", 0, 100, True, default=1.225,
             forms=_B),
        Spec("sweep_deg", "float", "sweep angle Λ of the elastic axis, aft positive", "deg",
             -90, 90, True, True, forms=_B, embedded=0.0),
        Spec("lift_slope", "lift_slope",
             "C_Lα,n: '2pi' (plain strip), 'helmbold' (Eq. 31) or a value", "1/rad",
             default="helmbold", forms=_B, embedded="2pi"),
        Spec("camber_tracer", "int", "δ_r, 1 keeps the camber terms (Eqs. 13c, 15), 0 drops them",
             "-", 0, 1, default=1, forms=_B),
        Spec("damping_plunge", "float", "ζ_h, structural damping ratio in plunge", "-", 0, 1,
             False, True, default=0.0, forms=_B),
        Spec("damping_pitch", "float", "ζ_α, structural damping ratio in pitch", "-", 0, 1,
             False, True, default=0.0, forms=_B),
        Spec("reduction", "choice", "'section' (loads at the station) or 'modal' (Galerkin)",
             choices=("section", "modal"), default=None, forms=_B, embedded="modal"),
        Spec("cubic_plunge", "float", "β_ξ: plunge stiffness (ω̄/V)² ξ (1 + β_ξ ξ²), 0 = linear",
             "-", -1e6, 1e6, default=0.0, forms=_B),
        Spec("cubic_pitch", "float", "β_α: pitch stiffness α/V² (1 + β_α α²), 0 = linear",
             "1/rad²", -1e6, 1e6, default=0.0, forms=_B),
        Spec("station", "float", "reference station η = y/l for the section loads and outputs",
             "-", 0, 1, True, default=1.0, forms=_B),
    ]
}
# fmt: on

_FORM_KEYS = {f: {n for n, s in SPECS.items() if f in s.forms} for f in ("section", "dimensional")}
_ONLY = {
    "section": _FORM_KEYS["section"] - _FORM_KEYS["dimensional"],
    "dimensional": _FORM_KEYS["dimensional"] - _FORM_KEYS["section"],
}


STRUCTURE = tuple(sorted(_ONLY["dimensional"] - {"speed_m_s"}))
"""The keys that make a dimensional wing one's own: none given, the embedded wing is used."""
EMBEDDED = {
    n: s.default if s.embedded is None else s.embedded
    for n, s in SPECS.items()
    if "dimensional" in s.forms
}
"""The embedded default wing: the Goland wing of config/goland.yaml at U∞ = 100 m/s, modal,
C = 2π (config/default.yaml states it); a node started without wing parameters flies it."""


def form_of(values: dict) -> str:
    """'section' when any section-only key is given, else 'dimensional' (also for none)."""
    dim = [k for k in values if k in _ONLY["dimensional"]]
    sec = [k for k in values if k in _ONLY["section"]]
    if dim and sec:
        raise ValueError(
            f"parameters mix the section form ({', '.join(sorted(sec))}) and the dimensional "
            f"form ({', '.join(sorted(dim))}): give one form only"
        )
    return "section" if sec else "dimensional"


RENAMED = {"EI": "bending_stiffness", "GJ": "torsional_stiffness"}
"""Old parameter names, refused with a pointer to the new (snake_case) ones."""


def renamed(key: str) -> str:
    """The one-line refusal of an old name: which parameter it is now, with meaning and unit."""
    new = RENAMED[key]
    return (f"parameter '{key}' is now '{new}' ({SPECS[new].description}, {SPECS[new].unit}): "
            f"write {new}")  # fmt: skip


def _missing(names: list[str], form: str) -> ValueError:
    """One line naming every missing parameter, with its meaning and unit."""
    each = ", ".join(f"'{n}' ({SPECS[n].description}, {SPECS[n].unit})" for n in names)
    text = f"missing parameter{'s' if len(names) > 1 else ''} {each}"
    if form == "dimensional":
        text += f" (a wing of your own needs {'them' if len(names) > 1 else 'it'}; with none of "
        text += (
            "its structure given, e.g. no semispan_m or torsional_stiffness, the embedded "
            "Goland wing is used)"
        )
    return ValueError(text)


@dataclass(frozen=True)
class Wing:
    """The derived, dimensionless wing (MODEL.md) plus the scale b, ω_α, ρ for SI outputs."""

    mu: float
    omega_bar: float
    r_alpha: float
    x_alpha: float
    a: float
    V: float
    sweep: float  # rad
    AR: float
    eps: float  # b/l
    C: float  # resolved lift slope C_Lα,n
    delta_r: int
    zeta_h: float
    zeta_alpha: float
    reduction: str
    station: float
    beta_xi: float  # cubic plunge stiffness
    beta_alpha: float  # cubic pitch stiffness, 1/rad²
    b: float  # m
    omega_alpha: float  # rad/s
    rho: float  # kg/m³
    form: str
    values: dict = field(compare=False, repr=False)  # the validated user values

    @property
    def nonlinear(self) -> bool:
        return self.beta_xi != 0.0 or self.beta_alpha != 0.0

    @property
    def U(self) -> float:
        """Normal speed U = V b ω_α (m/s)."""
        return self.V * self.b * self.omega_alpha

    @property
    def U_inf(self) -> float:
        """Freestream speed U∞ = U / cos Λ (m/s)."""
        return self.U / math.cos(self.sweep)

    @property
    def mass_per_length(self) -> float:
        return self.mu * math.pi * self.rho * self.b**2

    def speed_for(self, V: float) -> float:
        """Freestream speed U∞ (m/s) at speed parameter V, this wing's sweep."""
        return V * self.b * self.omega_alpha / math.cos(self.sweep)

    def replace(self, **changes) -> Wing:
        """A new wing with some user values changed (validated); this one is unchanged."""
        return make_wing({**self.values, **changes})

    def at_speed(self, V: float) -> Wing:
        """The same wing at speed parameter V (either form)."""
        if self.form == "section":
            return self.replace(speed=V)
        return self.replace(speed_m_s=self.speed_for(V))


def lift_slope(choice, AR: float, sweep: float) -> float:
    """C_Lα,n: Eq. 31 ('helmbold'), plain strip 2π ('2pi') or the given number."""
    if choice == "2pi":
        return 2.0 * math.pi
    if choice == "helmbold":
        # AR sqrt(1 + (C_Lα cos Λ/(π AR))²) written as a hypot: no overflow for a tiny AR
        c2, cl = 2.0 * math.pi, math.cos(sweep)
        return c2 * AR / (cl * c2 / math.pi + math.hypot(AR, c2 * cl / math.pi))
    return float(choice)


def make_wing(values: dict) -> Wing:
    """Validate user values (either form), fill defaults, derive the dimensionless wing.

    Without any section-only key and any key of the dimensional :data:`STRUCTURE` the values
    change the embedded wing (:data:`EMBEDDED`); otherwise they are a wing of one's own, and
    every parameter without a default must be given (all missing ones named in one line)."""
    form = form_of(values)
    if form == "dimensional" and not any(k in STRUCTURE for k in values):
        values = {**EMBEDDED, **values}
    unknown = [k for k in values if k not in SPECS]
    if unknown and unknown[0] in RENAMED:
        raise ValueError(renamed(unknown[0]))
    if unknown:
        raise ValueError(
            f"unknown parameter '{unknown[0]}': allowed {', '.join(sorted(_FORM_KEYS[form]))}"
        )
    v: dict[str, Any] = {}
    missing = []
    for name in sorted(_FORM_KEYS[form]):
        spec = SPECS[name]
        if name in values:
            v[name] = spec.check(values[name])
        elif name == "reduction":
            v[name] = "section" if form == "section" else "modal"
        elif spec.default is not None:
            v[name] = spec.default
        else:
            missing.append(name)
    if missing:
        raise _missing(missing, form)
    sweep = math.radians(v["sweep_deg"])
    cos_l = math.cos(sweep)
    if form == "section":
        AR = v["aspect_ratio"]
        eps = cos_l**2 / AR
        if not (math.isfinite(eps) and eps > 0):
            raise ValueError(
                f"parameter 'aspect_ratio' = {AR!r} is invalid (ε = cos²Λ/AR = {eps:g}): "
                f"allowed {SPECS['aspect_ratio'].range_text()} with a finite ε"
            )
        b, om_a, rho = v["semichord_m"], v["omega_alpha_rad_s"], v["air_density"]
        mu, om_bar = v["mass_ratio"], v["frequency_ratio"]
        r_a, x_a = v["radius_of_gyration"], v["static_unbalance"]
        a, V = v["elastic_axis"], v["speed"]
    else:
        l, c = v["semispan_m"], v["chord_m"]
        b, rho, m, I_a = c / 2.0, v["air_density"], v["mass_per_length"], v["inertia_per_length"]
        # products that must not underflow to zero (tiny positive inputs), named by their input
        for name, x in (("chord_m", b * b), ("semispan_m", l**4), ("mass_per_length", m * b * b),
                        ("air_density", math.pi * rho * b * b),
                        ("inertia_per_length", I_a * l * l)):  # fmt: skip
            if not (x > 0 and math.isfinite(x)):
                raise ValueError(
                    f"parameter '{name}' = {v[name]!r} is invalid (the derived wing degenerates): "
                    f"allowed {SPECS[name].range_text()}, and not so small that it underflows"
                )
        if v["torsional_stiffness"] / (I_a * l * l) <= 0:
            raise ValueError(f"parameter 'torsional_stiffness' = {v['torsional_stiffness']!r} is "
                             "invalid (ω_α underflows to 0)")  # fmt: skip
        a = 2.0 * v["elastic_axis_chord"] - 1.0
        x_a = 2.0 * (v["cg_chord"] - v["elastic_axis_chord"])
        r_a = math.sqrt(I_a / (m * b**2))
        mu = m / (math.pi * rho * b**2)
        om_h = BETA1**2 * math.sqrt(v["bending_stiffness"] / (m * l**4))
        om_a = 0.5 * math.pi * math.sqrt(v["torsional_stiffness"] / (I_a * l**2))
        om_bar = om_h / om_a
        V = v["speed_m_s"] * cos_l / (b * om_a)
        eps = b / l
        AR = (l / b) * cos_l**2
        derived = (("mass_ratio", mu), ("speed", V), ("elastic_axis", a),
                   ("frequency_ratio", om_bar), ("radius_of_gyration", r_a))  # fmt: skip
        for name, x in derived:  # the dimensionless wing must lie in the section form's ranges
            try:
                SPECS[name].check(x)
            except ValueError:
                raise ValueError(
                    f"parameter '{name} (derived)' = {x:g} is invalid: allowed "
                    f"{SPECS[name].range_text()} (derived from the dimensional wing)"
                ) from None
    if r_a**2 <= x_a**2:
        raise ValueError(
            f"parameter 'static_unbalance' = {x_a:g} is invalid (mass matrix not positive "
            f"definite): allowed |x_α| < r_α = {r_a:g}"
        )
    return Wing(
        mu=mu, omega_bar=om_bar, r_alpha=r_a, x_alpha=x_a, a=a, V=V, sweep=sweep, AR=AR, eps=eps,
        C=lift_slope(v["lift_slope"], AR, sweep), delta_r=v["camber_tracer"],
        zeta_h=v["damping_plunge"], zeta_alpha=v["damping_pitch"], reduction=v["reduction"],
        station=v["station"], beta_xi=v["cubic_plunge"], beta_alpha=v["cubic_pitch"], b=b,
        omega_alpha=om_a, rho=rho, form=form, values=v,
    )  # fmt: skip


__all__ = [
    "G0",
    "Spec",
    "SPECS",
    "STRUCTURE",
    "EMBEDDED",
    "form_of",
    "Wing",
    "lift_slope",
    "make_wing",
]
