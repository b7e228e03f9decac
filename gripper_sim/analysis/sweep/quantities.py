"""Sweepable quantities: GraspInputs fields, aliases and the normalised quantities of section
5; value lists and axes.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from ...errors import InputError
from ...model.params import FIELD_UNITS
from ...protocol.parameters import STRING_FIELDS

#: A swept value: a number (SI), a string (first_contact, torque_reference) or None
#: (F_r or mass unset).
Value = float | str | None

MAX_POINTS = 100_000  # the largest cross product a sweep may have

_OPTIONAL_FIELDS = ("F_r", "mass")
_NONE_WORDS = ("none", "null")

#: Aliases: name -> (fields it sets, unit kind).
ALIASES: dict[str, tuple[tuple[str, ...], str]] = {
    "omega": (("omega_A", "omega_B", "omega_C", "omega_D"), "rad/s"),
    "E": (("E_1", "E_2", "P_O"), "length"),
    "T": (("T_A", "T_B", "T_C", "T_D"), "N m"),
}

_HAND = ("P", "L_L", "L_U", "E_1", "E_2", "P_O")


def _span(d: Mapping[str, Any]) -> float:
    return 2.0 * (float(d["L_L"]) + float(d["L_U"])) + float(d["P"])


def _apply_S(d: dict[str, Any], v: float) -> None:
    k = v / _span(d)
    for f in (*_HAND, "R"):
        d[f] = float(d[f]) * k


def _split_finger(d: dict[str, Any], S: float, P: float, L_r: float) -> None:
    finger = 0.5 * (S - P)
    d["P"] = P
    d["L_L"] = L_r * finger
    d["L_U"] = finger - L_r * finger


def _apply_P_over_S(d: dict[str, Any], v: float) -> None:
    S = _span(d)
    L_r = float(d["L_L"]) / (float(d["L_L"]) + float(d["L_U"]))
    _split_finger(d, S, v * S, L_r)


def _apply_L_r(d: dict[str, Any], v: float) -> None:
    _split_finger(d, _span(d), float(d["P"]), v)


def _apply_E_over_S(d: dict[str, Any], v: float) -> None:
    S = _span(d)
    for f in ("E_1", "E_2", "P_O"):
        d[f] = v * S


def _apply_R_over_S(d: dict[str, Any], v: float) -> None:
    d["R"] = v * _span(d)


def _apply_R_over_Rcrit(d: dict[str, Any], v: float) -> None:
    r_crit = 0.5 * (float(d["P"]) - float(d["E_1"]) - float(d["E_2"]))
    if r_crit <= 0.0:
        raise InputError(
            "R_over_Rcrit",
            v,
            f"needs P > E_1 + E_2 (R_crit = (P - E_1 - E_2)/2 = {r_crit:.4g} m)",
        )
    d["R"] = v * r_crit


@dataclass(frozen=True)
class Quantity:
    """One sweepable name: what it means, its unit kind and the fields it sets."""

    name: str
    kind: Literal["field", "alias", "derived"]
    unit: str  # "length" | "angle" | a unit string ("1", "rad/s", ...)
    writes: tuple[str, ...]  # GraspInputs fields it sets
    meaning: str
    numeric: bool = True
    lower: float | None = None  # valid range of a derived quantity
    upper: float | None = None
    lower_open: bool = True
    upper_open: bool = True
    defines: str = ""  # derived: the one thing it fixes (two axes may not fix the same)
    apply: Callable[[dict[str, Any], float], None] | None = None

    def check(self, value: Value) -> None:
        """Refuse a value outside the valid range of a derived quantity (InputError)."""
        if self.kind != "derived" or not isinstance(value, float):
            return
        lo_bad = self.lower is not None and (
            value <= self.lower if self.lower_open else value < self.lower
        )
        hi_bad = self.upper is not None and (
            value >= self.upper if self.upper_open else value > self.upper
        )
        if lo_bad or hi_bad:
            lo = "" if self.lower is None else f"{self.lower:g} {'<' if self.lower_open else '<='} "
            hi = "" if self.upper is None else f" {'<' if self.upper_open else '<='} {self.upper:g}"
            raise InputError(self.name, value, f"must satisfy {lo}{self.name}{hi}")


#: Normalised quantities of section 5, in the order they are applied.
DERIVED: dict[str, Quantity] = {
    q.name: q
    for q in (
        Quantity(
            "S",
            "derived",
            "length",
            (*_HAND, "R"),
            "span 2 (L_L + L_U) + P: rescales every hand length and R (all ratios kept)",
            lower=0.0,
            defines="scale",
            apply=_apply_S,
        ),
        Quantity(
            "P_over_S",
            "derived",
            "1",
            ("P", "L_L", "L_U"),
            "palm width P / S at the same S and L_r (E and R kept)",
            lower=0.0,
            upper=1.0,
            defines="P",
            apply=_apply_P_over_S,
        ),
        Quantity(
            "L_r",
            "derived",
            "1",
            ("L_L", "L_U"),
            "link ratio L_L / (L_L + L_U) at the same S and P",
            lower=0.0,
            upper=1.0,
            upper_open=False,
            defines="L_r",
            apply=_apply_L_r,
        ),
        Quantity(
            "E_over_S",
            "derived",
            "1",
            ("E_1", "E_2", "P_O"),
            "offset E / S, the same for both fingers and the palm (S kept)",
            lower=0.0,
            lower_open=False,
            defines="E",
            apply=_apply_E_over_S,
        ),
        Quantity(
            "R_over_S",
            "derived",
            "1",
            ("R",),
            "object radius R / S",
            lower=0.0,
            defines="R",
            apply=_apply_R_over_S,
        ),
        Quantity(
            "R_over_Rcrit",
            "derived",
            "1",
            ("R",),
            "R / R_crit with R_crit = (P - E_1 - E_2) / 2 (Eq. 24, Fig. 16)",
            lower=0.0,
            defines="R",
            apply=_apply_R_over_Rcrit,
        ),
    )
}


def _field_quantity(name: str) -> Quantity:
    if name in ALIASES:
        fields, unit = ALIASES[name]
        return Quantity(name, "alias", unit, fields, f"sets {', '.join(fields)}")
    unit = FIELD_UNITS[name]
    numeric = name not in STRING_FIELDS
    return Quantity(name, "field", unit, (name,), "GraspInputs field", numeric=numeric)


def sweepable_names() -> list[str]:
    """Every name `quantity` accepts: fields, aliases, derived."""
    return [*FIELD_UNITS, *ALIASES, *DERIVED]


def quantity(name: str, where: str = "--param") -> Quantity:
    """The sweepable quantity called `name`; unknown names are refused with close matches."""
    if name in DERIVED:
        return DERIVED[name]
    if name in FIELD_UNITS or name in ALIASES:
        return _field_quantity(name)
    known = sweepable_names()
    lower = {k.lower(): k for k in known}
    close = difflib.get_close_matches(name.lower(), list(lower), n=3, cutoff=0.6)
    hint = (
        ("did you mean " + " or ".join(lower[c] for c in close) + "?")
        if close
        else ("sweepable: " + ", ".join(known))
    )
    raise InputError(where, name, f"unknown parameter; {hint}")


__all__ = [
    "Value",
    "ALIASES",
    "Quantity",
    "DERIVED",
    "sweepable_names",
    "quantity",
    "nice",
    "to_si",
    "from_si",
    "display_unit",
    "parse_values",
    "Axis",
    "parse_axis",
]


# --------------------------------------------------------------------------- values
def nice(x: float) -> float:
    """`x` rounded to 12 significant digits (0.5 + 5 * 0.05 is 0.75, not 0.7500000000000001)."""
    return float(f"{x:.12g}")


def to_si(q: Quantity, value: Value, units: str) -> Value:
    """A value typed in `units` ("si" or "paper": mm, deg) for quantity `q`, in SI."""
    if not isinstance(value, float) or units == "si":
        return value
    if q.unit == "length":
        return value * 1e-3
    if q.unit == "angle":
        return math.radians(value)
    return value


def from_si(q: Quantity, value: Value, units: str) -> Value:
    """The inverse of `to_si` (for display)."""
    if not isinstance(value, float) or units == "si":
        return value
    if q.unit == "length":
        return value * 1e3
    if q.unit == "angle":
        return math.degrees(value)
    return value


def display_unit(q: Quantity, units: str) -> str:
    """Unit text of `q` in `units` ("" for ratios)."""
    if q.unit == "length":
        return "mm" if units == "paper" else "m"
    if q.unit == "angle":
        return "deg" if units == "paper" else "rad"
    if q.unit in ("1",) or "|" in q.unit:
        return ""
    return q.unit


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE = re.compile(rf"^\s*({_NUM})\s*:\s*({_NUM})\s*:\s*({_NUM})\s*(j?)\s*$")
_VALUES_HELP = (
    "expected a list a,b,c, a range START:STOP:STEP (STOP included when on the step) or "
    "START:STOP:COUNTj (COUNT evenly spaced values, numpy's mgrid notation)"
)


def _number(where: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(where, text, _VALUES_HELP) from None
    if not math.isfinite(v):
        raise InputError(where, text, "values must be finite numbers")
    return v


def parse_values(q: Quantity, text: str, where: str = "--param") -> tuple[Value, ...]:
    """The values (as typed, not yet converted to SI) of a list or range for `q`."""
    m = _RANGE.match(text)
    if m:
        if not q.numeric:
            raise InputError(where, text, f"{q.name} takes a list of words, not a range")
        a, b, c = (float(m.group(i)) for i in (1, 2, 3))
        if m.group(4):
            n = int(c)
            if n != c or n < 1:
                raise InputError(where, text, "COUNT in START:STOP:COUNTj must be an integer >= 1")
            if n == 1:
                return (nice(a),)
            return tuple(nice(a + (b - a) * i / (n - 1)) for i in range(n))
        if not c > 0.0:
            raise InputError(where, text, "STEP in START:STOP:STEP must be > 0")
        if b < a:
            raise InputError(where, text, "STOP must be >= START in START:STOP:STEP")
        n = math.floor((b - a) / c + 1e-9) + 1
        if n > MAX_POINTS:
            raise InputError(where, text, f"gives more than {MAX_POINTS} values")
        return tuple(nice(a + i * c) for i in range(n))
    items = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in items):
        raise InputError(where, text, _VALUES_HELP)
    out: list[Value] = []
    for t in items:
        if not q.numeric:
            out.append(t)
        elif q.name in _OPTIONAL_FIELDS and t.lower() in _NONE_WORDS:
            out.append(None)
        else:
            out.append(nice(_number(where, t)))
    return tuple(out)


@dataclass(frozen=True)
class Axis:
    """One swept quantity and its values (SI)."""

    name: str
    values: tuple[Value, ...]

    @property
    def quantity(self) -> Quantity:
        return quantity(self.name)

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, float) for v in self.values)


def parse_axis(text: str, units: str = "si", where: str = "--param") -> Axis:
    """`NAME=VALUES` (see `parse_values`) in `units`, as an Axis in SI."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise InputError(where, text, "expected NAME=VALUES, e.g. L_r=0.5:1.0:0.05")
    q = quantity(name, where)
    raw = parse_values(q, rest, f"{where} {name}")
    values = tuple(to_si(q, v, units) for v in raw)
    seen: set[str] = set()
    for v, shown in zip(values, raw, strict=True):
        k = repr(v)
        if k in seen:
            raise InputError(f"{where} {name}", shown, "is given twice")
        seen.add(k)
        q.check(v)
    return Axis(name, values)
