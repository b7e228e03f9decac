"""The physics options against the paper: link end shapes and finger interference.

For each combination of link end shape (round, square) and finger interference (off, on)
the study computes the reference SGR, the L_r optimum (Fig. 11's peak), the radius range
and Q_grasp of the conventional hand (Fig. 16, with the SGR below R_crit) and the shape
of the nylon scenario's region (Fig. 15), and renders them as one section of
docs/REPRODUCTION.md. Discrete modelling choices, reported side by side: nothing is tuned.

`options_section(config)` is the one hook the reproduction document calls; run alone:
`python -m gripper_sim.analysis.options_study [--mode full|quick|tiny]` prints the section.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..model.params import GraspInputs
from .sgr import compute_sgr, q_grasp

if TYPE_CHECKING:
    from .reproduce import StudyConfig

__all__ = [
    "COMBINATIONS",
    "OptionsSettings",
    "CombinationResult",
    "settings_for",
    "run_options",
    "render_options",
    "options_section",
]

#: (label, end shape of both link pairs, finger interference)
COMBINATIONS: tuple[tuple[str, str, str], ...] = (
    ("round, interference off (default)", "round", "off"),
    ("square, interference off", "square", "off"),
    ("round, interference on", "round", "on"),
    ("square, interference on", "square", "on"),
)

PAPER_SGR_REF = 0.105  # Eq. 23 at the reference inputs
PAPER_LR_OPT = 0.75
PAPER_R_MAX_OVER_S = 0.26  # section 6.3.1 (section 7 says about 0.2 S)
PAPER_Q_GRASP_OVER_PI = 0.18
PAPER_R_CRIT_OVER_S = 0.08


@dataclass(frozen=True)
class OptionsSettings:
    """Grid steps (fractions of S) and the values tried."""

    fine_over_S: float  # reference SGR
    coarse_over_S: float  # L_r and radius sweeps, nylon map
    L_r: tuple[float, ...]
    R_over_S: tuple[float, ...]
    nylon_mu_S: float = 0.56
    nylon_omega: float = 0.8  # rad/s


@dataclass(frozen=True)
class CombinationResult:
    """Everything measured for one combination."""

    label: str
    sgr_ref: float
    lr_sgr: tuple[float, ...]
    r_sgr: tuple[float, ...]
    nylon_sgr: float
    nylon_shape: str
    wall_time: float  # s

    def lr_optimum(self, values: Sequence[float]) -> float:
        best = max(self.lr_sgr)
        return float(values[self.lr_sgr.index(best)])


def settings_for(config: StudyConfig) -> OptionsSettings:
    """The options study at the reproduction run's own grid steps."""
    lr = tuple(v for v in config.L_r if 0.5 <= v <= 0.95) or tuple(config.L_r)
    r_crit = PAPER_R_CRIT_OVER_S
    radii = sorted({round(f * r_crit, 4) for f in config.R_over_Rcrit})
    return OptionsSettings(config.fine_over_S, config.coarse_over_S, lr, tuple(radii))


def _inputs(shape: str, interference: str, **changes: Any) -> GraspInputs:
    return GraspInputs().replace(
        end_shape_lower=shape, end_shape_upper=shape, finger_interference=interference, **changes
    )


def _normalised(shape: str, interference: str, **kw: Any) -> GraspInputs:
    ref = GraspInputs()
    return GraspInputs.normalised(
        S=ref.S,
        E_over_S=ref.E_1 / ref.S,
        end_shape_lower=shape,
        end_shape_upper=shape,
        finger_interference=interference,
        **kw,
    )


def run_options(
    settings: OptionsSettings, log: Callable[[str], None] | None = None
) -> list[CombinationResult]:
    """Run every grid of the study (all cores)."""
    from .reproduce import crescent, t_max_for

    out = []
    for label, shape, interference in COMBINATIONS:
        t0 = time.perf_counter()
        ref = _inputs(shape, interference)
        fine = settings.fine_over_S * ref.S
        coarse = settings.coarse_over_S * ref.S
        sgr_ref = compute_sgr(ref, fine).sgr
        lr = tuple(
            compute_sgr(_normalised(shape, interference, L_r=v), coarse).sgr for v in settings.L_r
        )
        rr = tuple(
            compute_sgr(_normalised(shape, interference, R_over_S=v), coarse).sgr
            for v in settings.R_over_S
        )
        nylon = compute_sgr(
            _inputs(
                shape,
                interference,
                mu_S=settings.nylon_mu_S,
                omega=settings.nylon_omega,
                t_max=t_max_for(settings.nylon_omega),
            ),
            coarse,
        )
        shape_name = crescent(nylon).shape
        res = CombinationResult(
            label, sgr_ref, lr, rr, nylon.sgr, shape_name, time.perf_counter() - t0
        )
        if log is not None:
            log(f"options study: {label}: SGR_ref {sgr_ref:.4f} ({res.wall_time:.0f} s)")
        out.append(res)
    return out


def _range(settings: OptionsSettings, r: CombinationResult) -> tuple[float, float, float, float]:
    """(Q_grasp / pi, R_min / S, R_max / S, the largest SGR below R_crit)."""
    q, lo, hi = q_grasp(settings.R_over_S, r.r_sgr)
    below = [s for v, s in zip(settings.R_over_S, r.r_sgr, strict=True) if v < PAPER_R_CRIT_OVER_S]
    return q / math.pi, lo, hi, max(below, default=math.nan)


def _distance(settings: OptionsSettings, r: CombinationResult) -> float:
    """Sum of the relative misses of the four headline numbers (for the ranking only)."""
    q, _, hi, _ = _range(settings, r)
    return (
        abs(r.sgr_ref - PAPER_SGR_REF) / PAPER_SGR_REF
        + abs(r.lr_optimum(settings.L_r) - PAPER_LR_OPT) / PAPER_LR_OPT
        + abs(hi - PAPER_R_MAX_OVER_S) / PAPER_R_MAX_OVER_S
        + abs(q - PAPER_Q_GRASP_OVER_PI) / PAPER_Q_GRASP_OVER_PI
    )


def render_options(
    settings: OptionsSettings,
    results: Sequence[CombinationResult],
    source: str = "this reproduction run",
) -> list[str]:
    """The section's Markdown lines; `source` names what computed them."""
    out: list[str] = []
    w = out.append
    w("## Physics options: link end shapes and finger interference")
    w("")
    w(
        "The paper does not print the shape of the link ends, and its study ran with the "
        "program's finger interference checks off (section 5). docs/MODEL.md (Options) "
        "defines both choices; here each combination runs the same grids: the reference "
        f"SGR at Delta = {settings.fine_over_S:g} S, the L_r sweep, the radius sweep of "
        f"Fig. 16 and the nylon map of Fig. 15 (mu_S = {settings.nylon_mu_S:g}, omega = "
        f"{settings.nylon_omega:g} rad/s) at Delta = {settings.coarse_over_S:g} S. "
        f"`square` applies to both link pairs. Computed by {source}."
    )
    w("")
    w(
        "| combination | SGR at the reference | L_r optimum | R with SGR > 0 (/ S) | "
        "Q_grasp / pi | largest SGR below R_crit | Fig. 15 region | sum of relative misses "
        "| time |"
    )
    w("|---|---|---|---|---|---|---|---|---|")
    w(
        f"| paper | {PAPER_SGR_REF:g} | about {PAPER_LR_OPT:g} | {PAPER_R_CRIT_OVER_S:g} to "
        f"about {PAPER_R_MAX_OVER_S:g} | about {PAPER_Q_GRASP_OVER_PI:g} | 0 (Fig. 17) | "
        "crescent | 0 | |"
    )
    for r in results:
        q, lo, hi, below = _range(settings, r)
        span = f"{lo:g} to {hi:g}" if hi > 0 else "none"
        w(
            f"| {r.label} | {r.sgr_ref:.4f} | {r.lr_optimum(settings.L_r):g} | {span} | "
            f"{q:.3f} | {below:.4f} | {r.nylon_shape} (SGR {r.nylon_sgr:.3f}) | "
            f"{_distance(settings, r):.3f} | {r.wall_time:.0f} s |"
        )
    w("")
    w("SGR over L_r (" + ", ".join(f"{v:g}" for v in settings.L_r) + "):")
    w("")
    for r in results:
        w(f"* {r.label}: " + ", ".join(f"{s:.3f}" for s in r.lr_sgr))
    w("")
    w("SGR over R / S (" + ", ".join(f"{v:g}" for v in settings.R_over_S) + "):")
    w("")
    for r in results:
        w(f"* {r.label}: " + ", ".join(f"{s:.3f}" for s in r.r_sgr))
    w("")
    best = min(results, key=lambda r: _distance(settings, r))
    base = results[0]
    w(
        f"Closest to the paper's headline numbers (smallest sum of the relative misses of "
        f"the reference SGR, the L_r optimum, R_max and Q_grasp, the table's next-to-last "
        f"column): **{best.label}**. Below, what each combination changes of the paper's "
        "statements against the default (R_crit: no enveloping grasp below it, Eq. 24 and "
        "Fig. 17; Q_grasp, Eq. 22; the crescent of Fig. 15; the L_r optimum)."
    )
    w("")
    q0, lo0, hi0, below0 = _range(settings, base)
    for r in results[1:]:
        q, lo, hi, below = _range(settings, r)
        changes = []
        if (below > 0.0) != (below0 > 0.0):
            changes.append(
                "R_crit: "
                + (
                    "no grasp below R_crit, as Fig. 17 argues"
                    if below <= 0.0
                    else "grasps appear below R_crit"
                )
            )
        if abs(q - q0) > 1e-12:
            changes.append(
                f"Q_grasp {q0:.3f} pi -> {q:.3f} pi (R with SGR > 0: {lo0:g}-{hi0:g} S -> "
                f"{lo:g}-{hi:g} S)"
            )
        if r.nylon_shape != base.nylon_shape:
            changes.append(f"Fig. 15 region {base.nylon_shape} -> {r.nylon_shape}")
        if r.lr_optimum(settings.L_r) != base.lr_optimum(settings.L_r):
            changes.append(
                f"L_r optimum {base.lr_optimum(settings.L_r):g} -> {r.lr_optimum(settings.L_r):g}"
            )
        text = "; ".join(changes) if changes else "none of R_crit, Q_grasp, Fig. 15, L_r optimum"
        w(f"* {r.label} against the default: {text}.")
    w("")
    return out


def options_section(config: StudyConfig) -> list[str]:
    """The hook of the reproduction document: run the study at the run's grid steps."""
    settings = settings_for(config)
    return render_options(settings, run_options(settings))


def main(argv: Sequence[str] | None = None) -> None:
    """Print the section (the study alone, without the rest of the reproduction)."""
    from .reproduce import FULL, QUICK

    configs = {"full": FULL, "quick": QUICK}
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", default="quick", choices=sorted(configs))
    parser.add_argument("--L_r", type=float, nargs="*", help="override the L_r values")
    parser.add_argument("--R_over_S", type=float, nargs="*", help="override the radii / S")
    args = parser.parse_args(argv)
    s = settings_for(configs[args.mode])
    s = OptionsSettings(
        s.fine_over_S,
        s.coarse_over_S,
        tuple(args.L_r) if args.L_r else s.L_r,
        tuple(args.R_over_S) if args.R_over_S else s.R_over_S,
    )
    results = run_options(s, log=lambda m: print(m, flush=True))
    args_text = " ".join(sys.argv[1:] if argv is None else argv)
    source = f"`python -m gripper_sim.analysis.options_study {args_text}`"
    print("\n".join(render_options(s, results, source)))


if __name__ == "__main__":
    main()
