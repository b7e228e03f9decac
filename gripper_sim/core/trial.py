"""Trial loops over the one step: a recorded single trial and the parallel grid engine.

Both call `drive.update` then `step.step_ws` once per time step, exactly as the ROS
controller and sim node do in lockstep, so every consumer gets the same numbers.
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
    PHASE_OFF,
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
from .step import make_workspace, step_ws

__all__ = [
    "N_REC",
    "initial_state",
    "initial_drive",
    "start_clearance",
    "outside_workspace",
    "classify",
    "max_steps",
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


@jit_alloc
def run_trial(prm: FloatArray, rec: FloatArray) -> tuple[int, int, int, int, int, FloatArray]:
    """Run one trial from the initial state; rows of `rec` (if it has any) get the state
    and drive phases after every step, row 0 the initial state.

    Returns (steps, termination, outcome, reason, contact mask, final state).
    """
    st = initial_state(prm)
    drv = initial_drive()
    cmd = np.zeros(4)
    ws = make_workspace()
    record = rec.shape[0] > 0
    if record:
        rec[0, :N_ST] = st
        rec[0, N_ST:] = drv
    n_max = max_steps(prm)
    k = 0
    term = TERM_RUNNING
    while term == TERM_RUNNING:
        drive.update_at(prm, drv, st, S_Q, st, S_EFF, cmd)
        if drv[D_PHASE] == PHASE_OFF and drv[D_PHASE + 1] == PHASE_OFF:
            term = TERM_MOTORS_OFF
            break
        if k >= n_max:
            term = TERM_TIME_CAP
            break
        step_ws(prm, st, cmd, ws)
        k += 1
        if record and k < rec.shape[0]:
            rec[k, :N_ST] = st
            rec[k, N_ST:] = drv
        if outside_workspace(prm, st):
            term = TERM_LEFT_WORKSPACE
    if term == TERM_LEFT_WORKSPACE:
        _, _, mask = classify(prm, st)
        return k, term, OUTCOME_FAILED, REASON_LEFT_WORKSPACE, mask, st
    if term == TERM_TIME_CAP:
        _, _, mask = classify(prm, st)
        return k, term, OUTCOME_FAILED, REASON_TIME_CAP, mask, st
    outcome, reason, mask = classify(prm, st)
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
