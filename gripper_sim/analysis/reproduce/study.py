"""The study's definition: value lists, hands, families of sweeps and map cases."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from ...model.params import GraspInputs
from ..sweep import (
    Axis,
    SweepPoint,
    SweepSpec,
    make_point,
    nice,
)

__all__ = [
    "MM",
    "RUNS_FILE",
    "MAPS_DIR",
    "StudyConfig",
    "FULL",
    "QUICK",
    "Part",
    "Family",
    "MapCase",
    "conventional_base",
    "new_design_base",
    "t_max_for",
    "study_families",
    "map_cases",
]

MM = 1.0e3  # mm per m
RUNS_FILE = "runs.json"
MAPS_DIR = "maps"


def _f(v: Any) -> float:
    return float(v) if isinstance(v, int | float) else math.nan


def _seq(a: float, b: float, step: float) -> tuple[float, ...]:
    n = math.floor((b - a) / step + 1e-9) + 1
    return tuple(nice(a + i * step) for i in range(n))


# --------------------------------------------------------------------------- definition
@dataclass(frozen=True)
class StudyConfig:
    """Grid steps (fractions of S) and value lists of every figure of the study."""

    mode: str
    fine_over_S: float  # headline numbers (the paper's Delta = 0.0125 S)
    coarse_over_S: float  # large families
    L_r: tuple[float, ...]  # Figs. 11-13 (0.05 to 1.00)
    E_over_S: tuple[float, ...]  # Fig. 12 (0 to 0.06)
    mu_S: tuple[float, ...]  # Fig. 13 (0 to 1)
    omega: tuple[float, ...]  # Fig. 14, rad/s
    omega_mu_S: tuple[float, ...]  # Fig. 14 curves
    omega_L_r: tuple[float, ...]  # Fig. 14: the peak is taken over these L_r
    R_over_Rcrit: tuple[float, ...]  # Fig. 16, conventional hand
    R_check_over_Rcrit: tuple[float, ...]  # the L_r optimum at other R (section 6.3.1)
    P_over_S: tuple[float, ...]  # Figs. 18-19
    R_over_S: tuple[float, ...]  # Figs. 18-19
    P_check_L_r: tuple[float, ...]  # the L_r optimum at other P (section 6.3.2)
    new_R_over_S: tuple[float, ...]  # the new design's radius range (Figs. 20, 22)
    compare_R_over_S: tuple[float, ...] = (0.15, 0.10, 0.05)  # Fig. 21
    omega_tolerance: float = 0.02  # critical omega: SGR within this fraction of its max
    nylon_mu_S: float = 0.56  # section 6.2.5
    nylon_omega: float = 0.8  # rad/s
    high_mu_above: float = 0.8  # Fig. 13: F_r = high_mu_F_r for mu_S above this
    high_mu_F_r: float = 0.8
    t_max_unit: float = 10.0  # s: the time cap at omega = 1 rad/s (engine default)


FULL = StudyConfig(
    mode="full",
    fine_over_S=0.0125,
    coarse_over_S=0.025,
    L_r=_seq(0.05, 1.0, 0.05),
    E_over_S=(0.0, 0.0025, 0.005, *_seq(0.01, 0.06, 0.01)),
    mu_S=(0.0, 0.1, 0.2, 0.31, 0.4, 0.5, 0.56, 0.6, 0.7, 0.8, 0.9, 1.0),
    omega=(0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0, 3.0),
    omega_mu_S=(0.31, 0.56, 0.8),
    omega_L_r=(0.75, 0.8, 0.85),
    R_over_Rcrit=(0.125, 0.5, 0.9, *_seq(1.0, 3.5, 0.1)),
    R_check_over_Rcrit=(1.25, 1.75, 2.25, 2.75),
    P_over_S=(0.04, 0.08, 0.12, 0.16, 0.2),
    R_over_S=_seq(0.01, 0.29, 0.02),
    P_check_L_r=_seq(0.5, 1.0, 0.05),
    new_R_over_S=_seq(0.01, 0.3, 0.01),
)

QUICK = StudyConfig(
    mode="quick",
    fine_over_S=0.025,
    coarse_over_S=0.05,
    L_r=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 1.0),
    E_over_S=(0.0, 0.005, 0.02, 0.04, 0.06),
    mu_S=(0.0, 0.2, 0.31, 0.56, 0.8, 0.9, 1.0),
    omega=(0.3, 0.6, 0.8, 1.0, 1.5, 2.0),
    omega_mu_S=(0.31, 0.56, 0.8),
    omega_L_r=(0.75, 0.85),
    R_over_Rcrit=(0.25, 0.75, *_seq(1.0, 3.5, 0.25)),
    R_check_over_Rcrit=(1.5, 2.5),
    P_over_S=(0.04, 0.12, 0.2),
    R_over_S=_seq(0.01, 0.29, 0.04),
    P_check_L_r=(0.6, 0.7, 0.75, 0.8, 0.85, 0.9),
    new_R_over_S=_seq(0.01, 0.29, 0.04),
)


@dataclass(frozen=True)
class Part:
    """One cross-product sweep of a family, stored in its own directory."""

    key: str
    base: GraspInputs
    axes: tuple[Axis, ...]
    grid_over_S: float

    @property
    def grid_step(self) -> float:
        return self.grid_over_S * self.base.S

    def spec(self) -> SweepSpec:
        return SweepSpec(self.base, self.axes, self.grid_step)


@dataclass(frozen=True)
class Family:
    """The sweeps behind one figure (or one check of a statement of the paper)."""

    key: str
    figure: str
    title: str
    parts: tuple[Part, ...]

    @property
    def n_points(self) -> int:
        return sum(p.spec().n_points for p in self.parts)


@dataclass(frozen=True)
class MapCase:
    """One hand whose start-by-start map is kept: `values` applied to `base`."""

    key: str
    title: str
    base: GraspInputs
    values: tuple[tuple[str, float], ...]
    grid_over_S: float

    def point(self) -> SweepPoint:
        return make_point(self.base, self.values, self.grid_over_S * self.base.S)


def conventional_base() -> GraspInputs:
    """Table 2: P = 0.2 S, L_r = 0.75, E = 0.02 S, R = R_char = 0.1 S, S = 400 mm."""
    return GraspInputs()


def new_design_base() -> GraspInputs:
    """The new design of Fig. 20 at the same span: P = 2E, L_r = 0.75 (E = 0.02 S)."""
    ref = GraspInputs()
    e_over_s = ref.E_1 / ref.S
    return GraspInputs.normalised(
        S=ref.S,
        L_r=ref.L_r,
        E_over_S=e_over_s,
        P_over_S=2.0 * e_over_s,
        R_over_S=ref.R / ref.S,
        F_r=0.4,
    )


def t_max_for(omega: float, unit: float = 10.0) -> float:
    """Time cap at joint speed omega: `unit` s at 1 rad/s, scaled by 1/omega below it."""
    return unit * max(1.0, 1.0 / omega)


def _axis(name: str, values: Iterable[float]) -> Axis:
    return Axis(name, tuple(nice(float(v)) for v in values))


def study_families(config: StudyConfig) -> tuple[Family, ...]:
    """Every sweep of the study, in the order they run."""
    c = config
    ref = conventional_base()
    fine, coarse = c.fine_over_S, c.coarse_over_S
    lr = _axis("L_r", c.L_r)
    low = [m for m in c.mu_S if m <= c.high_mu_above]
    high = [m for m in c.mu_S if m > c.high_mu_above]
    fig13 = [Part(f"F_r_{ref.F_r:g}", ref, (_axis("mu_S", low), lr), coarse)] if low else []
    if high:
        fig13.append(
            Part(
                f"F_r_{c.high_mu_F_r:g}",
                ref.replace(F_r=c.high_mu_F_r),
                (_axis("mu_S", high), lr),
                coarse,
            )
        )
    fig14 = tuple(
        Part(
            f"omega_{w:g}",
            ref.replace(t_max=t_max_for(w, c.t_max_unit)),
            (_axis("omega", (w,)), _axis("mu_S", c.omega_mu_S), _axis("L_r", c.omega_L_r)),
            fine,
        )
        for w in c.omega
    )
    new = new_design_base()
    return (
        Family(
            "fig11_L_r",
            "Fig. 11",
            "SGR and mean grasp time vs L_r",
            (
                Part("impulse", ref, (lr,), fine),
                Part("paper", ref.replace(first_contact="paper"), (lr,), fine),
            ),
        ),
        Family(
            "fig12_E",
            "Fig. 12",
            "peak SGR vs the offset E (E_1 = E_2 = P_O)",
            (Part("all", ref, (_axis("E_over_S", c.E_over_S), lr), coarse),),
        ),
        Family("fig13_mu_S", "Fig. 13", "peak SGR and grasp time vs mu_S", tuple(fig13)),
        Family("fig14_omega", "Fig. 14", "SGR vs omega for several mu_S", fig14),
        Family(
            "fig16_R",
            "Fig. 16",
            "SGR vs R / R_crit, conventional hand",
            (Part("L_r_0.75", ref, (_axis("R_over_Rcrit", c.R_over_Rcrit),), fine),),
        ),
        Family(
            "fig16_R_L_r",
            "Sec. 6.3.1",
            "the L_r optimum at other radii",
            (Part("all", ref, (_axis("R_over_Rcrit", c.R_check_over_Rcrit), lr), coarse),),
        ),
        Family(
            "fig18_P_R",
            "Figs. 18-19",
            "SGR vs P and R at L_r = 0.75",
            (
                Part(
                    "all", ref, (_axis("P_over_S", c.P_over_S), _axis("R_over_S", c.R_over_S)), fine
                ),
            ),
        ),
        Family(
            "fig18_P_L_r",
            "Sec. 6.3.2",
            "the L_r optimum at other palm widths",
            (
                Part(
                    "all", ref, (_axis("P_over_S", c.P_over_S), _axis("L_r", c.P_check_L_r)), coarse
                ),
            ),
        ),
        Family(
            "fig20_new_R",
            "Figs. 20, 22",
            "the new design P = 2E: SGR vs R",
            (Part("P_2E", new, (_axis("R_over_S", c.new_R_over_S),), fine),),
        ),
    )


def map_cases(config: StudyConfig) -> tuple[MapCase, ...]:
    """The hands whose maps are drawn: reference (both first-contact readings), nylon,
    and the conventional and new designs at the radii of Fig. 21."""
    c = config
    ref = conventional_base()
    new = new_design_base()
    cases = [
        MapCase(
            "reference_impulse",
            "reference inputs (Table 2), first_contact = impulse",
            ref,
            (),
            c.fine_over_S,
        ),
        MapCase(
            "reference_paper",
            "reference inputs (Table 2), first_contact = paper",
            ref.replace(first_contact="paper"),
            (),
            c.fine_over_S,
        ),
        MapCase(
            "nylon",
            f"nylon: mu_S = {c.nylon_mu_S:g}, omega = {c.nylon_omega:g} rad/s",
            ref.replace(t_max=t_max_for(c.nylon_omega, c.t_max_unit)),
            (("mu_S", c.nylon_mu_S), ("omega", c.nylon_omega)),
            c.fine_over_S,
        ),
    ]
    for r in c.compare_R_over_S:
        cases.append(
            MapCase(
                f"conventional_R{r:g}",
                f"conventional design, R = {r:g} S",
                ref,
                (("R_over_S", r),),
                c.fine_over_S,
            )
        )
        cases.append(
            MapCase(
                f"new_R{r:g}",
                f"new design (P = 2E), R = {r:g} S",
                new,
                (("R_over_S", r),),
                c.fine_over_S,
            )
        )
    return tuple(cases)
