"""Design guidelines computed from the evaluated points (sign tests along each quantity)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Literal

from ..sweep import (
    display_unit,
    from_si,
    make_point,
    quantity,
)
from .settings import Evaluation, Guideline, OptimizeResult, neighbour_steps, sign_test

__all__ = ["design_guidelines"]


# --------------------------------------------------------------------------- guidelines
def _fmt(name: str, v: float, units: str = "si") -> str:
    q = quantity(name)
    shown = from_si(q, v, units)
    u = display_unit(q, units)
    return f"{name} = {shown:.4g}" + (f" {u}" if u else "")


def _num(name: str, v: float, units: str = "si") -> str:
    return _fmt(name, v, units).split(" = ", 1)[1]


def _adjacent(
    evals: Sequence[Evaluation],
    axis: str,
    metric: Callable[[Evaluation], float],
    side: Literal["all", "below", "above"] = "all",
    at: float = 0.0,
) -> tuple[int, int, int]:
    """(up, down, equal) over adjacent exploration points along `axis` (others fixed);
    `side` below / above: only the pairs at or below / at or above `at`."""

    def keep(a: float, b: float) -> bool:
        return side == "all" or (b <= at if side == "below" else a >= at)

    return neighbour_steps(
        evals,
        lambda e: e.value(axis),
        lambda e: tuple((n, v) for n, v in e.values if n != axis),
        metric,
        keep,
    )


def _counts(up: int, down: int, eq: int, p: float) -> str:
    return f"{up} up, {down} down, {eq} equal; sign test p = {p:.3g}"


def _span_of(result: OptimizeResult, e: Evaluation) -> float:
    return make_point(result.base, e.values, e.grid_step).inputs.S


def design_guidelines(result: OptimizeResult, units: str = "si") -> tuple[Guideline, ...]:
    """Statements like section 6.2.5, each computed from the evaluated points."""
    st = result.settings
    best = result.best
    bds = result.bounds
    out: list[Guideline] = []
    where = ", ".join(_fmt(b.name, best.value(b.name), units) for b in bds)
    mgt = best.mean_grasp_time
    tt = "no successful grasp" if math.isnan(mgt) else f"mean grasp time {mgt:.3f} s"
    tie = f"; {result.ties} other evaluated point(s) at this grid step tie" if result.ties else ""
    cell = best.grid_step**2 / (0.125 * math.pi * _span_of(result, best) ** 2)
    out.append(
        Guideline(
            "",
            "optimum",
            (
                f"SGR is highest at {where}: SGR = {best.sgr:.4f} ({tt}; grid step "
                f"{best.grid_step * 1e3:.2f} mm, where one grid cell is SGR {cell:.4f}{tie})."
            ),
            {"sgr": best.sgr, "values": dict(best.values), "ties": result.ties, "cell": cell},
        )
    )
    explore = [e for e in result.evaluations if e.stage == "explore"]
    fine = [e for e in result.evaluations if e.fine]
    tied = [e for e in fine if e.sgr == best.sgr]
    step_note = (
        f"exploration lattice at grid step {explore[0].grid_step * 1e3:.2f} mm"
        if explore
        else "exploration lattice"
    )
    for b in bds:
        v = best.value(b.name)
        if b.name == "L_r":
            if v >= 1.0:
                text = "SGR is highest with no upper links (L_r = 1)."
            else:
                text = (
                    f"The lower-to-upper link ratio that maximises SGR is about "
                    f"{v / (1.0 - v):.2g}:1 (L_r = {v:.3g})."
                )
            out.append(Guideline(b.name, "ratio", text, {"L_r": v}))
        tied_v = sorted({e.value(b.name) for e in tied})
        if len(tied_v) > 1:
            lower = [
                e for e in fine if tied_v[0] < e.value(b.name) < tied_v[-1] and e.sgr < best.sgr
            ]
            shown = ", ".join(_num(b.name, t, units) for t in tied_v[:6])
            more = f" and {len(tied_v) - 6} more" if len(tied_v) > 6 else ""
            gap = (
                (
                    f"; {len(lower)} evaluated point(s) between them are lower, so the "
                    "tie is grid noise rather than a plateau"
                )
                if lower
                else ""
            )
            out.append(
                Guideline(
                    b.name,
                    "range",
                    (
                        f"The best SGR ({best.sgr:.4f}) is reached at {len(tied_v)} values of "
                        f"{b.name}: {shown}{more}{gap}."
                    ),
                    {"values": tied_v, "lower_between": len(lower)},
                )
            )
        at_edge = "lower" if v <= b.lo else "upper" if v >= b.hi else ""
        if at_edge:
            out.append(
                Guideline(
                    b.name,
                    "range",
                    (
                        f"The optimum lies at the {at_edge} end of the searched range of {b.name} "
                        f"([{_num(b.name, b.lo, units)}, {_num(b.name, b.hi, units)}]): "
                        "the maximum "
                        "may lie beyond it."
                    ),
                    {"edge": at_edge},
                )
            )
        up, down, eq = _adjacent(explore, b.name, lambda e: e.sgr)
        p = sign_test(up, down)
        data: dict[str, Any] = {"up": up, "down": down, "equal": eq, "p": p}
        if at_edge and p < st.alpha:
            # a trend over the whole range is only stated when the optimum is at an end
            verb = "rises" if up > down else "falls"
            out.append(
                Guideline(
                    b.name,
                    "trend",
                    (
                        f"SGR {verb} as {b.name} grows over the searched range "
                        f"({_counts(up, down, eq, p)}; adjacent points of the {step_note})."
                    ),
                    data,
                )
            )
        else:
            u1, d1, e1 = _adjacent(explore, b.name, lambda e: e.sgr, "below", v)
            u2, d2, e2 = _adjacent(explore, b.name, lambda e: e.sgr, "above", v)
            p1, p2 = sign_test(u1, d1), sign_test(u2, d2)
            parts = []
            if p1 < st.alpha:
                verb = "rises" if u1 > d1 else "falls"
                parts.append(
                    f"{verb} as {b.name} grows up to the optimum ({_counts(u1, d1, e1, p1)})"
                )
            if p2 < st.alpha:
                verb = "falls" if d2 > u2 else "rises"
                parts.append(f"{verb} beyond it ({_counts(u2, d2, e2, p2)})")
            data.update(below=[u1, d1, e1, p1], above=[u2, d2, e2, p2])
            if parts:
                out.append(
                    Guideline(b.name, "trend", (f"SGR {' and '.join(parts)} ({step_note})."), data)
                )
            else:
                out.append(
                    Guideline(
                        b.name,
                        "trend",
                        (
                            f"No significant trend of SGR with {b.name} at alpha = {st.alpha:g} "
                            f"({_counts(up, down, eq, p)}; below the optimum {u1} up / {d1} down, "
                            f"above it {u2} up / {d2} down; {step_note})."
                        ),
                        data,
                    )
                )
        tu, td, te = _adjacent(explore, b.name, lambda e: e.mean_grasp_time)
        tp = sign_test(tu, td)
        if tp < st.alpha:
            verb = "rises" if tu > td else "falls"
            out.append(
                Guideline(
                    b.name,
                    "time",
                    (
                        f"The mean successful grasp time {verb} as {b.name} grows "
                        f"({_counts(tu, td, te, tp)}; {step_note})."
                    ),
                    {"up": tu, "down": td, "equal": te, "p": tp},
                )
            )
        timed = [e for e in explore if not math.isnan(e.mean_grasp_time)]
        if len(bds) == 1 and len(timed) >= 3:
            slow = max(timed, key=lambda e: e.mean_grasp_time)
            out.append(
                Guideline(
                    b.name,
                    "time",
                    (
                        f"The slowest mean successful grasp of the exploration points is at "
                        f"{_fmt(b.name, slow.value(b.name), units)} ({slow.mean_grasp_time:.3f} s)."
                    ),
                    {"at": slow.value(b.name), "time": slow.mean_grasp_time},
                )
            )
    return tuple(out)
