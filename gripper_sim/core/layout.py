"""Index layout of the flat arrays the compiled kernels share.

`prm` holds the trial's parameters (SI), `st` the simulation state, `drv` the drive state.
Module-level ints are compile-time constants inside numba kernels.
"""

from __future__ import annotations

# ---------------------------------------------------------------- parameter array `prm`
P_P = 0  # m, palm width P
P_PO = 1  # m, palm offset P_O
P_LL = 2  # m, lower link length L_L
P_LU = 3  # m, upper link length L_U
P_E1 = 4  # m, finger 1 half thickness E_1
P_E2 = 5  # m, finger 2 half thickness E_2
P_R = 6  # m, object radius
P_M = 7  # kg, object mass
P_I = 8  # kg m^2, object inertia m R^2 / 2
P_MULS = 9  # static object-link friction
P_MULD = 10  # dynamic object-link friction
P_MUSS = 11  # static object-surface friction
P_MUSD = 12  # dynamic object-surface friction
P_G = 13  # m/s^2
P_T = 14  # N m, torque limits T_A, T_B, T_C, T_D at 14..17
P_QMAX = 18  # rad, travel limits of q_A..q_D at 18..21
P_OMEGA = 22  # rad/s, closing speeds of the four joints at 22..25
P_DT = 26  # s
P_TMAX = 27  # s
P_FIRST_CONTACT = 28  # 0 = impulse (derived), 1 = paper (Eqs. 9-10 as printed)
P_WS_RADIUS = 29  # m, workspace radius S/2
P_Q0 = 30  # rad, initial closing coordinates at 30..33
P_X0 = 34  # m, initial object centre x_i
P_Y0 = 35  # m, initial object centre y_i
P_END_LOWER = 36  # end shape of the lower links A, B (END_ROUND or END_SQUARE)
P_END_UPPER = 37  # end shape of the upper links C, D
P_INTERFERENCE = 38  # 1 = finger interference checks on (links of the two fingers collide)
N_PRM = 39

END_ROUND = 0  # capsule: the link axis swept by a disc of radius E (rounded ends)
END_SQUARE = 1  # flat-ended bar of thickness 2 E, ends at the joint and at the link length

# ---------------------------------------------------------------- state array `st`
S_T = 0  # s
S_Q = 1  # rad, closing coordinates q_A..q_D at 1..4
S_X = 5  # m, object centre x (palm frame)
S_Y = 6  # m
S_TH = 7  # rad, object angle theta (counter-clockwise)
S_VX = 8  # m/s
S_VY = 9  # m/s
S_W = 10  # rad/s, theta_dot
S_QD = 11  # rad/s, joint speeds actually realised in the last step at 11..14
S_EFF = 15  # N m, resisting (closing-positive) joint torques at 15..18
S_CONTACT = 19  # 5-bit CONTACT (bit 0 A, 1 B, 2 C, 3 D, 4 palm)
S_ROUTINE = 20  # routine code of the last step (ROUTINE_*)
S_FN = 21  # N, normal force on the object from each body at 21..25
S_FT = 26  # N, tangential force (along t = z x n) from each body at 26..30
S_CP = 31  # m, contact point of each body (x, y) at 31..40
S_NRM = 41  # unit contact normal (into the object) of each body (x, y) at 41..50
S_STALL = 51  # bit mask of joints that stalled (torque limit or travel limit) last step
S_EVENTS = 52  # number of contact events located inside the last step
S_MAXPEN = 53  # m, largest penetration seen at the end of any step so far (>= 0)
S_FRICTION_POWER = 54  # W, power of the surface friction in the last step (<= 0)
S_STEPS = 55  # number of steps taken
S_ROUTINE_MASK = 56  # bit mask of every routine that ran within the last step
S_BLOCKED = 57  # bit mask of joints stopped by finger interference in the last step
S_BLOCKER = 58  # per joint at 58..61: bit mask of the bodies it collided with (or 0)
N_ST = 62

# ---------------------------------------------------------------- drive array `drv`
D_PHASE = 0  # phase of finger 1 and finger 2 at 0..1 (PHASE_*)
N_DRV = 2

PHASE_LOWER = 0  # lower joint driven at omega
PHASE_UPPER = 1  # lower joint locked, upper joint driven at omega
PHASE_OFF = 2  # motor off

# ---------------------------------------------------------------- bodies
BODY_A = 0
BODY_B = 1
BODY_C = 2
BODY_D = 3
BODY_PALM = 4
N_BODIES = 5

# ---------------------------------------------------------------- routines (section 3)
ROUTINE_REST = 0  # G-S: object at rest, no contact force changes
ROUTINE_FREE = 1  # A-D: object sliding/spinning freely on the surface
ROUTINE_ONE_STICK = 2  # A-D: one-body contact, no slip at the contact (Eqs. 5-8)
ROUTINE_ONE_SLIP = 3  # A-D: one-body contact with slip (Eqs. 11-13)
ROUTINE_PAIR_SLIP = 4  # A-D: two-body contact, object slips along both (Eq. 16)
ROUTINE_CARRY = 5  # G-D: object carried in a corner of one rigidly moving finger
ROUTINE_JAM = 6  # A-S: grasp in equilibrium (Eqs. 14-15) or form closure: drives stall
ROUTINE_HELD = 7  # A-S: object held at rest by stationary bodies
N_ROUTINES = 8

# ---------------------------------------------------------------- outcomes / termination
OUTCOME_NONE = -1
OUTCOME_ENVELOPING = 0
OUTCOME_NON_ENVELOPING = 1
OUTCOME_FAILED = 2
OUTCOME_INTERFERING = 3  # grid only: the start overlaps a link or the palm

TERM_RUNNING = 0
TERM_MOTORS_OFF = 1
TERM_LEFT_WORKSPACE = 2
TERM_TIME_CAP = 3

REASON_NONE = 0
REASON_FORM_CLOSURE = 1  # enveloping: translational form closure
REASON_EQUILIBRIUM = 2  # non-enveloping: in equilibrium without form closure
REASON_NO_EQUILIBRIUM = 3  # failed: contacts not in equilibrium
REASON_TOO_FEW_CONTACTS = 4  # failed: fewer than two contacts at the end
REASON_LEFT_WORKSPACE = 5  # failed: object centre left the workspace
REASON_TIME_CAP = 6  # failed: time cap reached with a motor still on
REASON_INTERFERING = 7  # start overlaps the hand

# ---------------------------------------------------------------- tolerances
CONTACT_TOL = 1.0e-9  # m, a gap at or below this is a contact
FINAL_CONTACT_TOL = 1.0e-6  # m, contact tolerance when classifying the final grasp
REST_SPEED = 1.0e-9  # m/s and rad/s (times R): below this the object is at rest

__all__ = [name for name in dir() if name.isupper() and not name.startswith("_")]
