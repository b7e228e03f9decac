"""Trial loops over the one step: a recorded single trial and the parallel grid engine.

`trial_tick` holds the trial's end rules for one tick under a command; `run_steps` is the
loop of the drive and `trial_tick` that `run_trial` (`simulate()`, the grid engine) and
`model.session.TrialSession` run, so every consumer gets the same numbers.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from . import drive
from .dynamics import DUPLICATE_NORMAL
from .geometry import CT_GAP, CT_NX, CT_NY, body_segments_at, disk_contacts, min_gap
from .grasp_checks import form_closure, pair_in_equilibrium
from .jit import jit, jit_alloc, jit_parallel, prange
from .layout import (
    D_PHASE,
    FINAL_CONTACT_TOL,
    N_BODIES,
    N_DRV,
    N_ST,
    OUTCOME_ENVELOPING,
    OUTCOME_FAILED,
    OUTCOME_INTERFERING,
    OUTCOME_NON_ENVELOPING,
    P_DT,
    P_Q0,
    P_TMAX,
    P_WS_RADIUS,
    P_X0,
    P_Y0,
    PHASE_LOWER,
    REASON_EQUILIBRIUM,
    REASON_FORM_CLOSURE,
    REASON_INTERFERING,
    REASON_LEFT_WORKSPACE,
    REASON_NO_EQUILIBRIUM,
    REASON_TIME_CAP,
    REASON_TOO_FEW_CONTACTS,
    S_EFF,
    S_MAXPEN,
    S_Q,
    S_TH,
    S_X,
    S_Y,
    TERM_LEFT_WORKSPACE,
    TERM_MOTORS_OFF,
    TERM_RUNNING,
    TERM_TIME_CAP,
)
from .step import Workspace, make_workspace, step_ws

__all__ = [
    "N_REC",
    "initial_state",
    "initial_drive",
    "start_clearance",
    "outside_workspace",
    "classify",
    "max_steps",
    "trial_tick",
    "run_steps",
    "finish",
    "run_trial",
    "run_grid",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

N_REC = N_ST + N_DRV  # columns of a recorded row: the state, then the drive phases


@jit_alloc
def initial_state(prm: FloatArray) -> FloatArray:
    """State at t = 0: the hand open at its initial angles, the disk at rest at (x_i, y_i)."""
    st = np.zeros(N_ST)
    for k in range(4):
        st[S_Q + k] = prm[P_Q0 + k]
    st[S_X] = prm[P_X0]
    st[S_Y] = prm[P_Y0]
    return st


@jit_alloc
def initial_drive() -> FloatArray:
    """Both fingers start by driving their lower joints."""
    drv = np.zeros(N_DRV)
    drv[D_PHASE] = PHASE_LOWER
    drv[D_PHASE + 1] = PHASE_LOWER
    return drv


@jit_alloc
def start_clearance(prm: FloatArray, st: FloatArray) -> float:
    """Smallest gap (m) between the disk and any link or the palm; < 0 means overlap."""
    seg = np.empty((N_BODIES, 5))
    ct = np.empty((N_BODIES, 6))
    body_segments_at(prm, st, S_Q, seg)
    disk_contacts(prm, seg, st[S_X], st[S_Y], ct)
    return min_gap(ct)


@jit
def outside_workspace(prm: FloatArray, st: FloatArray) -> bool:
    """The disk centre has left the half disc of radius S/2, y >= 0 (Fig. 10)."""
    return bool(st[S_Y] < 0.0 or math.hypot(st[S_X], st[S_Y]) > prm[P_WS_RADIUS])


@jit_alloc
def classify(prm: FloatArray, st: FloatArray) -> tuple[int, int, int]:
    """(outcome, reason, contact mask) of the grasp in state `st` (section 2.4).

    Enveloping: three or more contacts in translational form closure. Non-enveloping:
    two contacts (or the outer pair of more) in equilibrium by Eqs. 14-15 with the joints
    locked at their limits. Otherwise failed.
    """
    seg = np.empty((N_BODIES, 5))
    ct = np.empty((N_BODIES, 6))
    body_segments_at(prm, st, S_Q, seg)
    disk_contacts(prm, seg, st[S_X], st[S_Y], ct)
    members = np.empty(N_BODIES, dtype=np.int64)
    joint_of = np.empty(N_BODIES, dtype=np.int64)
    mask = 0
    n = 0
    for b in range(N_BODIES):
        joint_of[b] = b if b < 4 else -1
        if ct[b, CT_GAP] > FINAL_CONTACT_TOL:
            continue
        mask |= 1 << b
        dup = False
        for k in range(n):
            c = members[k]
            if (
                abs(ct[b, CT_NX] - ct[c, CT_NX]) < DUPLICATE_NORMAL
                and abs(ct[b, CT_NY] - ct[c, CT_NY]) < DUPLICATE_NORMAL
            ):
                dup = True
        if not dup:
            members[n] = b
            n += 1
    if n < 2:
        return OUTCOME_FAILED, REASON_TOO_FEW_CONTACTS, mask
    closure, oi, oj = form_closure(ct, members, n)
    if closure:
        return OUTCOME_ENVELOPING, REASON_FORM_CLOSURE, mask
    if pair_in_equilibrium(prm, seg, ct, oi, oj, joint_of):
        return OUTCOME_NON_ENVELOPING, REASON_EQUILIBRIUM, mask
    return OUTCOME_FAILED, REASON_NO_EQUILIBRIUM, mask


@jit
def max_steps(prm: FloatArray) -> int:
    """Steps until the time cap."""
    return int(math.ceil(prm[P_TMAX] / prm[P_DT] - 1e-9))


@jit
def trial_tick(
    prm: FloatArray, st: FloatArray, cmd: FloatArray, ws: Workspace, k: int, n_max: int
) -> int:
    """One tick of a trial at step `k` under the joint speed command `cmd` (rad/s): the
    trial's end rules, in this order (section 2.4). Both motors off (a zero command):
    TERM_MOTORS_OFF, no step. `n_max` steps done: TERM_TIME_CAP, no step. Otherwise one
    step; the object outside the workspace after it: TERM_LEFT_WORKSPACE. TERM_RUNNING:
    stepped, the trial goes on. The only copy of these rules: `run_steps`, and through it
    `simulate()` and the grid engine, and `model.session.TrialSession` (sim_node) call it."""
    if cmd[0] == 0.0 and cmd[1] == 0.0 and cmd[2] == 0.0 and cmd[3] == 0.0:
        return TERM_MOTORS_OFF
    if k >= n_max:
        return TERM_TIME_CAP
    step_ws(prm, st, cmd, ws)
    if outside_workspace(prm, st):
        return TERM_LEFT_WORKSPACE
    return TERM_RUNNING


@jit
def run_steps(
    prm: FloatArray,
    st: FloatArray,
    drv: FloatArray,
    cmd: FloatArray,
    ws: Workspace,
    k: int,
    n_max: int,
    budget: int,
    rec: FloatArray,
) -> tuple[int, int]:
    """Up to `budget` ticks of the drive (section 2.1) and `trial_tick` from step `k`;
    row j of `rec` (if it has that many) gets the state and drive phases after step j.
    Returns (steps done in all, termination); TERM_RUNNING when the budget ran out first.
    The drive's zero command is its motors off: omega > 0 for every joint."""
    term = TERM_RUNNING
    record = rec.shape[0] > 0
    for _ in range(budget):
        drive.update_at(prm, drv, st, S_Q, st, S_EFF, cmd)
        term = trial_tick(prm, st, cmd, ws, k, n_max)
        if term == TERM_MOTORS_OFF or term == TERM_TIME_CAP:
            break
        k += 1
        if record and k < rec.shape[0]:
            for j in range(N_ST):  # element by element: no slices in an _nrt=False kernel
                rec[k, j] = st[j]
            for j in range(N_DRV):
                rec[k, N_ST + j] = drv[j]
        if term != TERM_RUNNING:
            break
    return k, term


@jit_alloc
def finish(prm: FloatArray, st: FloatArray, term: int) -> tuple[int, int, int]:
    """(outcome, reason, contact mask) of a trial that ended with `term`: failed when the
    object left the workspace or the time cap came first, else `classify`."""
    outcome, reason, mask = classify(prm, st)
    if term == TERM_LEFT_WORKSPACE:
        return OUTCOME_FAILED, REASON_LEFT_WORKSPACE, mask
    if term == TERM_TIME_CAP:
        return OUTCOME_FAILED, REASON_TIME_CAP, mask
    return outcome, reason, mask


@jit_alloc
def run_trial(prm: FloatArray, rec: FloatArray) -> tuple[int, int, int, int, int, FloatArray]:
    """Run one trial from the initial state to its end (`run_steps` with a budget that
    always suffices); rows of `rec` (if it has any) get the state and drive phases after
    every step, row 0 the initial state.

    Returns (steps, termination, outcome, reason, contact mask, final state).
    """
    st = initial_state(prm)
    drv = initial_drive()
    cmd = np.zeros(4)
    ws = make_workspace()
    if rec.shape[0] > 0:
        rec[0, :N_ST] = st
        rec[0, N_ST:] = drv
    n_max = max_steps(prm)
    k, term = run_steps(prm, st, drv, cmd, ws, 0, n_max, n_max + 1, rec)
    outcome, reason, mask = finish(prm, st, term)
    return k, term, outcome, reason, mask, st


@jit_parallel
def run_grid(prm: FloatArray, xs: FloatArray, ys: FloatArray, out: FloatArray) -> None:
    """Run a trial from every start (xs[k], ys[k]) on all cores.

    out[k] = (outcome, reason, time s, steps, x, y, theta, contact mask, max penetration m).
    Starts that overlap a link or the palm are OUTCOME_INTERFERING and not simulated.
    """
    empty = np.zeros((0, N_REC))
    for k in prange(xs.shape[0]):
        p = prm.copy()
        p[P_X0] = xs[k]
        p[P_Y0] = ys[k]
        st0 = initial_state(p)
        if start_clearance(p, st0) < 0.0:
            out[k, 0] = OUTCOME_INTERFERING
            out[k, 1] = REASON_INTERFERING
            out[k, 2] = 0.0
            out[k, 3] = 0.0
            out[k, 4] = xs[k]
            out[k, 5] = ys[k]
            out[k, 6] = 0.0
            out[k, 7] = 0.0
            out[k, 8] = 0.0
            continue
        steps, _, outcome, reason, mask, st = run_trial(p, empty)
        out[k, 0] = outcome
        out[k, 1] = reason
        out[k, 2] = steps * p[P_DT]
        out[k, 3] = steps
        out[k, 4] = st[S_X]
        out[k, 5] = st[S_Y]
        out[k, 6] = st[S_TH]
        out[k, 7] = mask
        out[k, 8] = st[S_MAXPEN]
