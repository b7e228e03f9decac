"""CSV export of a simulated grasp: one row per time step (row 0 = the start).

The header names every column with its unit, SI throughout, plus the paper angles alpha in
degrees for reading by eye:

    t_s,
    alpha_A_deg .. alpha_D_deg     paper angles (docs/MODEL.md section 1)
    q_A_rad .. q_D_rad             closing-positive joint coordinates
    qd_A_radps .. qd_D_radps       realised joint speeds
    effort_A_Nm .. effort_D_Nm     closing-positive resisting joint torques
    x_m, y_m, theta_rad            object pose in frame `palm`
    vx_mps, vy_mps, omega_radps    object twist
    contact                        the 5-bit CONTACT variable (bit 0 A .. bit 4 palm), int
    contact_bodies                 the same as names joined by "+" ("A+B"), "none" if empty
    routine                        the routine that ran in the step ending at this row
    phase_1, phase_2               drive phase of finger 1 (A, C) and finger 2 (B, D)
    fn_A_N .. fn_palm_N            normal force on the object from each body
    ft_A_N .. ft_palm_N            tangential force on the object (along t = z x n)

Floats are written in Python's shortest round-trip form, so reading the file back gives
the engine's numbers bit for bit.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

from .engine import PHASES, ROUTINES, contact_bodies
from .params import BODY_NAMES

if TYPE_CHECKING:
    from .engine import Trial

__all__ = ["CSV_COLUMNS", "write_trial_csv"]

_J = ("A", "B", "C", "D")

#: Column names of `write_trial_csv`, in order.
CSV_COLUMNS: tuple[str, ...] = (
    "t_s",
    *(f"alpha_{j}_deg" for j in _J),
    *(f"q_{j}_rad" for j in _J),
    *(f"qd_{j}_radps" for j in _J),
    *(f"effort_{j}_Nm" for j in _J),
    "x_m",
    "y_m",
    "theta_rad",
    "vx_mps",
    "vy_mps",
    "omega_radps",
    "contact",
    "contact_bodies",
    "routine",
    "phase_1",
    "phase_2",
    *(f"fn_{b}_N" for b in BODY_NAMES),
    *(f"ft_{b}_N" for b in BODY_NAMES),
)


def write_trial_csv(trial: Trial, path: str | Path) -> Path:
    """Write `trial`'s time series to `path` (header row + one row per step); returns it."""
    p = Path(path)
    n = len(trial.t)
    alpha_deg = [[math.degrees(v) for v in row] for row in trial.alpha.tolist()]
    q = trial.q.tolist()
    qd = trial.qd.tolist()
    eff = trial.effort.tolist()
    t = trial.t.tolist()
    x, y, th = trial.x.tolist(), trial.y.tolist(), trial.theta.tolist()
    vx, vy, om = trial.vx.tolist(), trial.vy.tolist(), trial.omega.tolist()
    contact = trial.contact.tolist()
    routine = trial.routine.tolist()
    phase = trial.phase.tolist()
    fn = trial.force_normal.tolist()
    ft = trial.force_tangential.tolist()
    bodies_of: dict[int, str] = {}

    def bodies(mask: int) -> str:
        if mask not in bodies_of:
            names = contact_bodies(mask)
            bodies_of[mask] = "+".join(names) if names else "none"
        return bodies_of[mask]

    with p.open("w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for k in range(n):
            w.writerow(
                [
                    repr(t[k]),
                    *map(repr, alpha_deg[k]),
                    *map(repr, q[k]),
                    *map(repr, qd[k]),
                    *map(repr, eff[k]),
                    repr(x[k]),
                    repr(y[k]),
                    repr(th[k]),
                    repr(vx[k]),
                    repr(vy[k]),
                    repr(om[k]),
                    str(contact[k]),
                    bodies(contact[k]),
                    ROUTINES[routine[k]],
                    PHASES[phase[k][0]],
                    PHASES[phase[k][1]],
                    *map(repr, fn[k]),
                    *map(repr, ft[k]),
                ]
            )
    return p
