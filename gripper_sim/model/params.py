"""Inputs of one grasp trial (Table 2 and section 3 of the paper), validated, in SI units.

`GraspInputs` is the one parameter record every part of gripper_sim shares: the engine,
the grid engine, the ROS nodes and the CLI. Lengths are in m, angles in rad, speeds in
rad/s, torques in N m, inside. The paper's user units (mm, degrees) are accepted only at
the edge: `GraspInputs.from_mapping(..., units="paper")` and the YAML loader.

Joint conventions (docs/MODEL.md section 1): the paper angles alpha_A (from +x, closing increases),
alpha_B (from +x, initial 180 deg, closing decreases), alpha_C, alpha_D (relative to their
lower link, closing positive). Internally every joint has a closing-positive coordinate
q = (alpha_A, pi - alpha_B, alpha_C, alpha_D).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from ..errors import InputError

__all__ = [
    "GraspInputs",
    "CHOICES",
    "JOINT_NAMES",
    "BODY_NAMES",
    "FIELD_UNITS",
    "load_inputs",
    "inputs_from_document",
    "unknown_input",
    "SECTIONS",
    "ALIASES",
    "reference_inputs",
]

#: Joint names in the order used by every array of four joints (engine, ROS, bags).
JOINT_NAMES: tuple[str, str, str, str] = ("joint_A", "joint_B", "joint_C", "joint_D")
#: Contact bodies in the order of the 5-bit CONTACT variable (bit i = body i).
BODY_NAMES: tuple[str, str, str, str, str] = ("A", "B", "C", "D", "palm")

G_STANDARD = 9.81  # m/s^2

FirstContact = Literal["impulse", "paper"]
TorqueReference = Literal["S", "P"]
EndShape = Literal["round", "square"]
Switch = Literal["off", "on"]

#: The fields whose values are words, with the words each allows.
CHOICES: dict[str, tuple[str, ...]] = {
    "torque_reference": ("S", "P"),
    "first_contact": ("impulse", "paper"),
    "end_shape_lower": ("round", "square"),
    "end_shape_upper": ("round", "square"),
    "finger_interference": ("off", "on"),
}

#: Unit of each field: "length" (m inside, mm in paper units), "angle" (rad / deg), or a
#: plain unit string that is the same in both systems.
FIELD_UNITS: dict[str, str] = {
    "P": "length",
    "P_O": "length",
    "L_L": "length",
    "L_U": "length",
    "E_1": "length",
    "E_2": "length",
    "alpha_A_i": "angle",
    "alpha_B_i": "angle",
    "alpha_C_i": "angle",
    "alpha_D_i": "angle",
    "q_max_lower": "angle",
    "q_max_upper": "angle",
    "omega_A": "rad/s",
    "omega_B": "rad/s",
    "omega_C": "rad/s",
    "omega_D": "rad/s",
    "F_r": "1",
    "T_A": "N m",
    "T_B": "N m",
    "T_C": "N m",
    "T_D": "N m",
    "torque_reference": "S|P",
    "R": "length",
    "H": "length",
    "rho": "kg/m^3",
    "mass": "kg",
    "x_i": "length",
    "y_i": "length",
    "mu_L": "1",
    "mu_S": "1",
    "dynamic_factor": "1",
    "g": "m/s^2",
    "dt": "s",
    "t_max": "s",
    "first_contact": "impulse|paper",
    "end_shape_lower": "round|square",
    "end_shape_upper": "round|square",
    "finger_interference": "off|on",
}


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool):  # a bool is an int to Python, never a number here
        raise InputError(name, value, "must be a number, not true/false")
    if isinstance(value, str):
        raise InputError(name, value, "must be a number, not a string")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, "must be a number") from None
    if not math.isfinite(v):
        raise InputError(name, value, "must be a finite number")
    return v


@dataclass(frozen=True)
class GraspInputs:
    """Every input of one grasp trial, SI units (m, rad, rad/s, N m, kg, s).

    Torque limits: when `F_r` is set (the default, 0.4) all four limits are
    T = F_r m g S (Eq. 19; `torque_reference="P"` gives Table 2's F_r m g P instead, see
    docs/MODEL.md sections 3 and 8). With `F_r=None` the explicit `T_A..T_D` are used.
    Mass: `mass` if given, else rho * pi R^2 H.
    """

    # hand
    P: float = 0.080  # m, palm width
    P_O: float = 0.008  # m, palm offset
    L_L: float = 0.120  # m, lower link length
    L_U: float = 0.040  # m, upper link length
    E_1: float = 0.008  # m, finger 1 half thickness (link offset)
    E_2: float = 0.008  # m, finger 2 half thickness
    alpha_A_i: float = 0.0  # rad
    alpha_B_i: float = math.pi  # rad
    alpha_C_i: float = 0.0  # rad, relative to link A
    alpha_D_i: float = 0.0  # rad, relative to link B
    q_max_lower: float = math.pi  # rad, travel limit of a lower joint (closing coordinate)
    q_max_upper: float = math.pi  # rad, travel limit of an upper joint
    omega_A: float = 1.0  # rad/s, closing speed of each joint when driven
    omega_B: float = 1.0
    omega_C: float = 1.0
    omega_D: float = 1.0
    F_r: float | None = 0.4  # torque limit factor (Eq. 19); None: use T_A..T_D
    T_A: float = 0.5  # N m, used only when F_r is None
    T_B: float = 0.5
    T_C: float = 0.5
    T_D: float = 0.5
    torque_reference: TorqueReference = "S"
    # object
    R: float = 0.040  # m
    H: float = 0.0254  # m
    rho: float = 2700.0  # kg/m^3
    mass: float | None = None  # kg, overrides rho when given
    x_i: float = 0.0  # m, initial object centre (palm frame)
    y_i: float = 0.12  # m
    # friction
    mu_L: float = 0.45  # static, object-link (and object-palm)
    mu_S: float = 0.31  # static, object-surface
    dynamic_factor: float = 0.75  # dynamic = factor * static, for mu_L and mu_S
    # simulation
    g: float = G_STANDARD  # m/s^2
    dt: float = 0.001  # s
    t_max: float = 10.0  # s, time cap
    first_contact: FirstContact = "impulse"
    # options (docs/MODEL.md, Options)
    end_shape_lower: EndShape = "round"  # links A, B: capsules, or flat-ended bars
    end_shape_upper: EndShape = "round"  # links C, D
    finger_interference: Switch = "off"  # "on": the links of the two fingers collide

    def __post_init__(self) -> None:
        self._validate()

    # ------------------------------------------------------------------ derived values
    @property
    def S(self) -> float:
        """Span S = 2 (L_L + L_U) + P (Eq. 17), m."""
        return 2.0 * (self.L_L + self.L_U) + self.P

    @property
    def L_r(self) -> float:
        """Link length ratio L_r = L_L / (L_L + L_U) (Eq. 18)."""
        return self.L_L / (self.L_L + self.L_U)

    @property
    def m(self) -> float:
        """Object mass, kg."""
        if self.mass is not None:
            return self.mass
        return self.rho * math.pi * self.R**2 * self.H

    @property
    def inertia(self) -> float:
        """Object moment of inertia about its axis, m R^2 / 2, kg m^2."""
        return 0.5 * self.m * self.R**2

    @property
    def torque_limits(self) -> tuple[float, float, float, float]:
        """(T_A, T_B, T_C, T_D), N m: switch-over thresholds (A, B) and limits (C, D)."""
        if self.F_r is None:
            return (self.T_A, self.T_B, self.T_C, self.T_D)
        ref = self.S if self.torque_reference == "S" else self.P
        t = self.F_r * self.m * self.g * ref
        return (t, t, t, t)

    @property
    def q_initial(self) -> tuple[float, float, float, float]:
        """Initial closing-positive joint coordinates (q_A, q_B, q_C, q_D), rad."""
        return (self.alpha_A_i, math.pi - self.alpha_B_i, self.alpha_C_i, self.alpha_D_i)

    @property
    def omegas(self) -> tuple[float, float, float, float]:
        """Closing joint speeds (omega_A, omega_B, omega_C, omega_D), rad/s."""
        return (self.omega_A, self.omega_B, self.omega_C, self.omega_D)

    @property
    def q_max(self) -> tuple[float, float, float, float]:
        """Travel limits of the closing coordinates, rad."""
        return (self.q_max_lower, self.q_max_lower, self.q_max_upper, self.q_max_upper)

    @property
    def mu_L_dynamic(self) -> float:
        return self.dynamic_factor * self.mu_L

    @property
    def mu_S_dynamic(self) -> float:
        return self.dynamic_factor * self.mu_S

    @property
    def workspace_radius(self) -> float:
        """Radius of the half-disc workspace, S/2 (section 5, Fig. 10), m."""
        return 0.5 * self.S

    # ------------------------------------------------------------------ constructors
    @classmethod
    def normalised(
        cls,
        *,
        S: float = 0.400,
        L_r: float = 0.75,
        E_over_S: float = 0.02,
        P_over_S: float = 0.2,
        R_over_S: float = 0.1,
        F_r: float = 0.4,
        omega: float | None = None,
        **others: Any,
    ) -> GraspInputs:
        """A hand in the normalised form of section 5: span S (m), L_r, E/S, P/S, R/S, F_r.

        E/S sets E_1 = E_2 = P_O (the offset parameter E). `omega` sets all four joint
        speeds. Other fields pass through unchanged (SI).
        """
        S = _finite("S", S)
        if S <= 0:
            raise InputError("S", S, "must be > 0 m")
        L_r = _finite("L_r", L_r)
        if not 0.0 < L_r <= 1.0:
            raise InputError("L_r", L_r, "must satisfy 0 < L_r <= 1")
        P_over_S = _finite("P_over_S", P_over_S)
        if not 0.0 < P_over_S < 1.0:
            raise InputError("P_over_S", P_over_S, "must satisfy 0 < P/S < 1")
        E_over_S = _finite("E_over_S", E_over_S)
        if E_over_S < 0.0:
            raise InputError("E_over_S", E_over_S, "must be >= 0")
        P = P_over_S * S
        finger = 0.5 * (S - P)
        L_L = L_r * finger
        L_U = finger - L_L
        E = E_over_S * S
        kw: dict[str, Any] = dict(
            P=P,
            L_L=L_L,
            L_U=L_U,
            E_1=E,
            E_2=E,
            P_O=E,
            R=_finite("R_over_S", R_over_S) * S,
            F_r=F_r,
        )
        if omega is not None:
            kw.update(omega_A=omega, omega_B=omega, omega_C=omega, omega_D=omega)
        kw.update(others)
        return cls.from_mapping(kw, units="si")

    @classmethod
    def from_mapping(
        cls, data: Mapping[str, Any], *, units: Literal["si", "paper"] = "si"
    ) -> GraspInputs:
        """Build from a flat mapping of field names (and `omega`, `E`, `L_r`-free aliases).

        `units="paper"`: lengths in mm and angles in degrees, as Table 2 states them.
        Unknown names are refused with the list of known ones.
        """
        if units not in ("si", "paper"):
            raise InputError("units", units, "must be 'si' or 'paper'")
        kw: dict[str, Any] = {}
        for key, raw in data.items():
            if key == "omega":
                for j in ("omega_A", "omega_B", "omega_C", "omega_D"):
                    kw[j] = raw
                continue
            if key == "E":
                for j in ("E_1", "E_2", "P_O"):
                    kw[j] = raw
                continue
            if key == "T":
                for j in ("T_A", "T_B", "T_C", "T_D"):
                    kw[j] = raw
                continue
            if key not in FIELD_UNITS:
                known = ", ".join(sorted([*FIELD_UNITS, "omega", "E", "T"]))
                raise InputError(key, raw, f"unknown parameter; known: {known}")
            kw[key] = raw
        for key in list(kw):
            kw[key] = _convert_in(key, kw[key], units)
        return cls(**kw)

    def replace(self, **changes: Any) -> GraspInputs:
        """A copy with some fields changed (validated), SI units."""
        return GraspInputs.from_mapping({**self.as_dict(), **changes}, units="si")

    def as_dict(self, units: Literal["si", "paper"] = "si") -> dict[str, Any]:
        """Every field by name, in SI or paper units."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name.startswith("_"):
                continue
            out[f.name] = _convert_out(f.name, getattr(self, f.name), units)
        return out

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        for f in dataclasses.fields(self):
            if f.name.startswith("_"):
                continue
            v = getattr(self, f.name)
            if f.name in CHOICES:
                if f.name == "finger_interference" and isinstance(v, bool):
                    v = "on" if v else "off"  # YAML 1.1 reads a bare on/off as a boolean
                    object.__setattr__(self, f.name, v)
                if v not in CHOICES[f.name]:
                    allowed = " or ".join(repr(c) for c in CHOICES[f.name])
                    raise InputError(f.name, v, f"must be {allowed}")
                continue
            if v is None and f.name in ("F_r", "mass"):
                continue
            object.__setattr__(self, f.name, _finite(f.name, v))
        if self.first_contact not in ("impulse", "paper"):
            raise InputError("first_contact", self.first_contact, "must be 'impulse' or 'paper'")
        if self.torque_reference not in ("S", "P"):
            raise InputError("torque_reference", self.torque_reference, "must be 'S' or 'P'")
        for name in ("P", "L_L", "R", "H", "dt", "t_max", "g"):
            if getattr(self, name) <= 0.0:
                raise InputError(name, getattr(self, name), "must be > 0")
        for name in ("L_U", "P_O", "E_1", "E_2"):
            if getattr(self, name) < 0.0:
                raise InputError(name, getattr(self, name), "must be >= 0")
        if self.rho <= 0.0:
            raise InputError("rho", self.rho, "must be > 0 kg/m^3")
        if self.mass is not None and self.mass <= 0.0:
            raise InputError("mass", self.mass, "must be > 0 kg (or unset to use rho)")
        for name in ("mu_L", "mu_S"):
            if getattr(self, name) < 0.0:
                raise InputError(name, getattr(self, name), "friction must be >= 0")
        if not 0.0 < self.dynamic_factor <= 1.0:
            raise InputError("dynamic_factor", self.dynamic_factor, "must satisfy 0 < factor <= 1")
        for name in ("omega_A", "omega_B", "omega_C", "omega_D"):
            if getattr(self, name) <= 0.0:
                raise InputError(name, getattr(self, name), "must be > 0 rad/s (closing)")
        if self.F_r is not None and self.F_r <= 0.0:
            raise InputError("F_r", self.F_r, "must be > 0 (or unset to use T_A..T_D)")
        if self.F_r is None:
            for name in ("T_A", "T_B", "T_C", "T_D"):
                if getattr(self, name) <= 0.0:
                    raise InputError(name, getattr(self, name), "must be > 0 N m")
        if self.dt > 0.01:
            raise InputError("dt", self.dt, "must be <= 0.01 s")
        if self.t_max / self.dt > 5.0e6:
            raise InputError("t_max", self.t_max, f"t_max/dt must be <= 5e6 steps (dt={self.dt})")
        q0 = self.q_initial
        for i, name in enumerate(("alpha_A_i", "alpha_B_i", "alpha_C_i", "alpha_D_i")):
            limit = self.q_max[i]
            if not -1e-12 <= q0[i] <= limit:
                shown = "closing coordinate" if name == "alpha_B_i" else "angle"
                raise InputError(
                    name,
                    getattr(self, name),
                    f"the {shown} must lie in [0, travel limit {limit:.4g} rad]",
                )
        if not 0.0 < self.q_max_lower <= math.pi:
            raise InputError("q_max_lower", self.q_max_lower, "must satisfy 0 < q <= pi")
        if not 0.0 < self.q_max_upper <= math.pi:
            raise InputError("q_max_upper", self.q_max_upper, "must satisfy 0 < q <= pi")
        if self.end_shape_upper == "square" and self.L_U <= 0.0:
            raise InputError(
                "end_shape_upper", self.end_shape_upper, "'square' needs an upper link (L_U > 0)"
            )
        r_ws = self.workspace_radius
        if self.y_i < 0.0 or math.hypot(self.x_i, self.y_i) > r_ws:
            raise InputError(
                "x_i, y_i",
                (self.x_i, self.y_i),
                f"the start must lie in the workspace: y >= 0 and |(x, y)| <= S/2 = {r_ws:.4g} m",
            )


def _convert_in(key: str, value: Any, units: str) -> Any:
    kind = FIELD_UNITS.get(key)
    if value is None or isinstance(value, str) or units == "si":
        return value
    v = _finite(key, value)
    if kind == "length":
        return v * 1e-3
    if kind == "angle":
        return math.radians(v)
    return v


def _convert_out(key: str, value: Any, units: str) -> Any:
    kind = FIELD_UNITS.get(key)
    if value is None or isinstance(value, str) or units == "si":
        return value
    if kind == "length":
        return value * 1e3
    if kind == "angle":
        return math.degrees(value)
    return value


def reference_inputs(**changes: Any) -> GraspInputs:
    """The paper's reference inputs (Table 2, L_r = 0.75), optionally changed (SI)."""
    base = GraspInputs()
    return base.replace(**changes) if changes else base


#: The sections of an input file and the fields (and aliases) each may hold.
SECTIONS: dict[str, tuple[str, ...]] = {
    "hand": (
        "P", "P_O", "L_L", "L_U", "E_1", "E_2", "alpha_A_i", "alpha_B_i", "alpha_C_i",
        "alpha_D_i", "q_max_lower", "q_max_upper", "omega_A", "omega_B", "omega_C", "omega_D",
        "F_r", "T_A", "T_B", "T_C", "T_D", "torque_reference", "omega", "E", "T",
    ),
    "object": ("R", "H", "rho", "mass", "x_i", "y_i"),
    "start": ("x_i", "y_i"),
    "friction": ("mu_L", "mu_S", "dynamic_factor"),
    "simulation": (
        "g", "dt", "t_max", "first_contact", "end_shape_lower", "end_shape_upper",
        "finger_interference",
    ),
}  # fmt: skip
ALIASES: dict[str, tuple[str, ...]] = {
    "omega": ("omega_A", "omega_B", "omega_C", "omega_D"),
    "E": ("E_1", "E_2", "P_O"),
    "T": ("T_A", "T_B", "T_C", "T_D"),
}


def unknown_input(name: str, value: object, where: str = "") -> InputError:
    """InputError for an unknown input name, with the closest known names."""
    import difflib

    known = [*FIELD_UNITS, *ALIASES]
    lower = {k.lower(): k for k in known}
    close = difflib.get_close_matches(name.lower(), list(lower), n=3, cutoff=0.6)
    if close:
        hint = "did you mean " + " or ".join(lower[c] for c in close) + "?"
    else:
        hint = "known: " + ", ".join(sorted(known))
    return InputError(name, value, f"unknown input{where}; {hint}")


def _home(name: str) -> str:
    return " or ".join(sec for sec, names in SECTIONS.items() if name in names)


def inputs_from_document(
    doc: Any, source: str, *, default_units: str = "si", field: str = "file"
) -> GraspInputs:
    """GraspInputs from the parsed YAML document of file `source` (layout: load_inputs).

    Refused, naming the input: an empty document, a document that is not a mapping, a
    section that is not a mapping, an unknown name (with the closest known ones), a field
    in a section it does not belong to, a field given twice (in two places, or as a field
    and through its alias), and values of the wrong type (a bool or a string for a number).
    """
    if doc is None:
        raise InputError(
            field, source, "is empty: give at least one input (no file: the reference inputs)"
        )
    if not isinstance(doc, dict):
        raise InputError(field, source, "must hold a mapping of input names to values")
    doc = dict(doc)
    units = doc.pop("units", default_units)
    if units not in ("si", "paper"):
        raise InputError("units", units, f"in {source}: must be 'si' or 'paper'")
    if not doc:
        raise InputError(field, source, "gives no input (only its units)")
    flat: dict[str, Any] = {}
    where: dict[str, str] = {}  # field -> where it was given
    for key, value in doc.items():
        name = str(key)
        if name in SECTIONS:
            if not isinstance(value, dict):
                raise InputError(name, value, f"in {source}: a section must be a mapping of inputs")
            if not value:
                raise InputError(name, value, f"in {source}: the section is empty")
            items = [(str(k), v, f"in section {name}") for k, v in value.items()]
        else:
            items = [(name, value, "at the top level")]
        for k, v, place in items:
            if k not in FIELD_UNITS and k not in ALIASES:
                raise unknown_input(k, v, f" in {source} ({place})")
            section = place.removeprefix("in section ")
            if section in SECTIONS and k not in SECTIONS[section]:
                raise InputError(f"{section}.{k}", v, f"in {source}: belongs in section {_home(k)}")
            for f in ALIASES.get(k, (k,)):
                if f in where:
                    via = f" (through {k})" if k != f else ""
                    raise InputError(
                        f,
                        v,
                        f"in {source}: given twice, {where[f]} and {place}{via}; give it once",
                    )
                where[f] = place
            flat[k] = v
    return GraspInputs.from_mapping(flat, units=units)


def load_inputs(path: str | Path, *, default_units: str = "si", field: str = "file") -> GraspInputs:
    """Load a YAML input file.

    Layout: optional `units: si | paper` (default `default_units`), then parameters
    either flat or in the sections `hand`, `object`, `friction`, `simulation`, `start`
    (see SECTIONS), each field once. InputError names `field` for a file that cannot be
    read or parsed, else the offending input (inputs_from_document).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(field, str(p), f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(field, str(p), "is not UTF-8 text") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        msg = " ".join(str(exc).split())
        raise InputError(field, str(p), f"is not valid YAML ({msg})") from None
    return inputs_from_document(doc, str(p), default_units=default_units, field=field)
