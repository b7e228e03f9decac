"""The single-trial API and the stepping engine over the compiled core.

`simulate(inputs)` runs one grasp and returns a `Trial` (time series, outcome, routine
log). `Engine` exposes the same step and state to adapters (`model.session.TrialSession`,
which sim_node runs tick by tick); `Drive` is the triggered drive component the ROS
controller runs. All of them call the same compiled functions in `gripper_sim.core`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core import drive as _drive
from ..core import layout as L
from ..core.step import step as _step
from ..core.trial import (
    N_REC,
    classify,
    initial_drive,
    initial_state,
    max_steps,
    outside_workspace,
    run_trial,
    start_clearance,
)
from ..errors import InputError, SimulationError
from .params import BODY_NAMES, JOINT_NAMES, GraspInputs

__all__ = [
    "OUTCOMES",
    "REASONS",
    "ROUTINES",
    "PHASES",
    "TERMINATIONS",
    "Trial",
    "RoutineLogEntry",
    "Engine",
    "Drive",
    "pack_params",
    "simulate",
    "check_start",
    "contact_bodies",
    "classify_pose",
    "routine_names",
    "blocked_names",
    "check_state",
]

FloatArray = npt.NDArray[np.float64]

OUTCOMES: dict[int, str] = {
    L.OUTCOME_ENVELOPING: "enveloping",
    L.OUTCOME_NON_ENVELOPING: "non_enveloping",
    L.OUTCOME_FAILED: "failed",
    L.OUTCOME_INTERFERING: "interfering",
}
REASONS: dict[int, str] = {
    L.REASON_NONE: "",
    L.REASON_FORM_CLOSURE: "translational form closure",
    L.REASON_EQUILIBRIUM: "equilibrium without form closure",
    L.REASON_NO_EQUILIBRIUM: "contacts not in equilibrium",
    L.REASON_TOO_FEW_CONTACTS: "fewer than two contacts when both motors stopped",
    L.REASON_LEFT_WORKSPACE: "object centre left the workspace",
    L.REASON_TIME_CAP: "time cap reached with a motor still on",
    L.REASON_INTERFERING: "start overlaps a link or the palm",
}
ROUTINES: dict[int, str] = {
    L.ROUTINE_REST: "rest",
    L.ROUTINE_FREE: "free_slide",
    L.ROUTINE_ONE_STICK: "one_contact_roll",
    L.ROUTINE_ONE_SLIP: "one_contact_slip",
    L.ROUTINE_PAIR_SLIP: "two_contact_slip",
    L.ROUTINE_CARRY: "carried",
    L.ROUTINE_JAM: "equilibrium_stall",
    L.ROUTINE_HELD: "held",
}
PHASES: dict[int, str] = {L.PHASE_LOWER: "lower", L.PHASE_UPPER: "upper", L.PHASE_OFF: "off"}
TERMINATIONS: dict[int, str] = {
    L.TERM_RUNNING: "running",
    L.TERM_MOTORS_OFF: "motors_off",
    L.TERM_LEFT_WORKSPACE: "left_workspace",
    L.TERM_TIME_CAP: "time_cap",
}


def contact_bodies(mask: int) -> list[str]:
    """Body names of a CONTACT bit mask (bit 0 = A ... bit 4 = palm)."""
    return [name for b, name in enumerate(BODY_NAMES) if int(mask) & (1 << b)]


def pack_params(inputs: GraspInputs) -> FloatArray:
    """The compiled core's parameter array for `inputs`."""
    prm = np.zeros(L.N_PRM)
    prm[L.P_P] = inputs.P
    prm[L.P_PO] = inputs.P_O
    prm[L.P_LL] = inputs.L_L
    prm[L.P_LU] = inputs.L_U
    prm[L.P_E1] = inputs.E_1
    prm[L.P_E2] = inputs.E_2
    prm[L.P_R] = inputs.R
    prm[L.P_M] = inputs.m
    prm[L.P_I] = inputs.inertia
    prm[L.P_MULS] = inputs.mu_L
    prm[L.P_MULD] = inputs.mu_L_dynamic
    prm[L.P_MUSS] = inputs.mu_S
    prm[L.P_MUSD] = inputs.mu_S_dynamic
    prm[L.P_G] = inputs.g
    prm[L.P_T : L.P_T + 4] = inputs.torque_limits
    prm[L.P_QMAX : L.P_QMAX + 4] = inputs.q_max
    prm[L.P_OMEGA : L.P_OMEGA + 4] = inputs.omegas
    prm[L.P_DT] = inputs.dt
    prm[L.P_TMAX] = inputs.t_max
    prm[L.P_FIRST_CONTACT] = 1.0 if inputs.first_contact == "paper" else 0.0
    prm[L.P_WS_RADIUS] = inputs.workspace_radius
    prm[L.P_Q0 : L.P_Q0 + 4] = inputs.q_initial
    prm[L.P_X0] = inputs.x_i
    prm[L.P_Y0] = inputs.y_i
    prm[L.P_END_LOWER] = L.END_SQUARE if inputs.end_shape_lower == "square" else L.END_ROUND
    prm[L.P_END_UPPER] = L.END_SQUARE if inputs.end_shape_upper == "square" else L.END_ROUND
    prm[L.P_INTERFERENCE] = 1.0 if inputs.finger_interference == "on" else 0.0
    return prm


def check_start(inputs: GraspInputs) -> None:
    """Refuse a start where the disk overlaps a link or the palm (InputError)."""
    prm = pack_params(inputs)
    gap = float(start_clearance(prm, initial_state(prm)))
    if gap < 0.0:
        raise InputError(
            "x_i, y_i",
            (inputs.x_i, inputs.y_i),
            f"the disk (R = {inputs.R:.4g} m) overlaps a link or the palm by {-gap:.3g} m at "
            "the start; choose a start clear of the hand",
        )


def classify_pose(
    inputs: GraspInputs, q: npt.ArrayLike, x: float, y: float
) -> tuple[str, str, list[str]]:
    """(outcome, reason, contact bodies) of a grasp given joint coordinates q (closing,
    rad) and the object centre (x, y) in m: the same check that ends `simulate()`."""
    prm = pack_params(inputs)
    st = initial_state(prm)
    qa = np.asarray(q, dtype=np.float64)
    if qa.shape != (4,):
        raise InputError("q", qa.tolist(), "need the 4 joint coordinates")
    st[L.S_Q : L.S_Q + 4] = qa
    st[L.S_X] = x
    st[L.S_Y] = y
    outcome, reason, mask = classify(prm, st)
    return OUTCOMES[int(outcome)], REASONS[int(reason)], contact_bodies(int(mask))


@dataclass(frozen=True)
class RoutineLogEntry:
    """One line of the routine log (section 3): from `t` on, `routine` ran with `contacts`."""

    t: float  # s
    routine: str  # the routines that ran in the step, joined by "+"
    contacts: tuple[str, ...]
    phases: tuple[str, str]
    #: finger interference: "joint_C by D" for each joint a collision with another body
    #: of the hand stopped in the step (empty with the option off)
    blocked: tuple[str, ...] = ()


@dataclass(frozen=True)
class Trial:
    """Result of one simulated grasp: time series (one row per step, row 0 = start)."""

    inputs: GraspInputs
    t: FloatArray  # s, (n,)
    q: FloatArray  # rad, closing coordinates (n, 4)
    qd: FloatArray  # rad/s, realised joint speeds (n, 4)
    effort: FloatArray  # N m, closing-positive resisting torques (n, 4)
    x: FloatArray  # m
    y: FloatArray  # m
    theta: FloatArray  # rad
    vx: FloatArray  # m/s
    vy: FloatArray  # m/s
    omega: FloatArray  # rad/s, theta_dot
    contact: npt.NDArray[np.int64]  # 5-bit CONTACT
    routine: npt.NDArray[np.int64]
    force_normal: FloatArray  # N, (n, 5) per body A, B, C, D, palm
    force_tangential: FloatArray  # N, (n, 5), along t = z x n
    contact_point: FloatArray  # m, (n, 5, 2)
    contact_normal: FloatArray  # (n, 5, 2), unit, into the object
    phase: npt.NDArray[np.int64]  # (n, 2) drive phase of finger 1 and 2
    stall: npt.NDArray[np.int64]  # bit mask of joints stalled in the step
    blocked: npt.NDArray[np.int64]  # (n, 4) per joint: bodies of the hand it ran into
    friction_power: FloatArray  # W, surface friction power (<= 0)
    outcome: str
    reason: str
    termination: str
    final_contact: int
    max_penetration: float  # m
    steps: int
    routine_log: tuple[RoutineLogEntry, ...] = field(default_factory=tuple)

    @property
    def time(self) -> float:
        """Time at the end of the trial, s."""
        return float(self.t[-1])

    @property
    def final(self) -> dict[str, float]:
        """Final object pose in frame `palm` (m, rad)."""
        return {"x": float(self.x[-1]), "y": float(self.y[-1]), "theta": float(self.theta[-1])}

    @property
    def contacts(self) -> list[str]:
        """Bodies touching the object at the end."""
        return contact_bodies(self.final_contact)

    @property
    def alpha(self) -> FloatArray:
        """Paper angles (alpha_A, alpha_B, alpha_C, alpha_D), rad, (n, 4)."""
        a = self.q.copy()
        a[:, 1] = math.pi - self.q[:, 1]
        return a

    def summary(self) -> dict[str, Any]:
        """The JSON-ready result of the CLI's `--json`."""
        return {
            "outcome": self.outcome,
            "reason": self.reason,
            "termination": self.termination,
            "final": {**self.final, "frame": "palm"},
            "time": self.time,
            "contacts": self.contacts,
            "start": {"x": self.inputs.x_i, "y": self.inputs.y_i},
            "steps": self.steps,
            "max_penetration": self.max_penetration,
            "routine_log": [
                {
                    "t": e.t,
                    "routine": e.routine,
                    "contacts": list(e.contacts),
                    "phases": list(e.phases),
                    **({"blocked": list(e.blocked)} if e.blocked else {}),
                }
                for e in self.routine_log
            ],
        }


def routine_names(mask: int) -> str:
    """The routines of a step's routine bit mask, in the order of section 3's program."""
    names = [ROUTINES[r] for r in sorted(ROUTINES) if int(mask) & (1 << r)]
    return "+".join(names) if names else ROUTINES[L.ROUTINE_REST]


def blocked_names(blockers: npt.ArrayLike) -> tuple[str, ...]:
    """The text "joint_X by Y" for each joint whose body-mask entry in `blockers` (4,) is set."""
    row = np.asarray(blockers, dtype=np.int64)
    return tuple(
        f"{JOINT_NAMES[jn]} by {'+'.join(contact_bodies(int(row[jn])))}"
        for jn in range(4)
        if int(row[jn])
    )


def _routine_log(
    t: FloatArray,
    routines: npt.NDArray[np.int64],
    contact: npt.NDArray[np.int64],
    phase: npt.NDArray[np.int64],
    blocked: npt.NDArray[np.int64],
) -> tuple[RoutineLogEntry, ...]:
    log: list[RoutineLogEntry] = []
    key_prev: tuple[int, ...] | None = None
    for k in range(1, len(t)):
        b = blocked[k]
        key = (
            int(routines[k]),
            int(contact[k]),
            int(phase[k, 0]),
            int(phase[k, 1]),
            int(b[0]),
            int(b[1]),
            int(b[2]),
            int(b[3]),
        )
        if key != key_prev:
            log.append(
                RoutineLogEntry(
                    t=float(t[k - 1]),
                    routine=routine_names(key[0]),
                    contacts=tuple(contact_bodies(key[1])),
                    phases=(PHASES[key[2]], PHASES[key[3]]),
                    blocked=blocked_names(b),
                )
            )
            key_prev = key
    return tuple(log)


def check_state(st: FloatArray, inputs: GraspInputs) -> None:
    """Raise SimulationError if the state (one row or a time series of rows, layout of
    gripper_sim.core.layout) holds a non-finite value or a penetration past CONTACT_TOL."""
    rows = np.atleast_2d(st)
    bad = ~np.isfinite(rows)
    if np.any(bad):
        k, col = (int(v) for v in np.argwhere(bad)[0])
        raise SimulationError(
            f"non-finite state at t = {float(rows[k, L.S_T]):.6g} s (state column {col}) "
            f"for inputs {inputs!r}"
        )
    pen = float(rows[:, L.S_MAXPEN].max())
    if pen > L.CONTACT_TOL:
        k = int(np.argmax(rows[:, L.S_MAXPEN] > L.CONTACT_TOL))
        raise SimulationError(
            f"penetration {pen:.3g} m past the tolerance {L.CONTACT_TOL:g} m at "
            f"t = {float(rows[k, L.S_T]):.6g} s for inputs {inputs!r}"
        )


def simulate(inputs: GraspInputs | None = None, **changes: Any) -> Trial:
    """Simulate one grasp. `changes` override fields of `inputs` (default: the reference).

    Deterministic: the same inputs give bit-identical results. SimulationError if the
    state becomes non-finite or a body penetrates the disk past the contact tolerance.
    """
    base = inputs if inputs is not None else GraspInputs()
    if changes:
        base = base.replace(**changes)
    check_start(base)
    prm = pack_params(base)
    n_rows = int(max_steps(prm)) + 1
    rec = np.zeros((n_rows, N_REC))
    steps, term, outcome, reason, mask, _ = run_trial(prm, rec)
    r = rec[: steps + 1]
    st = r[:, : L.N_ST]
    check_state(st, base)
    phase = r[:, L.N_ST + L.D_PHASE : L.N_ST + L.D_PHASE + 2].astype(np.int64)
    contact = st[:, L.S_CONTACT].astype(np.int64)
    routine = st[:, L.S_ROUTINE].astype(np.int64)
    t = st[:, L.S_T].copy()
    blocked = st[:, L.S_BLOCKER : L.S_BLOCKER + 4].astype(np.int64)
    return Trial(
        inputs=base,
        t=t,
        q=st[:, L.S_Q : L.S_Q + 4].copy(),
        qd=st[:, L.S_QD : L.S_QD + 4].copy(),
        effort=st[:, L.S_EFF : L.S_EFF + 4].copy(),
        x=st[:, L.S_X].copy(),
        y=st[:, L.S_Y].copy(),
        theta=st[:, L.S_TH].copy(),
        vx=st[:, L.S_VX].copy(),
        vy=st[:, L.S_VY].copy(),
        omega=st[:, L.S_W].copy(),
        contact=contact,
        routine=routine,
        force_normal=st[:, L.S_FN : L.S_FN + 5].copy(),
        force_tangential=st[:, L.S_FT : L.S_FT + 5].copy(),
        contact_point=st[:, L.S_CP : L.S_CP + 10].reshape(-1, 5, 2).copy(),
        contact_normal=st[:, L.S_NRM : L.S_NRM + 10].reshape(-1, 5, 2).copy(),
        phase=phase,
        stall=st[:, L.S_STALL].astype(np.int64),
        blocked=blocked,
        friction_power=st[:, L.S_FRICTION_POWER].copy(),
        outcome=OUTCOMES[int(outcome)],
        reason=REASONS[int(reason)],
        termination=TERMINATIONS[int(term)],
        final_contact=int(mask),
        max_penetration=float(st[-1, L.S_MAXPEN]),
        steps=int(steps),
        routine_log=_routine_log(
            t, st[:, L.S_ROUTINE_MASK].astype(np.int64), contact, phase, blocked
        ),
    )


class Drive:
    """The triggered drive of both fingers (the component `grasp_controller` runs)."""

    def __init__(self, inputs: GraspInputs) -> None:
        self._prm = pack_params(inputs)
        self._drv = initial_drive()
        self._cmd = np.zeros(4)

    def reset(self) -> None:
        """Both fingers back to driving their lower joints."""
        self._drv = initial_drive()
        self._cmd[:] = 0.0

    def stop(self) -> None:
        """Both motors off."""
        self._drv[:] = L.PHASE_OFF
        self._cmd[:] = 0.0

    def update(self, q: npt.ArrayLike, effort: npt.ArrayLike) -> FloatArray:
        """New joint speed command (rad/s) from measured q (rad) and efforts (N m)."""
        qa = np.ascontiguousarray(q, dtype=np.float64)
        ea = np.ascontiguousarray(effort, dtype=np.float64)
        if qa.shape != (4,) or ea.shape != (4,):
            raise InputError("joint_states", (qa.shape, ea.shape), "need 4 positions and 4 efforts")
        _drive.update(self._prm, self._drv, qa, ea, self._cmd)
        return self._cmd.copy()

    @property
    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """The live (drive phases, command) arrays of the compiled core (TrialSession)."""
        return self._drv, self._cmd

    @property
    def phases(self) -> tuple[str, str]:
        return (PHASES[int(self._drv[0])], PHASES[int(self._drv[1])])

    @property
    def motors_off(self) -> bool:
        return bool(self._drv[0] == L.PHASE_OFF and self._drv[1] == L.PHASE_OFF)


class Engine:
    """Tick-by-tick access to the simulation state (used by the ROS sim node)."""

    def __init__(self, inputs: GraspInputs) -> None:
        self.inputs = inputs
        self._prm = pack_params(inputs)
        self._st = initial_state(self._prm)
        self._cmd = np.zeros(4)

    def reset(self, x: float | None = None, y: float | None = None) -> None:
        """Open hand, disk at rest at (x, y) (default: the inputs' start)."""
        inputs = self.inputs
        if x is not None or y is not None:
            inputs = inputs.replace(
                x_i=inputs.x_i if x is None else x, y_i=inputs.y_i if y is None else y
            )
        check_start(inputs)
        self.inputs = inputs
        self._prm = pack_params(inputs)
        self._st = initial_state(self._prm)

    def step(self, cmd: npt.ArrayLike) -> None:
        """Advance one dt under joint speed command `cmd` (rad/s, closing-positive)."""
        c = np.ascontiguousarray(cmd, dtype=np.float64)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise InputError("command", c.tolist(), "need 4 finite joint speeds in rad/s")
        _step(self._prm, self._st, c)
        check_state(self._st, self.inputs)

    @property
    def arrays(self) -> tuple[FloatArray, FloatArray]:
        """The live (parameter, state) arrays of the compiled core (TrialSession steps
        them in place)."""
        return self._prm, self._st

    @property
    def state(self) -> FloatArray:
        """A copy of the raw state array (layout in gripper_sim.core.layout)."""
        return self._st.copy()

    @property
    def t(self) -> float:
        return float(self._st[L.S_T])

    @property
    def q(self) -> FloatArray:
        return self._st[L.S_Q : L.S_Q + 4].copy()

    @property
    def qd(self) -> FloatArray:
        return self._st[L.S_QD : L.S_QD + 4].copy()

    @property
    def effort(self) -> FloatArray:
        return self._st[L.S_EFF : L.S_EFF + 4].copy()

    @property
    def pose(self) -> tuple[float, float, float]:
        return (float(self._st[L.S_X]), float(self._st[L.S_Y]), float(self._st[L.S_TH]))

    @property
    def twist(self) -> tuple[float, float, float]:
        return (float(self._st[L.S_VX]), float(self._st[L.S_VY]), float(self._st[L.S_W]))

    @property
    def contact(self) -> int:
        return int(self._st[L.S_CONTACT])

    @property
    def contact_forces(self) -> FloatArray:
        """(5, 2): normal and tangential force (N) on the object from each body."""
        return np.stack([self._st[L.S_FN : L.S_FN + 5], self._st[L.S_FT : L.S_FT + 5]], axis=1)

    @property
    def contact_points(self) -> FloatArray:
        return self._st[L.S_CP : L.S_CP + 10].reshape(5, 2).copy()

    @property
    def contact_normals(self) -> FloatArray:
        return self._st[L.S_NRM : L.S_NRM + 10].reshape(5, 2).copy()

    @property
    def routine(self) -> str:
        return ROUTINES[int(self._st[L.S_ROUTINE])]

    def outside_workspace(self) -> bool:
        return bool(outside_workspace(self._prm, self._st))

    def classify(self) -> tuple[str, str, list[str]]:
        """(outcome, reason, contact bodies) of the grasp as it stands now."""
        outcome, reason, mask = classify(self._prm, self._st)
        return OUTCOMES[int(outcome)], REASONS[int(reason)], contact_bodies(int(mask))
