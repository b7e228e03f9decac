"""The triggered, nonbackdrivable drive of each finger (section 2.1), as one component.

Per finger: the lower joint turns at omega until its resisting torque reaches its
threshold (T_A or T_B), then the lower joint locks and the upper joint turns at omega until
its torque reaches its limit (T_C or T_D), then the motor is off. A joint at its travel
limit (or an upper link that would touch the palm, which the engine reports as a stall at
the limit torque) counts as having reached the threshold. The same compiled function runs
inside the trial loop, the grid engine and the ROS `grasp_controller`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .jit import jit, jit_inline
from .layout import D_PHASE, P_OMEGA, P_QMAX, P_T, PHASE_LOWER, PHASE_OFF, PHASE_UPPER

__all__ = ["update", "update_at", "reached", "TORQUE_RTOL"]

FloatArray = npt.NDArray[np.float64]

TORQUE_RTOL = 1e-9  # an effort within this fraction below its limit counts as reaching it


@jit_inline
def reached(prm: FloatArray, joint: int, q: float, effort: float) -> bool:
    """True once `joint` has reached its torque threshold/limit or its travel limit."""
    return bool(
        effort >= prm[P_T + joint] * (1.0 - TORQUE_RTOL) or q >= prm[P_QMAX + joint] - 1e-12
    )


@jit
def update(
    prm: FloatArray, drv: FloatArray, q: FloatArray, effort: FloatArray, cmd: FloatArray
) -> None:
    """Advance each finger's phase from the measured q (rad) and efforts (N m) and write
    the joint speed command (rad/s, closing-positive) for the next step into `cmd`."""
    update_at(prm, drv, q, 0, effort, 0, cmd)


@jit
def update_at(
    prm: FloatArray,
    drv: FloatArray,
    q_src: FloatArray,
    q_at: int,
    eff_src: FloatArray,
    eff_at: int,
    cmd: FloatArray,
) -> None:
    """`update` reading q = q_src[q_at : q_at + 4] and the efforts likewise (no slices)."""
    for f in range(2):
        lower = f
        upper = f + 2
        phase = int(drv[D_PHASE + f])
        if phase == PHASE_LOWER and reached(
            prm, lower, q_src[q_at + lower], eff_src[eff_at + lower]
        ):
            phase = PHASE_UPPER
        if phase == PHASE_UPPER and reached(
            prm, upper, q_src[q_at + upper], eff_src[eff_at + upper]
        ):
            phase = PHASE_OFF
        drv[D_PHASE + f] = phase
        cmd[lower] = prm[P_OMEGA + lower] if phase == PHASE_LOWER else 0.0
        cmd[upper] = prm[P_OMEGA + upper] if phase == PHASE_UPPER else 0.0
