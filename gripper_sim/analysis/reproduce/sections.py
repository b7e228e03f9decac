"""The values that fill the document's template blocks (templates/<section>.md).

Each `fill_<section>(ctx)` returns the mapping of one template's `${...}` placeholders:
tables as ready Markdown rows, sentences that depend on the results as short strings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ..options_study import options_section
from ..sweep import model_hash
from .notes import guidelines, observations
from .paper import paper_numbers
from .results import Analysis, crescent
from .rows_grasp import _shape_text
from .rows_size import headline_rows
from .runner import StudyRun
from .study import MM, conventional_base
from .text import _argmax, _cell_sgr, _cells, _g, _list, _lr_text, _p, _ref_inputs

__all__ = [
    "DocContext",
    "Fill",
    "fill_run",
    "fill_settings",
    "fill_headlines",
    "fill_reference",
    "fill_fig11",
    "fill_fig12",
    "fill_fig13",
    "fill_fig14",
    "fill_fig15",
    "fill_fig16",
    "fill_fig18",
    "fill_fig21",
    "fill_guidelines",
    "fill_observations",
    "fill_options",
]

Fill = Mapping[str, str]


@dataclass(frozen=True)
class DocContext:
    """What every section reads: the analysis and where its figures were written."""

    a: Analysis
    figures: Mapping[str, str]  # figure key -> file name
    fig_prefix: str  # figure directory relative to the document, with a trailing /
    figures_time: float | None  # s spent drawing the figures, if measured

    def img(self, key: str, alt: str) -> str:
        """The Markdown image of figure `key`, or "" when it was not drawn."""
        return f"![{alt}]({self.fig_prefix}{self.figures[key]})" if key in self.figures else ""


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _lines(items: list[str]) -> str:
    return "\n".join(items)


def _run_table(run: StudyRun) -> str:
    lines = [
        "| family | figure | points | computed | reused | grid step | wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for fam in run.families:
        steps = sorted({p.grid_over_S for p in fam.parts})
        lines.append(
            f"| {fam.key} | {fam.figure} | {fam.n_points} | {run.computed[fam.key]} | "
            f"{run.reused[fam.key]} | {', '.join(f'{s:g} S' for s in steps)} | "
            f"{run.timings[fam.key]:.1f} s |"
        )
    lines.append(
        f"| maps (Figs. 15, 21, 22, reference) | - | {len(run.maps)} | "
        f"{run.computed.get('maps', 0)} | {run.reused.get('maps', 0)} | "
        f"{run.config.fine_over_S:g} S | {run.timings.get('maps', 0.0):.1f} s |"
    )
    lines.append(
        f"| typical final configurations | - | {len(run.trials)} trials | - | - | - | "
        f"{run.timings.get('trials', 0.0):.1f} s |"
    )
    return _lines(lines)


def fill_run(ctx: DocContext) -> Fill:
    run = ctx.a.run
    c = run.config
    ft = ctx.figures_time
    previous = ""
    others = [r for r in run.previous_runs if r.get("mode") != c.mode]
    if others:
        prev = others[-1]
        la = prev.get("load_average") or [math.nan, math.nan]
        previous = (
            f"* Last `{prev.get('mode')}` run recorded in the same store: "
            f"{float(prev.get('wall_time', 0.0)):.0f} s ({prev.get('computed')} computed, "
            f"{prev.get('reused')} reused, finished {prev.get('finished')}, load average "
            f"{float(la[0]):.1f} to {float(la[1]):.1f}).\n"
        )
    return {
        "command": run.command or "gripper-sim reproduce",
        "mode": c.mode,
        "started": run.started,
        "model": model_hash(),
        "fig_prefix": ctx.fig_prefix,
        "wall": f"{run.wall_time:.0f}",
        "wall_min": f"{run.wall_time / 60:.1f}",
        "cpus": str(run.cpu_count),
        "executor": run.executor,
        "computed": str(sum(run.computed.values())),
        "reused": str(sum(run.reused.values())),
        "figures_time": ""
        if ft is None
        else f"; the figures and this document took {ft:.0f} s more (command total "
        f"{run.wall_time + ft:.0f} s)",
        "load0": f"{run.load_average[0]:.1f}",
        "load1": f"{run.load_average[1]:.1f}",
        "previous": previous,
        "run_table": _run_table(run),
    }


def fill_settings(ctx: DocContext) -> Fill:
    c = ctx.a.run.config
    return {
        "ref_inputs": _ref_inputs(),
        "fine_cells": _cells(c.fine_over_S, 0.4),
        "fine_cell_sgr": f"{_cell_sgr(c.fine_over_S):.5f}",
        "coarse_cells": _cells(c.coarse_over_S, 0.4),
        "coarse_cell_sgr": f"{_cell_sgr(c.coarse_over_S):.4f}",
        "paper_step": f"{paper_numbers().value('grid_step_over_S'):g}",
        "t_max_unit": f"{c.t_max_unit:g}",
        "omega_tolerance": f"{c.omega_tolerance:.0%}",
        "L_r": _list(c.L_r),
        "E_over_S": _list(c.E_over_S),
        "mu_S": _list(c.mu_S),
        "high_mu_F_r": f"{c.high_mu_F_r:g}",
        "high_mu_above": f"{c.high_mu_above:g}",
        "omega": _list(c.omega),
        "omega_mu_S": _list(c.omega_mu_S),
        "omega_L_r": _list(c.omega_L_r),
        "nylon_mu_S": f"{c.nylon_mu_S:g}",
        "nylon_omega": f"{c.nylon_omega:g}",
        "R_over_Rcrit": _list(c.R_over_Rcrit),
        "R_check_over_Rcrit": _list(c.R_check_over_Rcrit),
        "P_over_S": _list(c.P_over_S),
        "R_over_S": _list(c.R_over_S),
        "P_check_L_r": _list(c.P_check_L_r),
        "new_R_over_S": _list(c.new_R_over_S),
        "compare_R_over_S": _list(c.compare_R_over_S),
    }


def fill_headlines(ctx: DocContext) -> Fill:
    rows = [
        f"| {i} | {_md(row.result)} | {_md(row.paper)} | {_md(row.ours)} | "
        f"{_md(row.inputs)} | {_md(row.why)} |"
        for i, row in enumerate(headline_rows(ctx.a), 1)
    ]
    return {"paper": paper_numbers().title, "rows": _lines(rows)}


def fill_reference(ctx: DocContext) -> Fill:
    rows = []
    for k, res in ctx.a.ref.items():
        cn = res.counts
        rows.append(
            f"| {k} | {res.sgr:.4f} | {cn['enveloping']} | {cn['non_enveloping']} | "
            f"{cn['failed']} | {cn['interfering']} | {_p(res.mean_grasp_time, 3)} s | "
            f"{res.wall_time:.2f} s |"
        )
    return {"rows": _lines(rows), "img": ctx.img("reference", "reference maps")}


def fill_fig11(ctx: DocContext) -> Fill:
    a = ctx.a
    peaks = [
        f"* first_contact = {k}: peak SGR {max(p.peak):.4f} at L_r = {_lr_text(_argmax(p))}; "
        f"slowest mean grasp at L_r = {_g(a.fig11_slowest[k])}."
        for k, p in a.fig11.items()
    ]
    rows = [
        f"| {o.family} | {o.case} | {', '.join(f'{v:g}' for v in o.argmax)} | {o.peak:.4f} | "
        f"{'yes' if o.full_range else 'no'} |"
        for o in a.lr_optima
    ]
    return {"img": ctx.img("fig11", "Fig. 11"), "peaks": _lines(peaks), "rows": _lines(rows)}


def fill_fig12(ctx: DocContext) -> Fill:
    p = ctx.a.fig12
    rows = [
        f"| {v:g} | {s:.4f} | {', '.join(f'{x:g}' for x in arg) or '-'} | {_p(t, 2)} s |"
        for v, s, arg, t in zip(p.values, p.peak, p.argmax, p.time, strict=True)
    ]
    return {"img": ctx.img("fig12", "Fig. 12"), "rows": _lines(rows)}


def fill_fig13(ctx: DocContext) -> Fill:
    a = ctx.a
    p = a.fig13
    rows = [
        f"| {v:g} | {a.fig13_F_r.get(v, math.nan):g} | {s:.4f} | "
        f"{', '.join(f'{x:g}' for x in arg) or '-'} | {_p(t, 2)} s |"
        for v, s, arg, t in zip(p.values, p.peak, p.argmax, p.time, strict=True)
    ]
    return {"img": ctx.img("fig13", "Fig. 13"), "rows": _lines(rows)}


def fill_fig14(ctx: DocContext) -> Fill:
    curves = ctx.a.fig14
    rows = [
        f"| {om:g} | " + " | ".join(f"{cv.profile.peak[i]:.4f}" for cv in curves) + " |"
        for i, om in enumerate(curves[0].profile.values)
    ]
    rows.append(
        "| critical omega | "
        + " | ".join(
            (f"{cv.crit:g}" if cv.crit is not None else "n/a")
            + ("" if cv.crossing is None else f" (crossing {cv.crossing:.2f})")
            for cv in curves
        )
        + " |"
    )
    return {
        "img": ctx.img("fig14", "Fig. 14"),
        "columns": " | ".join(f"SGR, mu_S = {cv.mu_S:g}" for cv in curves),
        "rules": "---|" * len(curves),
        "rows": _lines(rows),
    }


def fill_fig15(ctx: DocContext) -> Fill:
    a = ctx.a
    return {
        "img": ctx.img("fig15", "Fig. 15"),
        "sgr": f"{a.nylon.sgr:.4f}",
        "enveloping": str(a.nylon.counts["enveloping"]),
        "shape": _shape_text(a.nylon_crescent),
        "reference_shape": _shape_text(crescent(a.ref["impulse"])),
    }


def fill_fig16(ctx: DocContext) -> Fill:
    a = ctx.a
    rr = a.fig16
    rc = a.r_crit_over_s
    above_text = ""
    above = [(x, v) for x, v in zip(rr.r_over_s, rr.sgr, strict=True) if x > rc + 1e-12]
    if above and max(v for _, v in above) > 0:
        k_best = max(range(len(above)), key=lambda i: (above[i][1], -i))
        xb, vb = above[k_best]
        where = (
            "the first radius tried above R_crit"
            if k_best == 0
            else f"the radius number {k_best + 1} above R_crit"
        )
        above_text = (
            f"Above R_crit, SGR is highest at R = {xb:.3g} S = {xb / rc:.3g} R_crit "
            f"(SGR {vb:.4f}), {where}; the paper: 'a maximum for an object radius that is "
            "just above a critical radius'.\n"
        )
    rows = [
        f"| {x / rc:.3g} | {x:.3g} | {s:.4f} |" for x, s in zip(rr.r_over_s, rr.sgr, strict=True)
    ]
    return {
        "img": ctx.img("fig16", "Fig. 16"),
        "r_crit": f"{rc:g}",
        "r_min": f"{rr.r_min:.3g}",
        "r_max": f"{rr.r_max:.3g}",
        "q": f"{rr.q / math.pi:.3f}",
        "above": above_text,
        "rows": _lines(rows),
    }


def fill_fig18(ctx: DocContext) -> Fill:
    a = ctx.a
    E = conventional_base().E_1 / 0.4
    rows = []
    for pk in sorted(a.fig18):
        rng = a.fig18[pk]
        rows.append(
            f"| {pk:g} | {max(0.0, (pk - 2 * E) / 2):.3g} | {max(rng.sgr):.4f} | "
            f"{rng.r_min:.3g}-{rng.r_max:.3g} S | {rng.q / math.pi:.3f} |"
        )
    return {
        "img18": ctx.img("fig18", "Fig. 18"),
        "img19": ctx.img("fig19", "Fig. 19"),
        "rows": _lines(rows),
    }


def fill_fig21(ctx: DocContext) -> Fill:
    a = ctx.a
    run = a.run
    radii = run.config.compare_R_over_S
    rows = []
    for rad in radii:
        cells = []
        for k in (f"conventional_R{rad:g}", f"new_R{rad:g}"):
            tr = run.trials.get(k)
            desc = "every start interferes"
            if tr is not None:
                desc = (
                    f"{tr.outcome.replace('_', '-')}, {'+'.join(tr.contacts) or 'no contact'}"
                    f", final centre ({tr.x[-1] * MM:.0f}, {tr.y[-1] * MM:.0f}) mm"
                )
            cells += [f"{run.maps[k].sgr:.4f}", desc]
        rows.append(f"| {rad:g} | " + " | ".join(cells) + " |")
    ratios = []
    for rad in radii:
        sc, sn = run.maps[f"conventional_R{rad:g}"].sgr, run.maps[f"new_R{rad:g}"].sgr
        ratios.append(
            f"R = {rad:g} S: new {sn:.3f} vs conventional {sc:.3f} ("
            + (f"{sn / sc:.2f} x" if sc > 0 else "conventional has none")
            + ")"
        )
    images = "".join(ctx.img(f"fig21_{rad:g}", f"Fig. 21, R = {rad:g} S") + "\n\n" for rad in radii)
    ranges = [
        f"| {name} | {rng.r_min:.3g} S | {rng.r_max:.3g} S | {rng.q / math.pi:.3f} |"
        for name, rng in (
            ("conventional (P = 0.2 S)", a.fig16),
            ("new (P = 2E = 0.04 S)", a.new_design),
        )
    ]
    return {
        "rows": _lines(rows),
        "ratios": "; ".join(ratios),
        "images": images,
        "ranges": _lines(ranges),
        "img22": ctx.img("fig22", "Fig. 22"),
    }


def fill_guidelines(ctx: DocContext) -> Fill:
    return {"guidelines": _lines([f"* {g}" for g in guidelines(ctx.a)])}


def fill_options(ctx: DocContext) -> Fill:
    """Link end shapes and finger interference, at the run's grid steps."""
    return {"options": _lines(options_section(ctx.a.run.config))}


def fill_observations(ctx: DocContext) -> Fill:
    return {"observations": _lines([f"* {note}" for note in observations(ctx.a)])}
